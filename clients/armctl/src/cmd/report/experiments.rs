//! The lab report's experiments, each as the `armctl sim` command line that runs it: the
//! report runs exactly what it prints, parsed by the same parser as a typed command.

use super::super::sim;
use super::parse_sim;
use crate::cmd::input_error;
use armd_config::Config;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::Path;

/// One row of the report's Table 2.1 ("Robot System PID Tuning and System Performance
/// Results", §2.3): the gains and what the real arm measured.
pub(super) struct TableRow {
    pub kp: f64,
    pub kd: f64,
    pub ki: f64,
    pub rise_s: f64,
    pub overshoot_pct: f64,
    pub sse_pct: f64,
}

const fn row(kp: f64, kd: f64, ki: f64, rise_s: f64, overshoot_pct: f64, sse_pct: f64) -> TableRow {
    TableRow {
        kp,
        kd,
        ki,
        rise_s,
        overshoot_pct,
        sse_pct,
    }
}

/// Table 2.1 as printed in the report (shared/seed/000_765e0b007649882c.txt, §2.3):
/// K_P, K_D, K_I, rise time (s), overshoot (%), steady-state error (%), measured on the
/// real arm.
pub(super) const TABLE_2_1: [TableRow; 7] = [
    row(30.0, 0.0, 0.0, 0.59, 22.05, 4.89),
    row(60.0, 0.0, 0.0, 0.58, 19.29, 1.70),
    row(60.0, 1.0, 0.0, 0.33, 8.47, 1.41),
    row(60.0, 2.0, 0.0, 0.22, 0.00, 1.41),
    row(60.0, 2.0, 0.3, 0.22, 0.00, 1.41),
    row(60.0, 2.0, 10.0, 0.24, 0.00, 1.38),
    row(60.0, 2.0, 20.0, 0.25, 1.20, 0.76),
];

/// The report's equilibrium, both links hanging (§2.1).
const STRAIGHT_DOWN: [f64; 3] = [0.0, PI, FRAC_PI_2];
/// Both links pointing along +x (§2.1's second natural response).
const HORIZONTAL: [f64; 3] = [0.0, FRAC_PI_2, 0.0];
/// The steps' and the cubic's start: the report's 0 → 0.5 rad (docs/daemon.md, "Speed
/// limits").
const UP: [f64; 3] = [0.0, 0.0, 0.0];
/// The report's step and cubic amplitude, rad.
const STEP_RAD: f64 = 0.5;
/// Long enough for the natural response to die down (friction's time constant ~1.5 s), s.
const NATURAL_S: f64 = 10.0;
/// The step experiments' window, `armctl sim`'s default for a step, s.
const STEP_S: f64 = 2.0;

/// What an experiment is, for the report's text.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Kind {
    Natural,
    /// Index into [`TABLE_2_1`].
    Step(usize),
    Cubic,
    Path,
}

pub(super) struct Experiment {
    /// Stem of its CSV and figure.
    pub name: String,
    pub title: String,
    pub kind: Kind,
    /// `sim …`: the command line after `armctl`.
    pub argv: Vec<String>,
}

impl Experiment {
    /// `armctl sim` with `words`, writing `name.csv` and `name.png`.
    fn new(name: &str, title: &str, kind: Kind, words: Vec<String>) -> Self {
        let mut argv = vec!["sim".to_string()];
        argv.extend(words);
        for (flag, ext) in [("--out", "csv"), ("--plot", "png")] {
            argv.extend([flag.to_string(), format!("{name}.{ext}")]);
        }
        Self {
            name: name.into(),
            title: title.into(),
            kind,
            argv,
        }
    }

    /// The command line as typed.
    pub fn command_line(&self) -> String {
        std::iter::once("armctl")
            .chain(self.argv.iter().map(String::as_str))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// `a,b,c` with Rust's shortest round-trip formatting, so the printed pose is the one run.
pub(super) fn triple(v: [f64; 3]) -> String {
    format!("{},{},{}", v[0], v[1], v[2])
}

/// One gain for all joints, or three.
fn gain(v: [f64; 3]) -> String {
    if v.iter().all(|g| *g == v[0]) {
        v[0].to_string()
    } else {
        triple(v)
    }
}

/// A command line's words (no value of an experiment has a space).
fn words(line: &str) -> Vec<String> {
    line.split_whitespace().map(String::from).collect()
}

/// Every experiment of the report, in its order, on `base` (a configuration file given as
/// a path without spaces, or the shipped defaults).
pub(super) fn all(base: Option<&Path>) -> anyhow::Result<Vec<Experiment>> {
    let cfg = match base {
        Some(path) => Config::from_file(path).map_err(input_error)?,
        None => Config::default(),
    };
    let config = base.map_or(String::new(), |p| format!("--config {}", p.display()));
    let words = |line: &str| words(&format!("{config} {line}"));
    let mut list = Vec::new();
    let natural = [
        (
            "natural-down",
            "Natural response from straight down",
            STRAIGHT_DOWN,
        ),
        (
            "natural-horizontal",
            "Natural response from horizontal",
            HORIZONTAL,
        ),
    ];
    for (name, title, q0) in natural {
        let q0 = triple(q0);
        let w = words(&format!(
            "--controller off --traj hold --q0 {q0} --duration {NATURAL_S}"
        ));
        list.push(Experiment::new(name, title, Kind::Natural, w));
    }
    let up = triple(UP);
    for (i, r) in TABLE_2_1.iter().enumerate() {
        let law = if r.ki == 0.0 { "pd" } else { "pid" };
        let (kp, kd, ki) = (r.kp, r.kd, r.ki);
        let w = words(&format!(
            "--controller {law} --kp {kp} --kd {kd} --ki {ki} --traj step --step {STEP_RAD} \
             --q0 {up} --duration {STEP_S}"
        ));
        let n = i + 1;
        let title = format!("Table 2.1 row {n}: Kp {kp}, Kd {kd}, Ki {ki}");
        list.push(Experiment::new(
            &format!("step-row{n}"),
            &title,
            Kind::Step(i),
            w,
        ));
    }
    // The tracking experiments run the configuration's pid-ff gains, printed so that they
    // show.
    let c = cfg.controller;
    let ff = format!(
        "--controller pid-ff --kp {} --kd {} --ki {}",
        gain(c.kp),
        gain(c.kd),
        gain(c.ki)
    );
    let tracking = [
        (
            "cubic",
            "Cubic trajectory, PID + feed-forward",
            Kind::Cubic,
            format!("--step {STEP_RAD} --q0 {up}"),
        ),
        (
            "circle",
            "Circle, PID + feed-forward",
            Kind::Path,
            String::new(),
        ),
        (
            "infinity",
            "Figure-eight, PID + feed-forward",
            Kind::Path,
            String::new(),
        ),
    ];
    for (name, title, kind, extra) in tracking {
        let w = words(&format!("{ff} --traj {name} {extra}"));
        list.push(tracked(name, title, kind, w)?);
    }
    Ok(list)
}

/// A tracking experiment with its start pose and duration made explicit: the trajectory's
/// start (unless given) and its length plus 1 s, as `armctl sim` defaults them.
fn tracked(name: &str, title: &str, kind: Kind, mut w: Vec<String>) -> anyhow::Result<Experiment> {
    let probe = parse_sim(&[&words("sim")[..], &w].concat())?;
    let cfg = sim::config(&probe)?;
    let (traj, q0) = sim::trajectory(&probe, &cfg)?;
    if probe.q0.is_none() {
        w.extend(words(&format!("--q0 {}", triple(q0.into()))));
    }
    w.extend(words(&format!("--duration {}", traj.duration() + 1.0)));
    Ok(Experiment::new(name, title, kind, w))
}
