//! `armctl report`: every experiment of the lab report on the simulated arm, offline, into
//! `DIR/report.md` with its figures and CSVs. Each experiment is an `armctl sim` command
//! line ([`experiments`]), parsed and run through `armctl sim`'s own configuration,
//! trajectory, output and metrics code, so that the line printed beside each figure
//! reproduces it exactly.

mod experiments;
mod live;
mod markdown;

use super::{input_error, sim, sim_output};
use crate::cli::{Cli, Command, ReportArgs, SimArgs};
use crate::plot;
use anyhow::Context;
use armd_client::outln;
use armd_config::Config;
use armd_core::model::Kinematics;
use armd_core::sim::{Sample, SimError, Simulation};
use armd_core::Joints;
use armd_ipc_types::fault;
use clap::FromArgMatches;
use experiments::{Experiment, Kind};
use std::path::{Path, PathBuf};

/// One experiment as run.
struct Outcome {
    exp: Experiment,
    args: SimArgs,
    q0: Joints,
    kin: Kinematics,
    samples: Vec<Sample>,
    /// The speed limits this experiment had to raise to run at all.
    raised: Option<Raised>,
    /// Figures beyond `armctl sim --plot`'s (the cubic's desired θ̇).
    extra_figures: Vec<String>,
    /// With `--live`: the same experiment on the running daemon.
    live: Option<live::LiveRow>,
}

/// A speed limit raised for one experiment, and why.
struct Raised {
    /// When and on what the configured limits faulted.
    fault: String,
    configured: [f64; 3],
    /// The largest |θ̇| the supervisor sees (the velocity estimate) with no limit.
    peak: [f64; 3],
    raised: [f64; 3],
    /// The configuration file with the raised limits, in the report's directory.
    file: String,
}

pub fn run(args: &ReportArgs) -> anyhow::Result<()> {
    let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("."));
    let report = dir.join("report.md");
    // A bad --config is refused before anything is created.
    let base = base_config(args.config.as_deref())?;
    if args.live {
        live::refuse_unattended(args.yes)?;
    }
    prepare(&dir, &report)?;
    // Control is taken before anything moves, and given back when the session drops.
    let session = match args.live {
        true => Some(live::Session::open(&args.daemon, args.yes)?),
        false => None,
    };
    let mut outcomes = Vec::new();
    for exp in experiments::all(base.as_deref())? {
        outln!("{} …", exp.title)?;
        let mut outcome = run_one(&dir, exp)?;
        if let Some(s) = &session {
            let row = s.run(&dir, &outcome)?;
            if let live::LiveRow::Skipped(why) = &row {
                outln!("  live: skipped: {why}")?;
            }
            outcome.live = Some(row);
        }
        if let Some(r) = &outcome.raised {
            outln!(
                "  on the configured limits, {}; limits.qd_max_rad_s raised from {:?} to {:?} rad/s for this row ({}), as report.md states",
                r.fault,
                r.configured,
                r.raised,
                r.file
            )?;
        }
        outcomes.push(outcome);
    }
    std::fs::write(&report, markdown::render(&outcomes))
        .with_context(|| format!("cannot write {}", report.display()))?;
    outln!("wrote {}", report.display())?;
    Ok(())
}

/// The output directory exists and takes files, before anything runs.
fn prepare(dir: &Path, report: &Path) -> anyhow::Result<()> {
    let refuse = |what: String, e: std::io::Error| {
        input_error(format!("--out {}: {what}: {e}", dir.display()))
    };
    std::fs::create_dir_all(dir).map_err(|e| refuse("cannot create the directory".into(), e))?;
    // A report.md of an earlier run stays until this one is complete.
    let probe = dir.join(".armctl-report-probe");
    std::fs::write(&probe, "")
        .and_then(|()| std::fs::remove_file(&probe))
        .map_err(|e| {
            refuse(
                format!("cannot write files there (as {})", report.display()),
                e,
            )
        })
}

/// `--config` as an absolute path, so that the printed lines run in the report's directory,
/// and without spaces, so that they can be pasted into a shell as they are.
fn base_config(given: Option<&Path>) -> anyhow::Result<Option<PathBuf>> {
    let Some(path) = given else { return Ok(None) };
    let abs = std::fs::canonicalize(path)
        .map_err(|e| input_error(format!("--config {}: {e}", path.display())))?;
    if abs.to_string_lossy().chars().any(char::is_whitespace) {
        return Err(input_error(format!(
            "--config {}: the report prints it in command lines; give a path without spaces",
            abs.display()
        )));
    }
    Ok(Some(abs))
}

/// `argv` (`sim …`) as `armctl sim` parses it.
pub(super) fn parse_sim(argv: &[String]) -> anyhow::Result<SimArgs> {
    let words = std::iter::once("armctl".to_string()).chain(argv.iter().cloned());
    let matches = crate::cli::command().try_get_matches_from(words)?;
    match Cli::from_arg_matches(&matches)?.command {
        Command::Sim(args) => Ok(*args),
        other => anyhow::bail!("not an `armctl sim` line: `{}`", other.name()),
    }
}

/// Runs one experiment; a step row that faults on its configured speed limits runs again with
/// them raised to what it needs ([`raise_limits`]), which the report states.
fn run_one(dir: &Path, mut exp: Experiment) -> anyhow::Result<Outcome> {
    let first = simulate(dir, &exp.argv)?;
    let (args, q0, kin, samples, raised) = match first {
        (args, q0, kin, Ok(samples)) => (args, q0, kin, samples, None),
        (args, _, _, Err(e @ SimError::Faulted { faults, .. }))
            if faults & fault::OVER_SPEED != 0 && matches!(exp.kind, Kind::Step(_)) =>
        {
            let raised = raise_limits(dir, &exp, &args, e.to_string())?;
            // The raised file replaces the experiment's configuration (it includes it).
            match exp.argv.iter().position(|w| w == "--config") {
                Some(i) => exp.argv[i + 1] = raised.file.clone(),
                None => drop(
                    exp.argv
                        .splice(1..1, ["--config".into(), raised.file.clone()]),
                ),
            }
            let (args, q0, kin, run) = simulate(dir, &exp.argv)?;
            let samples = run.with_context(|| format!("{} with raised limits", exp.title))?;
            (args, q0, kin, samples, Some(raised))
        }
        (_, _, _, Err(e)) => return Err(anyhow::Error::new(e).context(exp.title.clone())),
    };
    // The files `armctl sim --out --plot` writes, by the same code.
    sim_output::emit(&args, &kin, q0, &samples)
        .with_context(|| format!("{}: cannot write its CSV or figure", exp.title))?;
    let mut extra_figures = Vec::new();
    if exp.kind == Kind::Cubic {
        let file = format!("{}-velocity.png", exp.name);
        draw_velocity(&dir.join(&file), &samples)?;
        extra_figures.push(file);
    }
    Ok(Outcome {
        exp,
        args,
        q0,
        kin,
        samples,
        raised,
        extra_figures,
        live: None,
    })
}

/// The live run's CSV and figure, `NAME-live.csv` and `.png`, by `armctl sim`'s code.
fn write_live(dir: &Path, o: &Outcome, samples: &[Sample]) -> anyhow::Result<()> {
    let mut args = o.args.clone();
    args.out = Some(dir.join(format!("{}-live.csv", o.exp.name)));
    args.plot = Some(dir.join(format!("{}-live.png", o.exp.name)));
    args.metrics = false;
    args.json = false;
    sim_output::emit(&args, &o.kin, o.q0, samples)
        .with_context(|| format!("{} (live): cannot write its CSV or figure", o.exp.title))
}

type Simulated = (SimArgs, Joints, Kinematics, Result<Vec<Sample>, SimError>);

/// Parses and runs `argv` as `armctl sim` would, its file names taken in `dir`.
fn simulate(dir: &Path, argv: &[String]) -> anyhow::Result<Simulated> {
    let mut args = parse_sim(argv)?;
    for path in [&mut args.out, &mut args.plot, &mut args.config]
        .into_iter()
        .flatten()
    {
        *path = dir.join(&*path);
    }
    let cfg = sim::config(&args)?;
    let (samples, q0) = run_sim(&args, &cfg)?;
    Ok((args, q0, Kinematics::new(cfg.model.link_length_in), samples))
}

/// `armctl sim`'s run: its trajectory from rest at its start pose, for `--duration`.
fn run_sim(
    args: &SimArgs,
    cfg: &Config,
) -> anyhow::Result<(Result<Vec<Sample>, SimError>, Joints)> {
    let (traj, q0) = sim::trajectory(args, cfg)?;
    let dt = cfg.period_s();
    traj.check(dt)
        .map_err(|e| input_error(format!("trajectory refused: {e}")))?;
    // Every experiment's line gives its duration (experiments.rs).
    let duration = args.duration.context("an experiment without --duration")?;
    let periods = (duration / dt).round() as u64;
    let mut samples = Vec::with_capacity(periods as usize);
    let mut simulation = Simulation::new(cfg, args.controller, traj, q0);
    let run = simulation.run(periods, |s| samples.push(*s));
    Ok((run.map(|()| samples), q0))
}

/// The smallest whole rad/s, with a 10 % margin, above the experiment's peak speed on each
/// joint that needs it (the others keep their limit), written as a configuration file
/// beside the report: the experiment's own configuration with only that key changed. The
/// peak comes from the same run with the speed check lifted.
fn raise_limits(
    dir: &Path,
    exp: &Experiment,
    args: &SimArgs,
    fault: String,
) -> anyhow::Result<Raised> {
    let mut cfg = sim::config(args)?;
    let configured = cfg.limits.qd_max_rad_s;
    cfg.limits.qd_max_rad_s = [f64::MAX; 3];
    let (run, _) = run_sim(args, &cfg)?;
    let samples = run.with_context(|| format!("{} with the speed check lifted", exp.title))?;
    let mut peak = [0.0_f64; 3];
    for s in &samples {
        for (p, v) in peak.iter_mut().zip(s.out.qd_est.iter()) {
            *p = p.max(v.abs());
        }
    }
    let raised: [f64; 3] = std::array::from_fn(|j| {
        if peak[j] > configured[j] {
            (peak[j] * 1.1).ceil()
        } else {
            configured[j]
        }
    });
    let file = format!("{}-limits.toml", exp.name);
    let header = format!(
        "# armctl report: {}. On its configuration's speed limits, {fault}; its\n\
         # peak speeds are {peak:.2?} rad/s. limits.qd_max_rad_s raised for this experiment only,\n\
         # knowingly; every other key as in {}.\n\n",
        exp.title,
        args.config
            .as_ref()
            .map_or("the shipped defaults".into(), |p| p.display().to_string())
    );
    let text = header + &with_speed_limits(args.config.as_deref(), raised)?;
    let path = dir.join(&file);
    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(Raised {
        fault,
        configured,
        peak,
        raised,
        file,
    })
}

/// The TOML of `base` (empty: the defaults) with `limits.qd_max_rad_s` replaced.
fn with_speed_limits(base: Option<&Path>, qd_max: [f64; 3]) -> anyhow::Result<String> {
    let text = match base {
        Some(p) => {
            std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?
        }
        None => String::new(),
    };
    let mut doc: toml::Table = text.parse().context("the configuration is not TOML")?;
    let limits = doc
        .entry("limits")
        .or_insert_with(|| toml::Table::new().into())
        .as_table_mut()
        .context("the configuration's `limits` is not a table")?;
    let values = qd_max.iter().map(|v| toml::Value::from(*v)).collect();
    limits.insert("qd_max_rad_s".into(), toml::Value::Array(values));
    toml::to_string(&doc).context("cannot write the configuration as TOML")
}

/// The report's Fig. 3.1–3.3: the cubic's desired θ̇, with the estimate the controller saw.
fn draw_velocity(path: &Path, samples: &[Sample]) -> anyhow::Result<()> {
    let t: Vec<f64> = samples.iter().map(|s| s.t_s).collect();
    let est: Vec<[f64; 3]> = samples.iter().map(|s| s.out.qd_est.into()).collect();
    let des: Vec<[f64; 3]> = samples.iter().map(|s| s.des.qd.into()).collect();
    plot::plot_velocity(path, "pid-ff — cubic, desired θ̇", &t, &est, &des)
        .with_context(|| format!("cannot draw {}", path.display()))
}
