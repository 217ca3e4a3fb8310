//! `arm-traj`: takes control of armd and sends a trajectory ahead into the daemon's
//! buffer, then follows its execution in the state stream. `main` wires the steps together;
//! the work lives in armd-plan (trajectory and checks), `stream` (the daemon side) and
//! `report`.

mod cli;
mod report;
mod stream;

use anyhow::Context;
use armd_config::{Config, ControllerKind};
use armd_core::Joints;
use clap::Parser;
use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
use std::io::IsTerminal;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// The iceoryx2 node name and the control holder's name that other clients are shown.
pub const CLIENT_NAME: &str = "arm-traj";

/// Exit code after Ctrl-C (128 + SIGINT).
const INTERRUPTED: u8 = 130;

use armd_client::exit::exit_code;
use armd_client::{out, outln};

/// Wraps an error as bad input (exit 2), as this program's error type.
pub fn input_error(e: impl std::fmt::Display) -> anyhow::Error {
    armd_client::exit::input_error(e).into()
}

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    match run(&cli) {
        Ok(code) => code,
        // Not reached from the report (see `run`); any other write to a closed stdout.
        Err(e) if armd_client::out::closed(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("arm-traj: {}", armd_client::exit::describe(&e));
            ExitCode::from(exit_code(&e))
        }
    }
}

fn run(cli: &cli::Cli) -> anyhow::Result<ExitCode> {
    let stop = Arc::new(AtomicBool::new(false));
    // The first signal (Ctrl-C, SIGTERM, or the terminal closing) stops the stream: control
    // is released and the arm holds. A second one kills a client that is stuck, and the
    // daemon's setpoint watchdog holds the arm.
    for sig in [SIGINT, SIGTERM, SIGHUP] {
        signal_hook::flag::register_conditional_shutdown(sig, INTERRUPTED.into(), stop.clone())
            .and_then(|_| signal_hook::flag::register(sig, stop.clone()))
            .context("cannot install the signal handlers")?;
    }
    let cfg = match &cli.config {
        Some(path) => Config::from_file(path).map_err(input_error)?,
        None => Config::default(),
    };
    let refused = |e: armd_plan::PlanError| input_error(format!("trajectory refused: {e}"));
    let kin = armd_core::model::Kinematics::new(cfg.model.link_length_in);
    let source = cli.kind.source(kin).map_err(input_error)?;
    let timeout = Duration::from_millis(cli.timeout_ms);
    let pacing = pacing(cli, &cfg).map_err(input_error)?;
    let conn = stream::connect(cli)?;
    // The largest buffer the daemon offers (clamped): the stream reads every sample.
    let states = conn.states(1024)?;
    let (status, now) = stream::ready(&*conn, &*states, &cfg, cli.enable, timeout)?;

    // Everything is checked before control is taken.
    let plan = armd_plan::plan(&source, &cfg, Joints::from(now.q_des)).map_err(refused)?;
    if let Some(d) = &plan.excitation {
        eprintln!("arm-traj: {}", d.summary());
    }
    armd_plan::check(&plan, &cfg, pacing.every_ns).map_err(refused)?;
    let predicted = match ControllerKind::from_code(status.controller) {
        Some(kind) => Some(
            armd_plan::predict(&plan, &cfg, kind, &status.gains, Joints::from(now.q))
                .map_err(refused)?,
        ),
        None => None,
    };
    if stop.load(Ordering::Relaxed) {
        return Ok(ExitCode::from(INTERRUPTED));
    }
    let publisher = conn.trajectory()?;
    let events = conn.events()?;
    let (token, granted_seq) = stream::take(&*conn, timeout)?;
    let mut run = stream::Streamer {
        stream: armd_plan::stream::Stream {
            conn: &*conn,
            states: &*states,
            events: &*events,
            publisher: &*publisher,
            token,
            granted_seq,
            plan: &plan,
            cfg: &cfg,
            pacing,
            stop: &stop,
            tail_ns: 0,
            after_seq: 0,
        },
        progress: !cli.no_progress && std::io::stdout().is_terminal(),
    }
    .run();
    let released = stream::release(&*conn, token, timeout);

    // Control is released by now. A closed stdout (`arm-traj … | head -0`) loses the report
    // and nothing else: the exit status stays the run's (see `armd_client::out`).
    let printed = if cli.json {
        outln!("{}", report::json(&plan, &run, predicted.as_ref()))
    } else {
        out!("{}", report::text(&plan, &run, predicted.as_ref()))
    };
    if let Some(e) = run.failure.take() {
        if let Err(r) = released {
            eprintln!("arm-traj: {r:#}");
        }
        return Err(e);
    }
    released?;
    match printed {
        Err(e) if !armd_client::out::is_closed(&e) => {
            return Err(anyhow::Error::new(e).context("cannot write the report"));
        }
        _ => {}
    }
    Ok(if run.stats.interrupted {
        ExitCode::from(INTERRUPTED)
    } else {
        ExitCode::SUCCESS
    })
}

/// Point spacing and look-ahead from the flags, refused when the buffer cannot hold the
/// look-ahead or points would come faster than the loop runs.
fn pacing(cli: &cli::Cli, cfg: &Config) -> Result<armd_plan::stream::Pacing, String> {
    let rate = f64::from(cfg.loop_.rate_hz);
    if cli.point_hz > rate {
        return Err(format!(
            "--point-hz {} is faster than the loop (loop.rate_hz = {rate})",
            cli.point_hz
        ));
    }
    let points = cli.lookahead_s * cli.point_hz;
    let capacity = armd_core::supervisor::TRAJ_CAPACITY as f64;
    // A margin for the points in flight, which count against the buffer too.
    if points > capacity - 64.0 {
        return Err(format!(
            "--lookahead-s {} at --point-hz {} is {points:.0} points, more than armd's \
             trajectory buffer holds ({capacity} points, less 64 in flight): lower one of them",
            cli.lookahead_s, cli.point_hz
        ));
    }
    Ok(armd_plan::stream::Pacing {
        every_ns: (1e9 / cli.point_hz).round() as u64,
        lookahead_ns: (cli.lookahead_s * 1e9).round() as u64,
    })
}
