//! The arm's model: kinematics and rigid-body dynamics. No I/O, no allocation.

mod dynamics;
mod kinematics;
pub mod regressor;

pub use dynamics::ArmModel;
pub use kinematics::{IkError, Kinematics};
