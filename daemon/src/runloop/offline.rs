//! The cycle without iceoryx2 (feature `fuzzing`): the same steps as [`Daemon::cycle`], in
//! the same order, with the setpoints and commands that a client wrote into shared memory
//! handed in directly. The fuzz targets in `daemon/fuzz` drive the daemon through it, so
//! they exercise the real validation, dispatch and control code without creating shared
//! memory per input.

use super::Daemon;
use crate::plant::Plant;
use crate::rt::Tick;
use crate::supervisor::PendingEvent;
use armd_ipc_types::{Command, Reply, Setpoint, State};

impl<P: Plant> Daemon<P> {
    /// The cycle's start: read the plant, estimate velocity, check the limits. Returns the
    /// cycle time to pass to the other steps.
    pub fn offline_begin(&mut self, tick: &Tick) -> u64 {
        self.sense(tick)
    }

    /// A setpoint received this cycle (all of them come before the commands).
    pub fn offline_setpoint(&mut self, t: u64, sp: &Setpoint) {
        self.offer(t, sp);
    }

    /// A command received this cycle, and the reply the daemon sends.
    pub fn offline_command(&mut self, t: u64, cmd: &Command) -> Reply {
        self.dispatch(cmd, t)
    }

    /// The cycle's end: control, saturate, write the plant; returns the state the cycle
    /// publishes and hands over each event it publishes.
    pub fn offline_end(&mut self, tick: &Tick, mut on_event: impl FnMut(&PendingEvent)) -> State {
        self.actuate(tick.deadline_ns);
        let state = self.state(tick);
        while let Some(e) = self.sup.events.pop() {
            on_event(&e);
        }
        self.seq += 1;
        state
    }

    /// Everything a command may change (mode, targets, holder, events, controller and
    /// gains), as text: equal before and after a refused command.
    pub fn offline_decision_state(&self) -> String {
        format!("{:?} {:?}", self.sup, self.core)
    }
}
