//! Identification, measured through the live daemon: a simulated arm whose truth differs
//! from `[model]` (each p 7–15 % off, J1 10 %, other viscous friction, Coulomb friction
//! on, 2^20-count encoders, angle noise), one excitation recorded by arm-logger and
//! identified by `armctl identify`, validated on a second excitation; then the circle and
//! the figure-eight with ctc and model-ff on that arm with the nominal, the identified and
//! the true model (the oracle), and pid-ff as the model-free reference.

use crate::procs::{self, Proc};
use crate::report::{self, Row};
use crate::serial;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// The excitation's period and how many periods are recorded (the 30 s: 10 × 3).
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub period_s: u32,
    pub periods: u32,
}

const NOMINAL_P: [f64; 5] = [0.0300, 0.0128, 0.0076, 0.0753, 0.0298];
const NOMINAL_J1: f64 = 0.0167;
const NOMINAL_VISCOUS: [f64; 3] = [0.04, 0.04, 0.037];
const TRUE_P: [f64; 5] = [0.0330, 0.01178, 0.00851, 0.08131, 0.02712];
const TRUE_J1: f64 = 0.01837;
const TRUE_VISCOUS: [f64; 3] = [0.045, 0.035, 0.042];
const TRUE_COULOMB: [f64; 3] = [0.03, 0.04, 0.05];

fn client(name: &str) -> PathBuf {
    crate::release_bin(name)
}

/// The common part of every configuration: the plant as it really is.
fn plant() -> String {
    format!(
        "[limits]\nqd_max_rad_s = [40.0, 40.0, 40.0]\n\n\
         [plant]\nencoder_counts_per_rev = 1048576\nsensor_noise_rad = 2e-6\nnoise_seed = 7\n\n\
         [plant.truth]\np = {TRUE_P:?}\nj1_kg_m2 = {TRUE_J1}\n\
         viscous_friction = {TRUE_VISCOUS:?}\ncoulomb_friction_nm = {TRUE_COULOMB:?}\n"
    )
}

/// The oracle: the controller's model is the truth (and PID+FF's inertia from it).
fn oracle() -> String {
    format!(
        "{}\n[model]\np = {TRUE_P:?}\nj1_kg_m2 = {TRUE_J1}\nviscous_friction = \
         {TRUE_VISCOUS:?}\ncoulomb_friction_nm = {TRUE_COULOMB:?}\n\n[controller]\n\
         ff_inertia = [{TRUE_J1}, {}, {}]\n",
        plant(),
        TRUE_P[0],
        TRUE_P[1]
    )
}

fn run_json(cmd: &mut Command, what: &str) -> Result<Value, String> {
    let out = cmd
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("{what}: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "{what} exited with {:?}: {}",
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    serde_json::from_slice(&out.stdout).map_err(|e| format!("{what}: no JSON ({e})"))
}

fn armctl(prefix: &str, args: &[&str]) -> Result<(), String> {
    let out = Command::new(client("armctl"))
        .args(args)
        .args(["--prefix", prefix])
        .output()
        .map_err(|e| e.to_string())?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "armctl {args:?}: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

fn arm_traj(prefix: &str, config: &Path, args: &[&str]) -> Result<Value, String> {
    let mut cmd = Command::new(client("arm-traj"));
    cmd.args(["--prefix", prefix, "--no-progress", "--json", "--config"])
        .arg(config)
        .args(args);
    run_json(&mut cmd, &format!("arm-traj {args:?}"))
}

/// What the daemon drives: the built-in simulator, or arm-vdev (this binary) behind a
/// pseudo-terminal, both integrating the configuration's `[plant.truth]`.
#[derive(Clone)]
enum Link {
    Sim,
    Serial(PathBuf),
}

impl Link {
    fn name(&self) -> &'static str {
        match self {
            Link::Sim => "sim",
            Link::Serial(_) => "serial, arm-vdev",
        }
    }
}

/// A running daemon and, on the serial link, its device.
struct Daemon {
    armd: Proc,
    vdev: Option<serial::Vdev>,
}

impl Daemon {
    fn stop(self) {
        let _ = self.armd.terminate(Duration::from_secs(5));
        if let Some(v) = self.vdev {
            let _ = v.stop();
        }
    }
}

/// armd as shipped (FIFO 80, pinned) with `config`, up and publishing.
fn daemon(prefix: &str, config: &Path, link: &Link) -> Daemon {
    let mut extra = vec!["--config".to_string(), config.display().to_string()];
    let vdev = match link {
        Link::Sim => None,
        Link::Serial(bin) => {
            // A real board does not share the host's CPUs: the device runs at SCHED_FIFO
            // (below armd's 80) with the longest watchdog armd accepts
            // (serial.device_watchdog_max_ms), as this VM stalls a vCPU for tens of ms now
            // and then and the 50 ms default trips on it (a device fault ends the run).
            let cfg = config.display().to_string();
            let v = serial::Vdev::start_with(
                bin,
                &["--config", &cfg, "--watchdog-ms", "100", "--priority", "70"],
            );
            extra.extend([
                "--plant".into(),
                "serial".into(),
                "--port".into(),
                v.path.clone(),
            ]);
            Some(v)
        }
    };
    let armd = procs::spawn_armd(prefix, &extra);
    for _ in 0..100 {
        if armctl(prefix, &["status"]).is_ok() {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Daemon { armd, vdev }
}

/// Records one excitation with arm-logger (CSV); returns the file.
fn record(
    prefix: &str,
    config: &Path,
    dir: &Path,
    seed: u32,
    s: Settings,
) -> Result<PathBuf, String> {
    let out = dir.join(format!("excite-{seed}"));
    let mut cmd = Command::new(client("arm-logger"));
    cmd.args(["--prefix", prefix, "--format", "csv", "--out"])
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    let logger = Proc::spawn("arm-logger", &mut cmd);
    // A benchmark may wait: the logger is connected well within a second.
    std::thread::sleep(Duration::from_secs(1));
    let (seed, period, periods) = (
        seed.to_string(),
        s.period_s.to_string(),
        s.periods.to_string(),
    );
    let traj = arm_traj(
        prefix,
        config,
        &[
            "excite",
            "--seed",
            &seed,
            "--period-s",
            &period,
            "--periods",
            &periods,
        ],
    );
    logger.signal(libc::SIGINT);
    let _ = logger.wait_exit(Duration::from_secs(20));
    traj?;
    std::fs::read_dir(&out)
        .map_err(|e| e.to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "csv"))
        .ok_or_else(|| format!("no CSV in {}", out.display()))
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .map(|a| a.iter().filter_map(Value::as_f64).collect())
        .unwrap_or_default()
}

/// Largest relative error, %.
fn worst_pct(got: &[f64], truth: &[f64]) -> f64 {
    got.iter()
        .zip(truth)
        .map(|(g, t)| 100.0 * (g - t).abs() / t.abs())
        .fold(0.0, f64::max)
}

/// Tracking cases by name: the RMS tip error, in, or why there is none.
type Tracked = Vec<(String, Result<f64, String>)>;

/// The tracking cases on one daemon with `config`: each law on the circle and the
/// figure-eight.
fn track(prefix: &str, config: &Path, link: &Link, laws: &[&str]) -> Tracked {
    let armd = daemon(prefix, config, link);
    let mut out = Vec::new();
    for law in laws {
        for traj in ["circle", "infinity"] {
            let case = format!("{law} {traj}");
            let rms = armctl(prefix, &["enable"])
                .and_then(|()| armctl(prefix, &["controller", law]))
                .and_then(|()| arm_traj(prefix, config, &[traj]))
                .and_then(|v| {
                    v["rms_cartesian_in"]
                        .as_f64()
                        .ok_or_else(|| format!("{case}: no rms_cartesian_in: {v}"))
                });
            out.push((case, rms));
        }
    }
    armd.stop();
    out
}

/// The section's rows: the workflow on the built-in simulator, then through the serial
/// link (arm-vdev with the truth; ctc only).
pub fn rows(prefix: &str, s: Settings, ctx: &mut Vec<String>) -> Vec<Row> {
    let mut rows = workflow(prefix, s, &Link::Sim, &["ctc", "model-ff"], ctx);
    match serial::vdev_binary() {
        Some(bin) => rows.extend(workflow(prefix, s, &Link::Serial(bin), &["ctc"], ctx)),
        None => ctx.push("identify: serial not measured: no arm-vdev binary".into()),
    }
    rows
}

/// Excite, record, identify, track with the nominal, identified and true models.
fn workflow(
    prefix: &str,
    s: Settings,
    link: &Link,
    laws: &[&str],
    ctx: &mut Vec<String>,
) -> Vec<Row> {
    let dir = crate::target_dir().join(format!(
        "bench-identify-{}-{}",
        std::process::id(),
        if matches!(link, Link::Sim) {
            "sim"
        } else {
            "serial"
        }
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch directory");
    let (nominal, identified, truth) = (
        dir.join("nominal.toml"),
        dir.join("identified.toml"),
        dir.join("oracle.toml"),
    );
    std::fs::write(&nominal, plant()).expect("write nominal.toml");
    std::fs::write(&truth, oracle()).expect("write oracle.toml");
    ctx.push(format!(
        "identify ({}): armd as shipped on an arm whose [plant.truth] differs from [model] \
         (p {TRUE_P:?} vs {NOMINAL_P:?}, J1 {TRUE_J1} vs {NOMINAL_J1}, viscous \
         {TRUE_VISCOUS:?} vs {NOMINAL_VISCOUS:?}, Coulomb {TRUE_COULOMB:?} vs 0; 2^20-count \
         encoders, 2 µrad noise); excitation {} s × {} periods (arm-traj excite, pid-ff) \
         recorded by arm-logger (CSV), identified by armctl identify, validated on a second \
         excitation (seed 2); tracking = arm-traj's RMS tip error after the lead-in",
        link.name(),
        s.period_s,
        s.periods
    ));
    let daemon_a = daemon(prefix, &nominal, link);
    let logs = armctl(prefix, &["enable"])
        .and_then(|()| armctl(prefix, &["controller", "pid-ff"]))
        .and_then(|()| record(prefix, &nominal, &dir, 1, s))
        .and_then(|train| record(prefix, &nominal, &dir, 2, s).map(|check| (train, check)));
    daemon_a.stop();
    let (train, check) = match logs {
        Ok(l) => l,
        Err(e) => {
            ctx.push(format!("WARNING identify: not measured: {e}"));
            return Vec::new();
        }
    };
    let mut cmd = Command::new(client("armctl"));
    cmd.arg("identify")
        .arg(&train)
        .arg("--validate")
        .arg(&check)
        .arg("--config")
        .arg(&nominal)
        .arg("--out")
        .arg(&identified)
        .arg("--json");
    let j = match run_json(&mut cmd, "armctl identify") {
        Ok(j) => j,
        Err(e) => {
            ctx.push(format!("WARNING identify: {e}"));
            return Vec::new();
        }
    };
    ctx.push(format!("identify: armctl identify --json: {j}"));
    let mut rows = identification_rows(&j, link);
    let runs = [
        ("nominal", track(prefix, &nominal, link, laws)),
        ("identified", track(prefix, &identified, link, laws)),
        ("oracle", track(prefix, &truth, link, laws)),
    ];
    let pid_ff = track(prefix, &nominal, link, &["pid-ff"]);
    rows.extend(tracking_rows(&runs, &pid_ff, link, ctx));
    rows
}

fn identification_rows(j: &Value, link: &Link) -> Vec<Row> {
    let m = &j["model"];
    let mut inertial = floats(&m["p"]);
    inertial.push(m["j1_kg_m2"].as_f64().unwrap_or(f64::NAN));
    let mut truth_inertial = TRUE_P.to_vec();
    truth_inertial.push(TRUE_J1);
    let mut nominal_inertial = NOMINAL_P.to_vec();
    nominal_inertial.push(NOMINAL_J1);
    let err = worst_pct(&inertial, &truth_inertial);
    let nominal_err = worst_pct(&nominal_inertial, &truth_inertial);
    let mut friction = floats(&m["viscous_friction"]);
    friction.extend(floats(&m["coulomb_friction_nm"]));
    let mut truth_friction = TRUE_VISCOUS.to_vec();
    truth_friction.extend(TRUE_COULOMB);
    let ferr = worst_pct(&friction, &truth_friction);
    let validation = floats(&j["validation_rms_pct"])
        .into_iter()
        .fold(0.0, f64::max);
    let row = |metric: &str, ours: String, reference: String, ratio: String, target: String| Row {
        case: format!("identify ({}, live, 1 kHz)", link.name()),
        metric: metric.into(),
        ours,
        reference,
        ratio,
        target,
    };
    vec![
        row(
            "p1..p5, J1: largest error vs truth",
            format!("{err:.3} %"),
            format!("{nominal_err:.1} % (nominal model)"),
            report::ratio(err, nominal_err),
            format!("≤ 1 %: {}", report::verdict(err <= 1.0)),
        ),
        row(
            "friction (viscous, Coulomb): largest error",
            format!("{ferr:.2} %"),
            "—".into(),
            "—".into(),
            format!("≤ 5 %: {}", report::verdict(ferr <= 5.0)),
        ),
        row(
            "validation torque RMS error, worst joint",
            format!("{validation:.2} %"),
            "—".into(),
            "—".into(),
            format!("< 2 %: {}", report::verdict(validation < 2.0)),
        ),
        row(
            "condition number (column-scaled)",
            format!("{:.2}", j["condition_number"].as_f64().unwrap_or(f64::NAN)),
            "—".into(),
            "—".into(),
            "—".into(),
        ),
    ]
}

fn tracking_rows(
    runs: &[(&str, Tracked); 3],
    pid_ff: &Tracked,
    link: &Link,
    ctx: &mut Vec<String>,
) -> Vec<Row> {
    let mut rows = Vec::new();
    for (i, (case, _)) in runs[0].1.iter().enumerate() {
        let get = |k: usize| runs[k].1[i].1.clone();
        let (nominal, identified, oracle) = match (get(0), get(1), get(2)) {
            (Ok(n), Ok(id), Ok(o)) => (n, id, o),
            (n, id, o) => {
                ctx.push(format!("WARNING identify, {case}: {n:?} {id:?} {o:?}"));
                continue;
            }
        };
        let row = |metric: &str, reference: String, ratio: f64, target: String| Row {
            case: format!("track {case} ({}), identified model", link.name()),
            metric: metric.into(),
            ours: format!("{identified:.5} in"),
            reference,
            ratio: format!("{ratio:.2}×"),
            target,
        };
        rows.push(row(
            "RMS tip error vs the oracle (true model)",
            format!("{oracle:.5} in"),
            identified / oracle,
            format!("≤ 1.2×: {}", report::verdict(identified <= 1.2 * oracle)),
        ));
        rows.push(row(
            "RMS tip error vs the nominal model",
            format!("{nominal:.5} in"),
            nominal / identified,
            format!(
                "nominal ≥ 5× identified: {}",
                report::verdict(nominal >= 5.0 * identified)
            ),
        ));
    }
    for (case, rms) in pid_ff {
        match rms {
            Ok(r) => rows.push(Row {
                case: format!("track {case} ({}, model-free reference)", link.name()),
                metric: "RMS tip error".into(),
                ours: format!("{r:.5} in"),
                reference: "—".into(),
                ratio: "—".into(),
                target: "—".into(),
            }),
            Err(e) => ctx.push(format!("WARNING identify, {case}: {e}")),
        }
    }
    rows
}
