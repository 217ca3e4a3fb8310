//! ROS 2 trajectories, what both ROS 2 paths do with a `trajectory_msgs/msg/JointTrajectory`:
//! `arm-ros2` (DDS) and `arm-zenoh` (rmw_zenoh's wire). [`plan`] turns a message into the
//! daemon's trajectory points by joint_trajectory_controller's rules and checks them by the
//! daemon's own; [`Sender`] takes control and sends them, or stops the arm; [`progress`]
//! tells from the daemon's state how a trajectory sent fares.

pub mod msgs;
pub mod plan;
pub mod progress;
mod sender;

pub use plan::Refusal;
pub use sender::{Sender, Sent};

/// armd's joints as ROS 2 names them (URDF, /joint_states, trajectories).
pub const JOINTS: [&str; 3] = ["joint1", "joint2", "joint3"];
