//! The daemon's clock as a client reads it. The daemon stamps its samples with
//! CLOCK_MONOTONIC (`State.t_ns`); people, logs and ROS 2 (tf2, message_filters, RViz) want
//! the system clock. [`WallClock`] maps one to the other by an offset it measures and keeps
//! current, so a stamp is the system-clock instant of the sample.

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// CLOCK_REALTIME, ns since the epoch (std reads that clock for `SystemTime`).
fn realtime_ns() -> i128 {
    match SystemTime::now().duration_since(UNIX_EPOCH) {
        Ok(d) => d.as_nanos() as i128,
        Err(before) => -(before.duration().as_nanos() as i128),
    }
}

/// CLOCK_MONOTONIC, ns: the clock of the daemon's `State.t_ns` (defined once, in ipc-types).
pub use armd_ipc_types::clock::monotonic_ns;

/// CLOCK_REALTIME − CLOCK_MONOTONIC, ns: the reading of the system clock between the two
/// monotonic readings that lie closest together (a preemption between them would skew it).
pub fn measure_offset_ns() -> i128 {
    let mut best = (i128::MAX, 0i128);
    for _ in 0..5 {
        let a = i128::from(monotonic_ns());
        let r = realtime_ns();
        let b = i128::from(monotonic_ns());
        if b - a < best.0 {
            best = (b - a, r - (a + b) / 2);
        }
    }
    best.1
}

/// The offset, measured again every [`Self::EVERY`]: a step of the system clock (NTP, an
/// operator) shows in the stamps within that time.
pub struct WallClock {
    offset_ns: i128,
    measured: Instant,
}

impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

impl WallClock {
    /// How often the offset is measured again.
    pub const EVERY: Duration = Duration::from_secs(1);

    /// A clock with its offset measured now.
    pub fn new() -> Self {
        Self {
            offset_ns: measure_offset_ns(),
            measured: Instant::now(),
        }
    }

    /// The system-clock time of monotonic instant `t_ns`, as nanoseconds since the epoch.
    pub fn stamp_ns(&mut self, t_ns: u64) -> i64 {
        (i128::from(t_ns) + self.offset_ns()) as i64
    }

    /// CLOCK_REALTIME − CLOCK_MONOTONIC now, ns (measured again when a second old).
    pub fn offset_ns(&mut self) -> i128 {
        if self.measured.elapsed() >= Self::EVERY {
            self.offset_ns = measure_offset_ns();
            self.measured = Instant::now();
        }
        self.offset_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_monotonic_instant_maps_to_the_system_clock_now() {
        let mut c = WallClock::new();
        let mono = monotonic_ns();
        let real = realtime_ns() as i64;
        let stamp = c.stamp_ns(mono);
        // Both readings were taken within a few µs; allow a descheduled test 50 ms.
        assert!((stamp - real).abs() < 50_000_000, "{stamp} vs {real}");
    }
}
