//! Velocity estimation, control laws and the per-cycle control step.

mod core;
mod filter;
mod gains;
mod laws;
mod pid;

pub use self::core::{ControlCore, ControlOutput};
pub use filter::VelocityFilter;
pub use gains::GainLayout;
pub use laws::{AnyController, ComputedTorque, ModelFeedforward, PidFeedforward, ZeroTorque};
pub use pid::{Pid, PidGains};

use crate::traj::Setpoint;
use crate::Joints;

/// What a controller sees each cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlInput {
    /// Measured joint angles, rad.
    pub q: Joints,
    /// Estimated joint speeds, rad/s.
    pub qd: Joints,
    /// Desired state.
    pub des: Setpoint,
    /// Control period, s.
    pub dt: f64,
}

/// A control law. `update` runs in the real-time cycle: it must not allocate or block.
pub trait Controller {
    /// The name used in configs and on the command line.
    fn name(&self) -> &'static str;
    /// Forgets integrator state (on enable, on a new step).
    fn reset(&mut self);
    /// Real-time: the torque to command, before saturation, N·m.
    fn update(&mut self, input: &ControlInput) -> Joints;
}

/// Clamps each torque to ±`tau_max`. Real-time safe.
pub fn saturate(tau: &Joints, tau_max: &Joints) -> Joints {
    tau.zip_map(tau_max, |t, m| t.clamp(-m, m))
}
