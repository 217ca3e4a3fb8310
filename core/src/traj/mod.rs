//! Trajectories: desired joint angle, velocity and acceleration as functions of time.
//!
//! Sampling is real-time safe (no allocation); building one may allocate.

mod cartesian;
pub mod excite;
mod jet;
mod lead_in;
pub mod otg;
mod poly;
mod three_point;

pub use cartesian::{CartesianPath, Shape};
pub use excite::{Excitation, ExciteParams};
pub use jet::Jet;
pub use lead_in::LeadIn;
pub use otg::{Generator, Motion, MotionLimits};
pub use poly::{Order, PolySegments, Segment, Waypoint};
pub use three_point::ThreePoint;

use crate::model::IkError;
use crate::{Cartesian, Joints};
use thiserror::Error;

/// A desired state: q (rad), q̇ (rad/s), q̈ (rad/s²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// Joint angles, rad.
    pub q: Joints,
    /// Joint velocities, rad/s.
    pub qd: Joints,
    /// Joint accelerations, rad/s².
    pub qdd: Joints,
}

impl Setpoint {
    /// At rest at `q`.
    pub fn rest(q: Joints) -> Self {
        Self {
            q,
            qd: Joints::zeros(),
            qdd: Joints::zeros(),
        }
    }
}

/// Why a trajectory cannot be followed.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum TrajError {
    /// A point of a Cartesian path has no joint solution (or no joint rates).
    #[error("at t = {t_s:.3} s the path reaches ({:.3}, {:.3}, {:.3}) in: {source}", point[0], point[1], point[2])]
    Unreachable {
        /// Time of the failing sample, s.
        t_s: f64,
        /// The tip position asked for there, inches.
        point: Cartesian,
        /// Why the kinematics failed.
        source: IkError,
    },
    /// Parameters that define no trajectory; the text names the rule they break.
    #[error("{0}")]
    Invalid(&'static str),
    /// The generator found no lead-in from the arm's pose to the trajectory's start.
    #[error("no lead-in to the trajectory's start")]
    LeadIn(#[source] otg::PlanError),
}

/// A desired motion over `[0, duration]`; it holds its last setpoint afterwards.
pub trait Trajectory {
    /// Real-time: the desired state at `t_s` seconds from the start.
    fn sample(&self, t_s: f64) -> Result<Setpoint, TrajError>;
    /// Length in seconds (after which the final setpoint holds).
    fn duration(&self) -> f64;

    /// Samples the whole trajectory every `dt_s` and returns the first failure, so that a
    /// trajectory is refused before anything moves.
    fn check(&self, dt_s: f64) -> Result<(), TrajError> {
        let n = (self.duration() / dt_s).ceil() as u64;
        (0..=n).try_for_each(|k| self.sample(k as f64 * dt_s).map(|_| ()))
    }
}

/// Holds one pose; as a step input, the target of the step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hold(pub Joints);

impl Trajectory for Hold {
    fn sample(&self, _: f64) -> Result<Setpoint, TrajError> {
        Ok(Setpoint::rest(self.0))
    }
    fn duration(&self) -> f64 {
        0.0
    }
}

impl<T: Trajectory + ?Sized> Trajectory for Box<T> {
    fn sample(&self, t_s: f64) -> Result<Setpoint, TrajError> {
        (**self).sample(t_s)
    }
    fn duration(&self) -> f64 {
        (**self).duration()
    }
}
