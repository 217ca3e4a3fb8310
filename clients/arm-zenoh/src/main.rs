//! `arm-zenoh`: attaches to armd over iceoryx2 like any client and serves it on Zenoh under
//! `armd/<robot>/…` (docs/remote.md). The control loop is untouched: the bridge is one more
//! client, and remote trajectories go into the daemon's time-stamped buffer.

mod bridge;
mod control;
mod ros2;
mod ros2_traj;

use anyhow::{bail, Context};
use armd_remote::session::{self, Role};
use armd_remote::Keys;
use clap::Parser;
use signal_hook::consts::{SIGINT, SIGTERM};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Serve armd on Zenoh: state, events and diagnostics as publications, commands as a
/// queryable, trajectories into the daemon's buffer, a liveliness token per robot.
#[derive(Debug, Parser)]
#[command(
    version,
    after_help = "Example:\n  arm-zenoh --listen tcp/127.0.0.1:7447"
)]
pub struct Args {
    /// The daemon's iceoryx2 service prefix.
    #[arg(long, default_value_t = armd_client::default_prefix())]
    pub prefix: String,
    /// The robot's name: every key expression is under `armd/<robot>/`.
    #[arg(long, default_value_t = armd_remote::keys::default_robot())]
    pub robot: String,
    /// Listen for Zenoh sessions here (e.g. tcp/127.0.0.1:7447); repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Connect to a Zenoh router or peer here; repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// A Zenoh JSON5 configuration (TLS, authentication, access control: see
    /// config/arm-zenoh.json5); --listen and --connect, when given, replace its endpoint
    /// lists. Multicast scouting is turned off whatever it says.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Publish at most this many states per second (0: every sample the daemon publishes).
    #[arg(long, default_value_t = 0.0, value_parser = rate)]
    pub state_hz: f64,
    /// The ROS 2 domain of `/joint_states` (ROS_DOMAIN_ID; 0 to 232).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=232))]
    pub ros_domain: u32,
    /// Do not appear on ROS 2 (no `/joint_states`, no `/arm/joint_trajectory`, no
    /// `@ros2_lv` tokens).
    #[arg(long)]
    pub no_ros2: bool,
}

fn rate(s: &str) -> Result<f64, String> {
    let v = armd_client::args::finite(s)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("`{s}` must be >= 0"))
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("arm-zenoh: {}", armd_client::exit::describe(&e));
            ExitCode::from(armd_client::exit::exit_code(&e))
        }
    }
}

fn run(args: &Args) -> anyhow::Result<()> {
    let keys = Keys::new(&args.robot).map_err(armd_client::exit::input_error)?;
    if args.listen.is_empty() && args.connect.is_empty() && args.config.is_none() {
        bail!(armd_client::exit::input_error(
            "give --listen, --connect or --config: arm-zenoh never picks an endpoint itself"
        ));
    }
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, stop.clone())
            .and_then(|_| signal_hook::flag::register(sig, stop.clone()))
            .context("cannot install the signal handlers")?;
    }
    let config = session::config(
        Role::Peer,
        &args.listen,
        &args.connect,
        args.config.as_deref(),
    )
    .map_err(armd_client::exit::input_error)?;
    // Before anything is opened: a secret others can read is refused, not served with.
    session::check_secrets(&config, args.config.as_deref())
        .map_err(armd_client::exit::input_error)?;
    let conn = armd_client::Connection::connect(&args.prefix, "arm-zenoh")?;
    let session = session::open(config, "for the bridge")?;
    bridge::Bridge::new(&conn, &session, &keys, args)?.run(&stop)
}
