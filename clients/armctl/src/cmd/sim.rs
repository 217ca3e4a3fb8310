//! `armctl sim`: builds the configuration and trajectory from the flags, runs the offline
//! simulator and hands the samples to the outputs.

use super::{input_error, sim_output};
use crate::cli::{SimArgs, TrajKind};
use armd_config::{Config, ControllerKind, DerivativeKind};
use armd_core::model::Kinematics;
use armd_core::sim::{Sample, Simulation};
use armd_core::traj::excite::Envelope;
use armd_core::traj::{
    CartesianPath, Excitation, Hold, LeadIn, PolySegments, ThreePoint, Trajectory,
};
use armd_core::{Cartesian, Joints};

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

/// The trajectory to follow and the arm's initial pose.
pub(crate) fn trajectory(
    args: &SimArgs,
    cfg: &Config,
) -> anyhow::Result<(Box<dyn Trajectory>, Joints)> {
    let kin = Kinematics::new(cfg.model.link_length_in);
    let given_q0 = args.q0.map(Joints::from);
    let base = given_q0.unwrap_or(Joints::from(cfg.plant.initial_q_rad));
    let traj: Box<dyn Trajectory> = match args.traj {
        TrajKind::Hold => Box::new(Hold(base)),
        TrajKind::Step => Box::new(Hold(base + Joints::repeat(args.step))),
        TrajKind::Cubic => Box::new(PolySegments::report_cubic(base, args.step)),
        TrajKind::Excite => {
            // From rest at the initial pose, checked against the limits before it runs.
            let (excite, design) =
                Excitation::optimised(base, &args.excite.params(), &Envelope::from_config(cfg))
                    .map_err(|e| input_error(format!("trajectory refused: {e}")))?;
            eprintln!("armctl sim: {}", design.summary());
            return Ok((with_derivatives(excite, cfg), base));
        }
        TrajKind::Circle | TrajKind::Infinity => {
            let path = cartesian_path(args, kin)?;
            let start = path
                .sample(0.0)
                .map_err(|e| input_error(format!("trajectory refused: {e}")))?
                .q;
            let q0 = given_q0.unwrap_or(start);
            let t = &cfg.trajectory;
            let led = LeadIn::new(q0, path, t.lead_in_min_s, t.lead_in_max_speed_rad_s)
                .map_err(input_error)?;
            return Ok((with_derivatives(led, cfg), q0));
        }
    };
    Ok((traj, base))
}

fn cartesian_path(args: &SimArgs, kin: Kinematics) -> anyhow::Result<CartesianPath> {
    let mut path = match args.traj {
        TrajKind::Infinity => CartesianPath::report_infinity(kin),
        _ => CartesianPath::report_circle(kin),
    };
    if let Some(c) = args.center {
        path.center_in = Cartesian::from(c);
    }
    path.radius_in = args.radius.unwrap_or(path.radius_in);
    path.period_s = args.period;
    path.ramp_s = path.ramp_s.min(path.period_s);
    path.validate().map_err(input_error)?;
    Ok(path)
}

fn with_derivatives<T: Trajectory + 'static>(traj: T, cfg: &Config) -> Box<dyn Trajectory> {
    match cfg.trajectory.derivatives {
        DerivativeKind::Exact => Box::new(traj),
        DerivativeKind::ThreePoint => Box::new(ThreePoint {
            inner: traj,
            delta_s: cfg.trajectory.delta_s,
        }),
    }
}
