//! `armctl demo`: the whole system at work. Starts `armd` on the simulated plant if none is
//! running, tracks the report's circle and figure-eight with PID + feed-forward and with
//! computed torque while `arm-logger` records each run (CSV and MCAP), prints the tracking
//! metrics per controller, plots each x–z path, and stops what it started.

use super::live::{connect, timeout};
use super::plot_csv;
use super::tools::sibling;
use crate::cli::{DemoArgs, PlotKind};
use anyhow::{anyhow, bail, Context};
use armd_client::{check, command, mode_text, outln, select_controller, ConnectError, Connection};
use armd_ipc_types::{CommandCode, ControllerCode, Mode};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// One tracked run.
struct Run {
    controller: &'static str,
    traj: &'static str,
    metrics: Value,
    lost: u64,
    csv: PathBuf,
    mcap: Option<PathBuf>,
    plot: PathBuf,
}

pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("."));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let prefix = &args.daemon.prefix;
    let mut daemon = ensure_daemon(prefix, &out)?;
    let result = run_all(args, &out);
    let mut shown = Ok(());
    if let Some(child) = daemon.as_mut() {
        stop(child, libc::SIGTERM);
        shown = outln!("stopped the armd this demo started");
    }
    // A failure of the runs comes before a closed stdout (a quiet end).
    let runs = result?;
    shown?;
    print_table(&runs)?;
    Ok(())
}

/// Connects to a running daemon, or starts one on the simulated plant and waits for it.
fn ensure_daemon(prefix: &str, out: &Path) -> anyhow::Result<Option<Child>> {
    match Connection::connect(prefix, "armctl-demo") {
        Ok(_) => {
            outln!("using the armd already running on `{prefix}`")?;
            return Ok(None);
        }
        Err(ConnectError::NoDaemon { .. }) => {}
        Err(e) => return Err(e.into()),
    }
    let log = out.join("armd.log");
    let mut child = Command::new(sibling("armd"))
        .args(["--prefix", prefix])
        .stdout(Stdio::null())
        .stderr(
            std::fs::File::create(&log)
                .with_context(|| format!("cannot create {}", log.display()))?,
        )
        .spawn()
        .context("cannot start armd (is it built? cargo build --release --workspace)")?;
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        if let Some(status) = child.try_wait()? {
            bail!("armd exited with {status} at start; see {}", log.display());
        }
        if Connection::connect(prefix, "armctl-demo").is_ok() {
            let shown = outln!(
                "started armd on the simulated plant (prefix `{prefix}`, log {})",
                log.display()
            );
            if let Err(e) = shown {
                // Nobody reads on: stop the daemon this demo started.
                stop(&mut child, libc::SIGTERM);
                return Err(e.into());
            }
            return Ok(Some(child));
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    stop(&mut child, libc::SIGKILL);
    bail!("armd did not come up within 10 s; see {}", log.display())
}

fn stop(child: &mut Child, signal: libc::c_int) {
    // SAFETY: signalling a child process this function's caller spawned.
    unsafe { libc::kill(child.id() as libc::pid_t, signal) };
    let _ = child.wait();
}

fn run_all(args: &DemoArgs, out: &Path) -> anyhow::Result<Vec<Run>> {
    let d = &args.daemon;
    let conn = connect(d)?;
    let status = conn.request(command(CommandCode::GetStatus), timeout(d))?;
    match Mode::from_code(status.mode) {
        Some(Mode::Faulted | Mode::EStopped) => {
            bail!(
                "armd is {}: run `armctl reset` first",
                mode_text(status.mode)
            )
        }
        Some(Mode::Disabled) => {
            check(&conn.request(command(CommandCode::Enable), timeout(d))?)
                .map_err(|r| anyhow!("enable refused: {r}"))?;
        }
        _ => {}
    }
    let mut runs = Vec::new();
    for (controller, code) in [
        ("pid-ff", ControllerCode::PidFf),
        ("ctc", ControllerCode::Ctc),
    ] {
        check(&conn.request(select_controller(code), timeout(d))?)
            .map_err(|r| anyhow!("controller refused: {r}"))?;
        for traj in ["circle", "infinity"] {
            outln!("{traj} with {controller} …")?;
            runs.push(track(&d.prefix, out, controller, traj)?);
        }
    }
    Ok(runs)
}

/// Records one arm-traj run with arm-logger and plots it.
fn track(
    prefix: &str,
    out: &Path,
    controller: &'static str,
    traj: &'static str,
) -> anyhow::Result<Run> {
    let name = format!("{traj}-{controller}");
    let mut logger = Command::new(sibling("arm-logger"))
        .args([
            "--prefix", prefix, "--format", "both", "--json", "--name", &name, "--out",
        ])
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("cannot start arm-logger")?;
    let csv = wait_for_file(out, &name, "csv", &mut logger)?;
    let traj_out = Command::new(sibling("arm-traj"))
        .args(["--prefix", prefix, "--json", "--no-progress", traj])
        .output()
        .context("cannot run arm-traj")?;
    // SAFETY: signalling our own child; SIGINT makes the logger close its files cleanly.
    unsafe { libc::kill(logger.id() as libc::pid_t, libc::SIGINT) };
    let logged = logger.wait_with_output()?;
    if !traj_out.status.success() {
        bail!(
            "arm-traj {traj} failed: {}",
            String::from_utf8_lossy(&traj_out.stderr).trim()
        );
    }
    let metrics: Value =
        serde_json::from_slice(&traj_out.stdout).context("arm-traj printed no JSON metrics")?;
    let summary: Value = serde_json::from_slice(&logged.stdout).unwrap_or(Value::Null);
    let lost = summary["missing_samples"]
        .as_u64()
        .or_else(|| summary["lost"].as_u64())
        .unwrap_or(0);
    let plot = out.join(format!("{name}.png"));
    plot_csv::plot_file(&csv, PlotKind::Xz, &plot, &format!("{traj} — {controller}"))?;
    let mcap = csv.with_extension("mcap");
    Ok(Run {
        controller,
        traj,
        metrics,
        lost,
        mcap: mcap.exists().then_some(mcap),
        csv,
        plot,
    })
}

/// The logger's first file for `name`, once it exists (the recording has started).
fn wait_for_file(dir: &Path, name: &str, ext: &str, logger: &mut Child) -> anyhow::Result<PathBuf> {
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if let Some(status) = logger.try_wait()? {
            bail!("arm-logger exited with {status} before recording");
        }
        let mut found: Vec<PathBuf> = std::fs::read_dir(dir)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                let file = p
                    .file_name()
                    .map(|f| f.to_string_lossy().into_owned())
                    .unwrap_or_default();
                file.starts_with(&format!("{name}-")) && p.extension().is_some_and(|e| e == ext)
            })
            .collect();
        found.sort();
        if let Some(first) = found.into_iter().next() {
            return Ok(first);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    bail!("arm-logger wrote no {ext} file for {name} within 5 s")
}

fn print_table(runs: &[Run]) -> std::io::Result<()> {
    let f = |v: &Value, k: &str| v[k].as_f64().map_or("-".into(), |x| format!("{x:.4}"));
    outln!()?;
    outln!(
        "{:<10} {:<9} {:>14} {:>14} {:>14} {:>14} {:>6}",
        "controller",
        "path",
        "RMS err (in)",
        "max err (in)",
        "RMS err (rad)",
        "max err (rad)",
        "lost"
    )?;
    for r in runs {
        outln!(
            "{:<10} {:<9} {:>14} {:>14} {:>14} {:>14} {:>6}",
            r.controller,
            r.traj,
            f(&r.metrics, "rms_cartesian_in"),
            f(&r.metrics, "max_cartesian_in"),
            f(&r.metrics, "rms_joint_rad"),
            f(&r.metrics, "max_joint_rad"),
            r.lost
        )?;
    }
    outln!()?;
    for r in runs {
        let mcap = r
            .mcap
            .as_ref()
            .map_or(String::new(), |m| format!(", {}", m.display()));
        outln!(
            "{} {}: {}{mcap}, plot {}",
            r.traj,
            r.controller,
            r.csv.display(),
            r.plot.display()
        )?;
    }
    Ok(())
}
