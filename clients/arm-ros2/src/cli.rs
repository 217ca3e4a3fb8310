//! The command line.

use clap::Parser;
use std::path::PathBuf;

/// armd as a ROS 2 node: joint states, the robot description, /tf, the Trigger services,
/// /arm/joint_trajectory and the FollowJointTrajectory action, on DDS (what a stock ROS 2
/// Jazzy speaks).
#[derive(Debug, Parser)]
#[command(version)]
pub struct Cli {
    /// The daemon's service prefix.
    #[arg(long, default_value_t = armd_client::default_prefix())]
    pub prefix: String,
    /// The daemon's configuration file (the link length for the description); the shipped
    /// defaults when absent. The limits come from the running daemon.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The ROS 2 node's name.
    #[arg(long, default_value = "armd")]
    pub node_name: String,
    /// The node's namespace; the topics are absolute (/joint_states, /robot_description).
    #[arg(long, default_value = "/")]
    pub namespace: String,
    /// /joint_states per second (joint_state_broadcaster publishes at the controller
    /// manager's rate, 100 Hz in ros2_control's examples).
    #[arg(long, default_value_t = 100.0, value_parser = armd_client::args::positive)]
    pub rate_hz: f64,
    /// Follow /arm/joint_trajectory and /arm/follow_joint_trajectory goals and serve enable,
    /// disable and reset (e-stop is served always). Without it the node only publishes: DDS authenticates nobody (docs/ros2.md).
    #[arg(long)]
    pub allow_commands: bool,
    /// Do not publish /tf (for users who run robot_state_publisher on /robot_description
    /// and /joint_states, which publishes the same frames).
    #[arg(long)]
    pub no_tf: bool,
    /// The action's default path tolerance on every joint's position, rad (a goal's own
    /// path_tolerance overrides it; 0: not enforced, joint_trajectory_controller's default).
    #[arg(long, default_value_t = 0.0, value_parser = armd_client::args::non_negative)]
    pub path_tolerance_rad: f64,
    /// The action's default goal tolerance on every joint's position, rad (0: not enforced).
    #[arg(long, default_value_t = 0.0, value_parser = armd_client::args::non_negative)]
    pub goal_tolerance_rad: f64,
    /// The action's default goal tolerance on every joint's speed, rad/s: at rest within it
    /// (JTC's stopped_velocity_tolerance).
    #[arg(long, default_value_t = 0.01, value_parser = armd_client::args::non_negative)]
    pub stopped_velocity_tolerance: f64,
    /// The action's default time after a trajectory's end to be within the goal tolerances,
    /// s (0: no limit, as JTC's constraints.goal_time).
    #[arg(long, default_value_t = 0.0, value_parser = armd_client::args::non_negative)]
    pub goal_time_tolerance_s: f64,
    /// How long to wait for a reply of the daemon, ms.
    #[arg(long, default_value_t = 2000)]
    pub timeout_ms: u64,
}

impl Cli {
    /// The action's default tolerances, the same on every joint.
    pub fn tolerances(&self) -> crate::action::watch::Tolerances {
        use crate::action::watch::{Tol, Tolerances};
        Tolerances {
            path: [Tol {
                position: self.path_tolerance_rad,
                velocity: 0.0,
            }; 3],
            goal: [Tol {
                position: self.goal_tolerance_rad,
                velocity: self.stopped_velocity_tolerance,
            }; 3],
            goal_time_s: self.goal_time_tolerance_s,
        }
    }
}
