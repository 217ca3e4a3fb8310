//! `armctl sim`: builds the configuration and trajectory from the flags, runs the offline
//! simulator and hands the samples to the outputs.

use super::{input_error, sim_output};
use crate::cli::{SimArgs, TrajKind};
use anyhow::Context;
use armd_config::Config;
use armd_core::control::{GainLayout, PidGains};
use armd_core::model::Kinematics;
use armd_core::sim::{Sample, Simulation};
use armd_core::traj::{Hold, Trajectory};
use armd_core::Joints;
use armd_plan::build::{report_path, Source};

/// Samples are kept for metrics and plots: bound them (10⁷ × ~300 B = 3 GB).
const MAX_PERIODS: u64 = 10_000_000;

pub fn run(args: &SimArgs) -> anyhow::Result<()> {
    let cfg = config(args)?;
    let (traj, q0) = trajectory(args, &cfg)?;
    let dt = cfg.period_s();
    traj.check(dt)
        .map_err(|e| input_error(format!("trajectory refused: {e}")))?;
    let duration = args.duration.unwrap_or(match args.traj {
        TrajKind::Step => 2.0,
        _ => traj.duration() + 1.0,
    });
    let periods = (duration / dt).round() as u64;
    if periods > MAX_PERIODS {
        return Err(input_error(format!(
            "--duration {duration} s at {} Hz is {periods} periods; at most {MAX_PERIODS} are kept in memory",
            cfg.loop_.rate_hz
        )));
    }
    let mut samples: Vec<Sample> = Vec::with_capacity(periods as usize);
    let mut sim = Simulation::new(&cfg, args.controller, traj, q0);
    sim.run(periods, |s| samples.push(*s))?;
    sim_output::emit(
        args,
        &Kinematics::new(cfg.model.link_length_in),
        q0,
        &samples,
    )
}

/// The configuration file (or defaults) with the command line's overrides, re-validated.
pub(crate) fn config(args: &SimArgs) -> anyhow::Result<Config> {
    let mut cfg = match &args.config {
        Some(path) => Config::from_file(path).map_err(input_error)?,
        None => Config::default(),
    };
    if let Some(rate) = args.rate {
        cfg.loop_.rate_hz = rate;
    }
    let layout = GainLayout::of(args.controller);
    if !layout.has_integral() && args.gains.ki.is_some() {
        return Err(input_error(format!(
            "--ki: the {} controller has no integral term",
            args.controller
        )));
    }
    let configured = layout.read(&cfg.controller);
    let given = |flag: Option<[f64; 3]>, default: Joints| flag.map_or(default, Joints::from);
    let gains = PidGains {
        kp: given(args.gains.kp, configured.kp),
        kd: given(args.gains.kd, configured.kd),
        ki: given(args.gains.ki, configured.ki),
    };
    layout.write(&mut cfg.controller, &gains);
    cfg.validate().map_err(input_error)?;
    Ok(cfg)
}

/// The trajectory to follow and the arm's initial pose: a hold and the true step here
/// (the report's step input), the rest built by armd-plan as arm-traj builds them.
pub(crate) fn trajectory(
    args: &SimArgs,
    cfg: &Config,
) -> anyhow::Result<(Box<dyn Trajectory>, Joints)> {
    let refused = |e: armd_plan::PlanError| input_error(format!("trajectory refused: {e}"));
    let base = start_pose(args, cfg);
    let source = match args.traj {
        TrajKind::Hold => return Ok((Box::new(Hold(base)), base)),
        TrajKind::Step => return Ok((Box::new(Hold(base + Joints::repeat(args.step))), base)),
        _ => planned(args, cfg)?.context("a trajectory kind without a plan")?,
    };
    let q0 = plan_start(args, cfg, &source)?;
    let plan = armd_plan::plan(&source, cfg, q0).map_err(refused)?;
    if let Some(design) = &plan.excitation {
        eprintln!("armctl sim: {}", design.summary());
    }
    Ok((plan.traj, q0))
}

/// `--q0`, or the plant's initial pose.
fn start_pose(args: &SimArgs, cfg: &Config) -> Joints {
    args.q0
        .map(Joints::from)
        .unwrap_or(Joints::from(cfg.plant.initial_q_rad))
}

/// What `armd_plan` builds for `--traj` (none for hold and step, which `armctl sim` holds
/// rather than plans): the same [`Source`] `arm-traj` streams, and `armctl report --live`.
pub(crate) fn planned(args: &SimArgs, cfg: &Config) -> anyhow::Result<Option<Source>> {
    Ok(Some(match args.traj {
        TrajKind::Hold | TrajKind::Step => return Ok(None),
        TrajKind::Cubic => Source::Cubic {
            amplitude: args.step,
        },
        TrajKind::Excite => Source::excite(args.excite.params()).map_err(input_error)?,
        TrajKind::Circle | TrajKind::Infinity => {
            let infinity = args.traj == TrajKind::Infinity;
            let kin = Kinematics::new(cfg.model.link_length_in);
            let path = report_path(infinity, &args.path.spec(), kin).map_err(input_error)?;
            Source::Path { infinity, path }
        }
    }))
}

/// The pose `source`'s plan starts from: a Cartesian path starts on the path unless --q0
/// says otherwise (then a lead-in joins it).
pub(crate) fn plan_start(args: &SimArgs, cfg: &Config, source: &Source) -> anyhow::Result<Joints> {
    Ok(match (source, args.q0) {
        (Source::Path { path, .. }, None) => {
            path.sample(0.0)
                .map_err(|e| input_error(format!("trajectory refused: {e}")))?
                .q
        }
        _ => start_pose(args, cfg),
    })
}
