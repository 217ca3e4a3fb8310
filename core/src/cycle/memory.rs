//! An in-memory [`Bus`]: queues in, records out. The cycle over it is the daemon's cycle
//! without shared memory: the fuzz targets, the tests and offline tools drive it.
//!
//! The setpoint queue is bounded like the daemon's, so that what a real client could lose
//! (a full queue's oldest setpoints) is lost here too. Recording allocates: the proof that
//! the cycle allocates nothing runs it over the daemon's iceoryx2 services.

use super::bus::{Bus, POINTS_PER_CYCLE, SETPOINT_QUEUE};
use armd_ipc_types::{Command, Diagnostics, Event, Reply, Setpoint, State, TrajectoryPoint};
use std::collections::VecDeque;

/// Inputs waiting for the next cycle and everything the cycles published.
#[derive(Debug, Default)]
pub struct MemoryBus {
    setpoints: VecDeque<Setpoint>,
    points: VecDeque<TrajectoryPoint>,
    commands: VecDeque<Command>,
    /// Replies to the commands, in the order they were handled.
    pub replies: Vec<Reply>,
    /// Every state published.
    pub states: Vec<State>,
    /// Every event published.
    pub events: Vec<Event>,
    /// Every diagnostics sample published.
    pub diagnostics: Vec<Diagnostics>,
}

impl MemoryBus {
    /// An empty bus, with room for a full setpoint queue (bounded, so a stream never
    /// allocates, from its first setpoint on).
    pub fn new() -> Self {
        Self {
            setpoints: VecDeque::with_capacity(SETPOINT_QUEUE),
            ..Self::default()
        }
    }

    /// A setpoint for the next cycle; the oldest is dropped when [`SETPOINT_QUEUE`] are
    /// waiting (as iceoryx2's safe overflow does).
    pub fn send_setpoint(&mut self, sp: Setpoint) {
        if self.setpoints.len() == SETPOINT_QUEUE {
            self.setpoints.pop_front();
        }
        self.setpoints.push_back(sp);
    }

    /// A trajectory point for the next cycles.
    pub fn send_point(&mut self, p: TrajectoryPoint) {
        self.points.push_back(p);
    }

    /// A command for the next cycle; its reply lands in [`MemoryBus::replies`].
    pub fn send_command(&mut self, c: Command) {
        self.commands.push_back(c);
    }
}

impl Bus for MemoryBus {
    fn drain_setpoints(&mut self, mut f: impl FnMut(&Setpoint)) -> bool {
        let full = self.setpoints.len() >= SETPOINT_QUEUE;
        while let Some(sp) = self.setpoints.pop_front() {
            f(&sp);
        }
        full
    }

    fn drain_points(&mut self, mut f: impl FnMut(&TrajectoryPoint)) {
        for _ in 0..POINTS_PER_CYCLE {
            match self.points.pop_front() {
                Some(p) => f(&p),
                None => break,
            }
        }
    }

    fn handle_commands(&mut self, mut f: impl FnMut(&Command) -> Reply) {
        while let Some(c) = self.commands.pop_front() {
            let reply = f(&c);
            self.replies.push(reply);
        }
    }

    fn publish_state(&mut self, s: &State) -> bool {
        self.states.push(*s);
        true
    }

    fn publish_event(&mut self, e: &Event) -> bool {
        self.events.push(*e);
        true
    }

    fn publish_diagnostics(&mut self, d: &Diagnostics) -> bool {
        self.diagnostics.push(*d);
        true
    }
}
