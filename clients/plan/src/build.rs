//! Trajectories from what a user asks for ([`Source`]), as [`Plan`]s that start at rest
//! at the pose the arm holds.

use crate::file::{self, Columns, ParseError};
use crate::line::{Line, PathLimits};
use crate::refusal::{refusal_at, PlanError};
use armd_config::{Config, DerivativeKind};
use armd_core::model::Kinematics;
use armd_core::supervisor::Limits;
use armd_core::traj::excite::{Design, Envelope, ExciteError};
use armd_core::traj::{
    CartesianPath, Excitation, ExciteParams, LeadIn, PolySegments, Setpoint, ThreePoint, TrajError,
    Trajectory,
};
use armd_core::{Cartesian, Joints};
use std::path::{Path, PathBuf};

/// Why a [`Source`] (or a [`report_path`]) cannot be made from what the user gave: a value
/// out of range, a waypoint file that cannot be read or parsed. Its text is the sentence
/// the clients print (as one line), so it includes its source's.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// An excitation parameter out of range.
    #[error("{0}")]
    Excite(#[source] ExciteError),
    /// A circle or figure-eight that defines no path.
    #[error("{0}")]
    Path(#[source] TrajError),
    /// The waypoint file cannot be read.
    #[error("cannot read {}: {source}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why it cannot be read.
        #[source]
        source: std::io::Error,
    },
    /// The waypoint file does not parse; the text names the file and the line.
    #[error("{}: {source}", .path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong, and on which line.
        #[source]
        source: ParseError,
    },
}

/// A trajectory ready to stream: the lead-in from the held pose, then the motion proper.
pub struct Plan {
    /// The name printed in progress and reports ([`Source::name`]).
    pub name: &'static str,
    /// The whole trajectory, lead-in included, from t = 0.
    pub traj: Box<dyn Trajectory>,
    /// Seconds of lead-in before the motion proper (0: none).
    pub lead_s: f64,
    /// The tip must stay inside the safe volume (Cartesian kinds).
    pub cartesian: bool,
    /// For a step: the pose before, the joints stepped and the target.
    pub step: Option<StepInfo>,
    /// For an excitation: its condition number and sizing.
    pub excitation: Option<Design>,
    /// The plan keeps the daemon's own motion limits along its whole path (speed ×
    /// limits.plan_speed_fraction, limits.qdd_max_rad_s2, qddd_max_rad_s3) and the stop
    /// from each point sent keeps the soft limits: [`check`](crate::check) holds it to
    /// them (a straight line, [`Source::Line`]).
    pub motion_limited: bool,
}

/// What a step moves: the pose before, the joints stepped and the target.
#[derive(Debug, Clone, Copy)]
pub struct StepInfo {
    /// The pose held before the step.
    pub from: Joints,
    /// The target.
    pub to: Joints,
    /// The joints stepped.
    pub joints: [bool; 3],
}

impl Plan {
    /// Seconds from the start to the end of the plan.
    pub fn duration(&self) -> f64 {
        self.traj.duration()
    }
}

/// What to build, read and validated (a waypoint file parsed) before the daemon is asked
/// anything.
#[derive(Debug, Clone)]
pub enum Source {
    /// `size` rad on each joint marked in `joints`, held until `duration` s.
    Step {
        /// The joints stepped.
        joints: [bool; 3],
        /// The step, rad.
        size: f64,
        /// Seconds the target is held, from the start.
        duration: f64,
    },
    /// The report's cubic (Fig. 3.1): `amplitude` rad on every joint and back.
    Cubic {
        /// Rad on every joint.
        amplitude: f64,
    },
    /// A Cartesian path (the report's circle or figure-eight, see [`report_path`]).
    Path {
        /// The figure-eight rather than the circle.
        infinity: bool,
        /// The path, validated.
        path: CartesianPath,
    },
    /// An excitation for identification, its parameters validated.
    Excite(ExciteParams),
    /// A waypoint file, parsed.
    File(file::Rows),
    /// A straight line of the tip from where it is to `to` ([`crate::line`]).
    Line {
        /// The target, inches.
        to: [f64; 3],
        /// The limits along the line (speed scale applied).
        limits: PathLimits,
        /// Stretched to this many seconds (refused when shorter than the optimum).
        duration: Option<f64>,
    },
}

impl Source {
    /// The name printed in progress and reports.
    pub fn name(&self) -> &'static str {
        match self {
            Source::Step { .. } => "step",
            Source::Cubic { .. } => "cubic",
            Source::Path {
                infinity: false, ..
            } => "circle",
            Source::Path { infinity: true, .. } => "infinity",
            Source::Excite(_) => "excite",
            Source::File(_) => "file",
            Source::Line { .. } => "line",
        }
    }

    /// An excitation, its parameters validated.
    pub fn excite(params: ExciteParams) -> Result<Self, SourceError> {
        params.validate().map_err(SourceError::Excite)?;
        Ok(Source::Excite(params))
    }

    /// A waypoint file (`t,q1,q2,q3` or, with `cartesian` or its header, `t,x,y,z`), read
    /// and parsed; errors name the file and line.
    pub fn file(path: &Path, cartesian: bool) -> Result<Self, SourceError> {
        let text = std::fs::read_to_string(path).map_err(|source| SourceError::Read {
            path: path.to_owned(),
            source,
        })?;
        let rows = file::parse(&text, cartesian).map_err(|source| SourceError::Parse {
            path: path.to_owned(),
            source,
        })?;
        Ok(Source::File(rows))
    }
}

/// The report's circle (or figure-eight) in the x–z plane with the given changes; `None`
/// keeps the report's centre and radius.
#[derive(Debug, Clone, Copy)]
pub struct PathSpec {
    /// Centre, inches.
    pub center: Option<[f64; 3]>,
    /// Radius, inches.
    pub radius: Option<f64>,
    /// Seconds per lap.
    pub period_s: f64,
    /// Laps.
    pub repetitions: f64,
}

/// The path of `spec`, validated.
pub fn report_path(
    infinity: bool,
    spec: &PathSpec,
    kin: Kinematics,
) -> Result<CartesianPath, SourceError> {
    let mut path = if infinity {
        CartesianPath::report_infinity(kin)
    } else {
        CartesianPath::report_circle(kin)
    };
    if let Some(c) = spec.center {
        path.center_in = Cartesian::from(c);
    }
    path.radius_in = spec.radius.unwrap_or(path.radius_in);
    path.period_s = spec.period_s;
    path.repetitions = spec.repetitions;
    path.ramp_s = path.ramp_s.min(path.period_s);
    path.validate().map_err(SourceError::Path)?;
    Ok(path)
}

/// The plan for `source`, starting at rest at `from` (the pose the daemon holds).
pub fn plan(source: &Source, cfg: &Config, from: Joints) -> Result<Plan, PlanError> {
    let kin = Kinematics::new(cfg.model.link_length_in);
    let t = &cfg.trajectory;
    let lead = |inner: Box<dyn Trajectory>| -> Result<(Box<dyn Trajectory>, f64), PlanError> {
        // The start must be reachable before a lead-in can aim at it.
        inner.sample(0.0).map_err(|e| refusal_at(0.0, 0.0, &e))?;
        let motion = Limits::from_config(cfg)
            .motion
            .capped(t.lead_in_max_speed_rad_s);
        let led = LeadIn::new(from, inner, t.lead_in_min_s, &motion).map_err(PlanError::LeadIn)?;
        let lead_s = led.lead_s();
        Ok((Box::new(led), lead_s))
    };
    let mut excitation = None;
    let (traj, lead_s, cartesian, step) = match source {
        Source::Step {
            joints,
            size,
            duration,
        } => {
            let mut to = from;
            for (i, _) in joints.iter().enumerate().filter(|(_, on)| **on) {
                to[i] += size;
            }
            let step = Step::new(from, to, *duration, cfg);
            let info = StepInfo {
                from,
                to,
                joints: *joints,
            };
            (
                Box::new(step) as Box<dyn Trajectory>,
                0.0,
                false,
                Some(info),
            )
        }
        Source::Cubic { amplitude } => {
            let (traj, lead_s) = lead(Box::new(PolySegments::report_cubic(from, *amplitude)))?;
            (traj, lead_s, false, None)
        }
        Source::Path { path, .. } => {
            let (traj, lead_s) = lead(with_derivatives(*path, cfg))?;
            (traj, lead_s, true, None)
        }
        Source::Excite(params) => {
            // From rest at the held pose back to it: no lead-in. Checked here against its
            // envelope (the safe volume with the daemon's rule); `check` adds arm-traj's.
            let (excite, design) = Excitation::optimised(from, params, &Envelope::from_config(cfg))
                .map_err(PlanError::Excite)?;
            excitation = Some(design);
            (with_derivatives(excite, cfg), 0.0, false, None)
        }
        Source::File(rows) => {
            let spline = file::spline(&rows.t, &rows.values).map_err(PlanError::Spline)?;
            match rows.columns {
                Columns::Joints => {
                    let (traj, lead_s) = lead(Box::new(spline))?;
                    (traj, lead_s, false, None)
                }
                Columns::Cartesian => {
                    let inner = with_derivatives(CartesianSpline { spline, kin }, cfg);
                    let (traj, lead_s) = lead(inner)?;
                    (traj, lead_s, true, None)
                }
            }
        }
        Source::Line {
            to,
            limits,
            duration,
        } => {
            // From rest at the held pose: no lead-in, the whole line in the safe volume.
            let line = Line::new(kin, from, Cartesian::from(*to), limits, *duration)
                .map_err(PlanError::Line)?;
            (Box::new(line) as Box<dyn Trajectory>, 0.0, true, None)
        }
    };
    Ok(Plan {
        name: source.name(),
        traj,
        lead_s,
        cartesian,
        step,
        excitation,
        motion_limited: matches!(source, Source::Line { .. }),
    })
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

/// A step from `from` to `to` starting at t = 0, as steep as the daemon accepts: every
/// point of a buffered trajectory, and the path between points, must keep within the speed
/// limits, so the step is the rest-to-rest quintic 10u³ − 15u⁴ + 6u⁵ whose peak speed
/// (1.875·Δq/T) is 80 % of the joint's speed limit, for the joint that needs the longest
/// (about 0.08 s for 0.5 rad on joint 2 at the defaults, beside the controller's ~70 ms
/// rise time). `armctl step` is a true step.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    from: Joints,
    to: Joints,
    ramp_s: f64,
    duration_s: f64,
}

impl Step {
    /// The step from `from` to `to`, held until `duration_s`, by `cfg`'s speed limits.
    pub fn new(from: Joints, to: Joints, duration_s: f64, cfg: &Config) -> Self {
        // Each joint's own limit: the slowest joint to reach 80 % of it sets the ramp.
        let ramp_s = (0..3)
            .map(|j| 1.875 * (to[j] - from[j]).abs() / (0.8 * cfg.limits.qd_max_rad_s[j]))
            .fold(cfg.period_s(), f64::max);
        Self {
            from,
            to,
            ramp_s,
            duration_s,
        }
    }
}

impl Trajectory for Step {
    fn sample(&self, t_s: f64) -> Result<Setpoint, TrajError> {
        let u = (t_s / self.ramp_s).clamp(0.0, 1.0);
        let (s, ds, dds) = (
            u * u * u * (10.0 - 15.0 * u + 6.0 * u * u),
            30.0 * u * u * (1.0 - u) * (1.0 - u) / self.ramp_s,
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (self.ramp_s * self.ramp_s),
        );
        let d = self.to - self.from;
        Ok(Setpoint {
            q: self.from + d * s,
            qd: d * ds,
            qdd: d * dds,
        })
    }
    fn duration(&self) -> f64 {
        self.duration_s.max(self.ramp_s)
    }
}

/// A spline in Cartesian space (inches), followed through inverse kinematics.
struct CartesianSpline {
    spline: PolySegments,
    kin: Kinematics,
}

impl Trajectory for CartesianSpline {
    fn sample(&self, t_s: f64) -> Result<Setpoint, TrajError> {
        let p = self.spline.sample(t_s)?;
        let fail = |source| TrajError::Unreachable {
            t_s,
            point: p.q,
            source,
        };
        let q = self.kin.ik(&p.q).map_err(fail)?;
        let (qd, qdd) = self.kin.joint_rates(&q, &p.qd, &p.qdd).map_err(fail)?;
        Ok(Setpoint { q, qd, qdd })
    }
    fn duration(&self) -> f64 {
        self.spline.duration()
    }
}
