//! `armctl report`: every experiment of the lab report on the simulated arm, offline, into
//! `DIR/report.md` with its figures and CSVs. Each experiment is an `armctl sim` command
//! line ([`experiments`]), parsed and run through `armctl sim`'s own configuration,
//! trajectory, output and metrics code, so that the line printed beside each figure
//! reproduces it exactly.

mod experiments;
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
}

/// A speed limit raised for one experiment, and why.
struct Raised {
    /// When and on what the shipped limits faulted.
    fault: String,
    shipped: [f64; 3],
    /// The largest |θ̇| the supervisor sees (the velocity estimate) with no limit.
    peak: [f64; 3],
    raised: [f64; 3],
    /// The configuration file with the raised limits, in the report's directory.
    file: String,
}

pub fn run(args: &ReportArgs) -> anyhow::Result<()> {
    let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("."));
    let report = dir.join("report.md");
    prepare(&dir, &report)?;
    let mut outcomes = Vec::new();
    for exp in experiments::all()? {
        outln!("{} …", exp.title)?;
        let outcome = run_one(&dir, exp)?;
        if let Some(r) = &outcome.raised {
            outln!(
                "  on the shipped limits, {}; limits.qd_max_rad_s raised from {:?} to {:?} rad/s for this row ({}), as report.md states",
                r.fault,
                r.shipped,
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

/// `argv` (`sim …`) as `armctl sim` parses it.
pub(super) fn parse_sim(argv: &[String]) -> anyhow::Result<SimArgs> {
    let words = std::iter::once("armctl".to_string()).chain(argv.iter().cloned());
    let matches = crate::cli::command().try_get_matches_from(words)?;
    match Cli::from_arg_matches(&matches)?.command {
        Command::Sim(args) => Ok(*args),
        other => anyhow::bail!("not an `armctl sim` line: `{}`", other.name()),
    }
}

/// Runs one experiment; a step row that faults on the shipped speed limits runs again with
/// them raised to what it needs ([`raise_limits`]), which the report states.
fn run_one(dir: &Path, mut exp: Experiment) -> anyhow::Result<Outcome> {
    let first = simulate(dir, &exp.argv)?;
    let (args, q0, kin, samples, raised) = match first {
        (args, q0, kin, Ok(samples)) => (args, q0, kin, samples, None),
        (args, _, _, Err(e @ SimError::Faulted { faults, .. }))
            if faults & fault::OVER_SPEED != 0 && matches!(exp.kind, Kind::Step(_)) =>
        {
            let raised = raise_limits(dir, &exp, &args, e.to_string())?;
            exp.argv
                .splice(1..1, ["--config".to_string(), raised.file.clone()]);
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
    })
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
/// joint that needs it (the others keep the shipped limit), written as a configuration file
/// beside the report. The peak comes from the same run with the speed check lifted.
fn raise_limits(
    dir: &Path,
    exp: &Experiment,
    args: &SimArgs,
    fault: String,
) -> anyhow::Result<Raised> {
    let mut cfg = sim::config(args)?;
    let shipped = cfg.limits.qd_max_rad_s;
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
        if peak[j] > shipped[j] {
            (peak[j] * 1.1).ceil()
        } else {
            shipped[j]
        }
    });
    let file = format!("{}-limits.toml", exp.name);
    let text = format!(
        "# armctl report: {}. On the shipped limits it faults ({fault}); its peak\n\
         # speeds are {peak:.2?} rad/s. Raised for this experiment only, knowingly.\n\
         [limits]\nqd_max_rad_s = [{:.1}, {:.1}, {:.1}]\n",
        exp.title, raised[0], raised[1], raised[2]
    );
    let path = dir.join(&file);
    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(Raised {
        fault,
        shipped,
        peak,
        raised,
        file,
    })
}

/// The report's Fig. 3.1–3.3: the cubic's desired θ̇, with the estimate the controller saw.
fn draw_velocity(path: &Path, samples: &[Sample]) -> anyhow::Result<()> {
    let t: Vec<f64> = samples.iter().map(|s| s.t_s).collect();
    let est: Vec<[f64; 3]> = samples.iter().map(|s| s.out.qd_est.into()).collect();
    let des: Vec<[f64; 3]> = samples.iter().map(|s| s.des.qd.into()).collect();
    plot::plot_velocity(path, "pid-ff — cubic, desired θ̇", &t, &est, &des)
        .with_context(|| format!("cannot draw {}", path.display()))
}
