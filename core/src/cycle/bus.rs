//! What the cycle talks to besides the plant: the ports of its services ([`Bus`]) and the
//! host it runs on, its clocks and processes ([`Host`]). The daemon implements them over
//! iceoryx2 and the system; [`super::MemoryBus`] and [`FixedHost`] are in-memory ones, for
//! offline tools, the fuzz targets and tests, which then run the very same cycle.

use armd_ipc_types::{Command, Diagnostics, Event, Reply, Setpoint, State, TrajectoryPoint};

/// Setpoints a bus holds unread. A servo client sends one per cycle, so this is 16 cycles
/// of slack; a cycle that finds it full counts in `Diagnostics.setpoint_queue_full`. The
/// daemon's subscriber and [`super::MemoryBus`] both hold this many, so that what a real
/// client could lose (a full queue's oldest setpoints) is lost offline too.
pub const SETPOINT_QUEUE: usize = 16;
/// Trajectory points taken per cycle at most, so that a burst costs the cycle a bounded
/// time (about 0.1 ms); the rest wait for the next cycle.
pub const POINTS_PER_CYCLE: usize = 256;

/// One wake-up of the loop's ticker: when it was due, when it came, and how many deadlines
/// passed without a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// The deadline this tick was scheduled for: `start_ns + k·period_ns`, `k >= 1`.
    pub deadline_ns: u64,
    /// `CLOCK_MONOTONIC` time read right after waking; always `>= deadline_ns`.
    pub woke_ns: u64,
    /// `woke_ns - deadline_ns`: the wake-up latency (plus any lateness of the ticker's wait
    /// itself within the period).
    pub latency_ns: u64,
    /// Grid deadlines skipped before this one because the caller came back to the ticker
    /// after they had passed. The grid time since the previous tick's deadline is
    /// `(missed + 1) · period_ns`.
    pub missed: u64,
}

impl Tick {
    /// The `k`-th tick (from 1) of a loop with period `period_ns` started at 0, on time.
    pub fn on_time(k: u64, period_ns: u64) -> Self {
        Self {
            deadline_ns: k * period_ns,
            woke_ns: k * period_ns,
            latency_ns: 0,
            missed: 0,
        }
    }
}

/// The cycle's ports: what clients sent since the last cycle, and where its outputs go.
///
/// Every method runs in the real-time cycle: an implementation must not block on a client
/// and should not allocate (the daemon's command port is the documented exception: it
/// allocates inside iceoryx2 only in cycles that have a command).
pub trait Bus {
    /// Hands every setpoint received since the last call, oldest first, to `f`; returns
    /// true when the queue was full (older setpoints may have been lost).
    fn drain_setpoints(&mut self, f: impl FnMut(&Setpoint)) -> bool;
    /// Hands the trajectory points received since the last call, oldest first (at most a
    /// bounded number per cycle, the rest wait), to `f`.
    fn drain_points(&mut self, f: impl FnMut(&TrajectoryPoint));
    /// Handles every pending command with `f` and sends its reply.
    fn handle_commands(&mut self, f: impl FnMut(&Command) -> Reply);
    /// Publishes one state sample; false when it could not (the cycle counts it).
    fn publish_state(&mut self, s: &State) -> bool;
    /// Publishes an event (and wakes whoever waits for events); false when it could not.
    fn publish_event(&mut self, e: &Event) -> bool;
    /// Publishes diagnostics; false when it could not.
    fn publish_diagnostics(&mut self, d: &Diagnostics) -> bool;
}

/// What the cycle needs of the machine: its clocks, and whether a client process lives.
pub trait Host {
    /// Monotonic time, ns (the cycle's own duration is measured on it).
    fn now_ns(&self) -> u64;
    /// The calling thread's CPU time, ns (the cycle's CPU time).
    fn thread_cpu_ns(&self) -> u64;
    /// Whether the client process `pid` still exists: a dead holder is released by the
    /// next command without its token (which then runs), and take-control needs a live pid.
    fn peer_alive(&self, pid: u32) -> bool;
}

/// A host whose clocks stand still (every cycle takes 0 ns and 0 CPU time, so a run's
/// states depend on its inputs alone, bit for bit) and whose clients live unless listed.
#[derive(Debug, Clone, Default)]
pub struct FixedHost {
    /// Client pids reported dead.
    pub dead: Vec<u32>,
}

impl Host for FixedHost {
    fn now_ns(&self) -> u64 {
        0
    }
    fn thread_cpu_ns(&self) -> u64 {
        0
    }
    fn peer_alive(&self, pid: u32) -> bool {
        !self.dead.contains(&pid)
    }
}
