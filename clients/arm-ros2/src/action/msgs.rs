//! control_msgs/action/FollowJointTrajectory (Jazzy, control_msgs 5.8.0) as serde structs in
//! the .action's field order, with the geometry and trajectory messages it holds: DDS
//! matches the action's topics and services on the type names and this CDR layout.

use crate::msgs::{Header, JointTrajectory, JointTrajectoryPoint, RosDuration, Transform, Vector3};
use ros2_client::Message;
use serde::{Deserialize, Serialize};

/// control_msgs/JointTolerance: 0 = the server's default, −1 = not enforced.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct JointTolerance {
    pub name: String,
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

/// control_msgs/JointComponentTolerance (for multi-DOF joints, which this arm has none of).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct JointComponentTolerance {
    pub joint_name: String,
    pub component: u16,
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

/// geometry_msgs/Twist.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// trajectory_msgs/MultiDOFJointTrajectoryPoint.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct MultiDofPoint {
    pub transforms: Vec<Transform>,
    pub velocities: Vec<Twist>,
    pub accelerations: Vec<Twist>,
    pub time_from_start: RosDuration,
}

/// trajectory_msgs/MultiDOFJointTrajectory.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct MultiDofTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<MultiDofPoint>,
}

/// The goal.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Goal {
    pub trajectory: JointTrajectory,
    pub multi_dof_trajectory: MultiDofTrajectory,
    pub path_tolerance: Vec<JointTolerance>,
    pub component_path_tolerance: Vec<JointComponentTolerance>,
    pub goal_tolerance: Vec<JointTolerance>,
    pub component_goal_tolerance: Vec<JointComponentTolerance>,
    pub goal_time_tolerance: RosDuration,
}
impl Message for Goal {}

/// The result's error codes.
pub mod code {
    pub const SUCCESSFUL: i32 = 0;
    pub const INVALID_GOAL: i32 = -1;
    pub const INVALID_JOINTS: i32 = -2;
    pub const OLD_HEADER_TIMESTAMP: i32 = -3;
    pub const PATH_TOLERANCE_VIOLATED: i32 = -4;
    pub const GOAL_TOLERANCE_VIOLATED: i32 = -5;
}

/// The result.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Outcome {
    pub error_code: i32,
    pub error_string: String,
}
impl Message for Outcome {}

/// The feedback.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Feedback {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub desired: JointTrajectoryPoint,
    pub actual: JointTrajectoryPoint,
    pub error: JointTrajectoryPoint,
    pub multi_dof_joint_names: Vec<String>,
    pub multi_dof_desired: MultiDofPoint,
    pub multi_dof_actual: MultiDofPoint,
    pub multi_dof_error: MultiDofPoint,
}
impl Message for Feedback {}
