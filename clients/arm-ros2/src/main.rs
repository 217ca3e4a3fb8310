//! `arm-ros2`: armd as a ROS 2 node over DDS (ros2-client on RustDDS), one more client of
//! the daemon's services: `/joint_states`, `/robot_description`, `/tf`, and (with
//! `--allow-commands`) `/arm/joint_trajectory`, the `/arm/follow_joint_trajectory` action
//! and Trigger services for enable, disable, reset; e-stop always.
//! docs/ros2.md is the user's page.

mod action;
mod cli;
mod control;
mod dds;
mod msgs;
mod node;
mod tf;
mod urdf;

use anyhow::Context as _;
use armd_client::exit::{exit_code, input_error};
use armd_config::Config;
use clap::Parser;
use cli::Cli;
use signal_hook::consts::{SIGINT, SIGTERM};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("arm-ros2: {}", armd_client::exit::describe(&e));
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
