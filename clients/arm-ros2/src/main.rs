//! `arm-ros2`: armd as a ROS 2 node over DDS (ros2-client on RustDDS), one more client of
//! the daemon's services: `/joint_states`, `/robot_description`, `/tf`, and (with
//! `--allow-commands`) `/arm/joint_trajectory` and Trigger services for enable, disable,
//! reset; e-stop always.
//! docs/ros2.md is the user's page.

mod clock;
mod control;
mod dds;
mod msgs;
mod node;
mod tf;
mod traj;
mod urdf;

use anyhow::Context as _;
use armd_client::exit::{exit_code, input_error};
use armd_config::Config;
use clap::Parser;
use signal_hook::consts::{SIGINT, SIGTERM};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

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

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("arm-ros2: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}

fn run(cli: &Cli) -> anyhow::Result<()> {
    if cli.rate_hz > 1000.0 {
        return Err(anyhow::Error::new(input_error(format!(
            "--rate-hz {} is above the daemon's 1 kHz: no new state to publish",
            cli.rate_hz
        ))));
    }
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, stop.clone())
            .and_then(|_| signal_hook::flag::register(sig, stop.clone()))
            .context("cannot install the signal handlers")?;
    }
    let cfg = match &cli.config {
        Some(path) => Config::from_file(path).map_err(input_error)?,
        None => Config::default(),
    };
    let env = dds::Env::from_process().map_err(input_error)?;
    node::run(cli, &cfg, &env, &stop)
}
