//! `armctl sim`: builds the configuration and trajectory from the flags, runs the offline
//! simulator and hands the samples to the outputs.

use super::{input_error, sim_output};
use crate::cli::{SimArgs, TrajKind};
use armd_config::{Config, ControllerKind};
use armd_core::model::Kinematics;
use armd_core::sim::{Sample, Simulation};
use armd_core::traj::{Hold, Trajectory};
use armd_core::Joints;
use armd_plan::build::{report_path, PathSpec, Source};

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
    let c = &mut cfg.controller;
    if args.controller == ControllerKind::Ctc {
        if args.gains.ki.is_some() {
            return Err(input_error("--ki: the ctc controller has no integral term"));
        }
        c.ctc_kp = args.gains.kp.unwrap_or(c.ctc_kp);
        c.ctc_kd = args.gains.kd.unwrap_or(c.ctc_kd);
    } else {
        c.kp = args.gains.kp.unwrap_or(c.kp);
        c.kd = args.gains.kd.unwrap_or(c.kd);
        c.ki = args.gains.ki.unwrap_or(c.ki);
    }
    cfg.validate().map_err(input_error)?;
    Ok(cfg)
}

/// The trajectory to follow and the arm's initial pose: a hold and the true step here
/// (the report's step input), the rest built by armd-plan as arm-traj builds them.
pub(crate) fn trajectory(
    args: &SimArgs,
    cfg: &Config,
) -> anyhow::Result<(Box<dyn Trajectory>, Joints)> {
    let refused = |e: String| input_error(format!("trajectory refused: {e}"));
    let given_q0 = args.q0.map(Joints::from);
    let base = given_q0.unwrap_or(Joints::from(cfg.plant.initial_q_rad));
    let source = match args.traj {
        TrajKind::Hold => return Ok((Box::new(Hold(base)), base)),
        TrajKind::Step => return Ok((Box::new(Hold(base + Joints::repeat(args.step))), base)),
        TrajKind::Cubic => Source::Cubic {
            amplitude: args.step,
        },
        TrajKind::Excite => Source::excite(args.excite.params()).map_err(input_error)?,
        TrajKind::Circle | TrajKind::Infinity => {
            let infinity = args.traj == TrajKind::Infinity;
            let spec = PathSpec {
                center: args.center,
                radius: args.radius,
                period_s: args.period,
                repetitions: f64::from(args.repetitions),
            };
            let kin = Kinematics::new(cfg.model.link_length_in);
            let path = report_path(infinity, &spec, kin).map_err(input_error)?;
            Source::Path { infinity, path }
        }
    };
    // A Cartesian path starts on the path unless --q0 says otherwise (then a lead-in).
    let q0 = match (&source, given_q0) {
        (Source::Path { path, .. }, None) => {
            path.sample(0.0)
                .map_err(|e| input_error(format!("trajectory refused: {e}")))?
                .q
        }
        _ => base,
    };
    let plan = armd_plan::plan(&source, cfg, q0).map_err(refused)?;
    if let Some(design) = &plan.excitation {
        eprintln!("armctl sim: {}", design.summary());
    }
    Ok((plan.traj, q0))
}
