//! Trajectories for armd, built and checked before anything moves: the one home of what
//! `arm-traj` builds from its arguments and files, what `armctl sim` simulates, and what the
//! ROS 2 node (`arm-ros2`) and the bridge (`arm-zenoh`) make of a JointTrajectory.
//!
//! [`build`] turns a [`Source`] (a step, the report's cubic and Cartesian paths, an
//! excitation, a waypoint [`file`], a straight [`line`] of the tip) into a [`Plan`] from the pose the arm holds; [`check`]
//! refuses a plan the daemon would refuse part-way (reach, soft limits, speed, the path
//! between the points sent, the safe volume) and [`check::predict`] runs it through the
//! offline simulator; [`ros`] does the same for ROS 2 messages by joint_trajectory_controller's
//! rules; [`stream`] sends a plan ahead into the daemon's trajectory buffer and follows it.
//! With the `clap` feature, `args` holds the flags of the plans that both `arm-traj` and
//! `armctl sim` build.

#![deny(missing_docs)]

#[cfg(any(feature = "clap", test))]
pub mod args;
pub mod build;
pub mod check;
pub mod file;
pub mod line;
mod motion;
mod refusal;
pub mod ros;
pub mod stream;

pub use build::{plan, Plan, Source, SourceError};
pub use check::{check, predict, Prediction};
pub use refusal::PlanError;
pub use stream::StreamError;
