//! The command line.

use clap::Parser;
use std::path::PathBuf;

/// armd as a ROS 2 node: joint states, the robot description and the Trigger services, on
/// DDS (what a stock ROS 2 Jazzy speaks).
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
    /// Follow /arm/joint_trajectory and serve enable, disable and reset (e-stop is served
    /// always). Without it the node only publishes: DDS authenticates nobody (docs/ros2.md).
    #[arg(long)]
    pub allow_commands: bool,
    /// Do not publish /tf (for users who run robot_state_publisher on /robot_description
    /// and /joint_states, which publishes the same frames).
    #[arg(long)]
    pub no_tf: bool,
    /// How long to wait for a reply of the daemon, ms.
    #[arg(long, default_value_t = 2000)]
    pub timeout_ms: u64,
}
