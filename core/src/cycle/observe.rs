//! Hooks between the steps of one cycle, for checks that must see the loop mid-cycle
//! (the fuzz targets' invariants: a refused command changed nothing, a setpoint is counted
//! once). [`ControlLoop::cycle`] runs with [`Unobserved`], whose empty hooks compile away,
//! so the observed cycle and the daemon's are the same code.

use super::ControlLoop;
use armd_ipc_types::{Command, Reply, Setpoint};

/// Called by [`ControlLoop::cycle_observed`] between its steps; every hook defaults to
/// nothing.
pub trait Observer<P> {
    /// After the plant was read, the velocity estimated and the limits checked.
    fn after_sense(&mut self, _: &ControlLoop<P>) {}
    /// Before a received setpoint is offered to the supervisor.
    fn before_setpoint(&mut self, _: &ControlLoop<P>) {}
    /// After it was (accepted or rejected).
    fn after_setpoint(&mut self, _: &ControlLoop<P>, _: &Setpoint) {}
    /// Before a command is executed.
    fn before_command(&mut self, _: &ControlLoop<P>) {}
    /// After it was, with the reply the cycle sends.
    fn after_command(&mut self, _: &ControlLoop<P>, _: &Command, _: &Reply) {}
    /// Before the control law runs and the torque is written.
    fn before_actuate(&mut self, _: &ControlLoop<P>) {}
}

/// No hooks: the daemon's cycle.
pub struct Unobserved;

impl<P> Observer<P> for Unobserved {}
