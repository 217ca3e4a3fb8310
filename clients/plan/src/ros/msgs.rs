//! trajectory_msgs/msg/JointTrajectory (Jazzy) as serde structs in the .msg field order,
//! with the builtin_interfaces and std_msgs types it holds: the CDR layout both DDS and
//! rmw_zenoh carry.

use serde::{Deserialize, Serialize};

/// builtin_interfaces/Time.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// Nanoseconds since the epoch (0: "now" in a trajectory's header).
    pub fn to_nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// The time `ns` nanoseconds since the epoch.
    pub fn from_nanos(ns: i64) -> Self {
        Self {
            sec: ns.div_euclid(1_000_000_000) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }
}

/// std_msgs/Header.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Header {
    /// When (0: now).
    pub stamp: Time,
    /// The frame (unused by armd).
    pub frame_id: String,
}

/// builtin_interfaces/Duration.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct RosDuration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

/// trajectory_msgs/JointTrajectoryPoint.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    /// Joint angles, rad, in `joint_names`' order.
    pub positions: Vec<f64>,
    /// Joint speeds, rad/s (empty: none given).
    pub velocities: Vec<f64>,
    /// Joint accelerations, rad/s² (empty: none given).
    pub accelerations: Vec<f64>,
    /// Efforts (armd ignores them).
    pub effort: Vec<f64>,
    /// Time from the trajectory's start.
    pub time_from_start: RosDuration,
}

/// trajectory_msgs/JointTrajectory.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct JointTrajectory {
    /// The start time (0: on receipt).
    pub header: Header,
    /// The joints the points' values are for, in their order.
    pub joint_names: Vec<String>,
    /// The points, in time order.
    pub points: Vec<JointTrajectoryPoint>,
}

#[cfg(feature = "ros2-client")]
impl ros2_client::Message for JointTrajectory {}
