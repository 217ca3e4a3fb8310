//! A periodic excitation trajectory for identifying the arm's dynamics (Swevers, Ganseman,
//! Tükel, De Schutter and Van Brussel, "Optimal robot excitation and identification", IEEE
//! Trans. Robotics and Automation 13(5), 1997): a finite Fourier series per joint,
//!
//! q_j(t) = q_off,j + Σ_{l=1..N} (a_jl / (ω_f l)) sin(ω_f l t) − (b_jl / (ω_f l)) cos(ω_f l t),
//!
//! ω_f = 2π / T, repeated for a whole number of periods, with exact q̇ and q̈.
//!
//! Rest at both ends: the coefficients satisfy q̇_j(0) = Σ_l a_jl = 0 and
//! q̈_j(0) = ω_f Σ_l l b_jl = 0 (two linear constraints per joint, enforced by projecting
//! every candidate orthogonally onto them), and q_off,j = hold_j + Σ_l b_jl / (ω_f l), so
//! that q(0) is the held pose. The series is periodic, so it is at rest at the held pose at
//! every multiple of T, the end included: no lead-in or lead-out window is needed, and the
//! condition number over one period is the condition number of the whole run.
//!
//! Optimisation: the criterion is the condition number of the regressor
//! [`crate::model::regressor::regressor`] stacked over [`CONDITION_SAMPLES`] samples of one
//! period, each column divided by its norm (column scaling makes it independent of units
//! and of each parameter's magnitude). A column-scaled condition number ignores how big the
//! motion is, so each candidate is sized before it is scored: every joint's motion is
//! scaled up to the largest the envelope allows (the joint, speed and acceleration bounds
//! are linear in the scale; torque and the safe volume are then met by a common factor
//! found by bisection). The search is derivative-free and deterministic for a seed:
//! [`RESTARTS`] random coefficient sets (normal, seeded), then a compass search
//! (coordinate steps ±h in a seeded random order, h halved after a sweep without
//! improvement) from the [`LOCAL_SEARCHES`] best, within [`EVALUATIONS`] evaluations in all.
//!
//! The envelope ([`Envelope`]), checked for every control period of the whole run before
//! anything moves, a refusal naming the first violated limit, joint and time:
//! - the soft joint limits less [`JOINT_MARGIN_RAD`];
//! - [`SPEED_FRACTION`] of `limits.qd_max_rad_s`;
//! - [`ACCEL_FRACTION`] of `limits.qdd_max_rad_s2` (the acceleration limit of the daemon's own motion and its stops);
//! - [`TORQUE_FRACTION`] of `controller.tau_max_nm`, the torque from the model's inverse
//!   dynamics (friction included), leaving the rest for the feedback;
//! - the Cartesian safe volume, with the daemon's rule for buffered points (once the tip is
//!   inside it stays inside; [`crate::supervisor::SafeVolumeWatch`]): since the motion
//!   returns to its start, a tip that starts inside stays inside throughout, and one that
//!   starts outside (the hanging arm) never enters, for it would have to leave to come
//!   back. So the envelope asks which side of the boundary a sample is on, not the watch:
//!   the sizing bisects over samples in no particular order.
//!
//! `amplitude` scales the optimised motion (1: touches the envelope, less a 0.1 % headroom;
//! 0.3: a cautious first run on a real arm); above 1 it leaves the envelope and is refused.

use super::{Setpoint, TrajError, Trajectory};
use crate::model::regressor::{regressor, PARAMS};
use crate::model::{ArmModel, Kinematics};
use crate::supervisor::{in_box, Limits};
use crate::{Cartesian, Joints};
use armd_config::Config;
use nalgebra::{SMatrix, SymmetricEigen};
use std::f64::consts::TAU;
use thiserror::Error;

/// The joint bound: the soft limits less this, rad.
pub const JOINT_MARGIN_RAD: f64 = 0.1;
/// The speed bound, a fraction of `limits.qd_max_rad_s` (the daemon faults on the measured
/// speed, which carries the tracking error and the velocity filter's lag).
pub const SPEED_FRACTION: f64 = 0.5;
/// The acceleration bound, a fraction of `limits.qdd_max_rad_s2`.
pub const ACCEL_FRACTION: f64 = 1.0;
/// The torque bound, a fraction of `controller.tau_max_nm`.
pub const TORQUE_FRACTION: f64 = 0.8;
/// Samples of one period in the condition number.
pub const CONDITION_SAMPLES: usize = 256;
/// A joint the envelope lets move less than this from the held pose is refused: too
/// little motion to identify anything from (a period too short for the acceleration bound,
/// or a pose next to a limit).
pub const MIN_EXCURSION_RAD: f64 = 0.05;
/// Random coefficient sets drawn first.
pub const RESTARTS: usize = 12;
/// Compass searches, from the best of the random sets.
pub const LOCAL_SEARCHES: usize = 3;
/// Evaluations of the criterion in all.
pub const EVALUATIONS: usize = 2400;
/// Amplitude 1 is this fraction of the largest motion the envelope allows, so that it
/// passes the check on any sampling grid.
const FIT_HEADROOM: f64 = 0.999;
/// Most harmonics, and the longest run (period × periods), s.
const MAX_HARMONICS: usize = 20;
const MAX_RUN_S: f64 = 3600.0;

/// What the excitation is asked to be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExciteParams {
    /// Seed of the random coefficient sets (the search is deterministic for a seed).
    pub seed: u64,
    /// Period T, s.
    pub period_s: f64,
    /// Harmonics N per joint (at least 2: the rest conditions take two per joint).
    pub harmonics: usize,
    /// Periods run.
    pub periods: u32,
    /// Scale of the optimised motion, 0 < amplitude ≤ 1.
    pub amplitude: f64,
}

impl Default for ExciteParams {
    fn default() -> Self {
        Self {
            seed: 1,
            period_s: 10.0,
            harmonics: 5,
            periods: 3,
            amplitude: 1.0,
        }
    }
}

impl ExciteParams {
    /// The parameters as the clients' command lines give them (`harmonics` as a `u32`).
    pub fn new(seed: u64, period_s: f64, harmonics: u32, periods: u32, amplitude: f64) -> Self {
        Self {
            seed,
            period_s,
            harmonics: harmonics as usize,
            periods,
            amplitude,
        }
    }

    /// Checks each parameter's range: period > 0, 2 to 20 harmonics, 1 or more periods, at
    /// most 3600 s in all, amplitude > 0 (a motion too large is left to the envelope check).
    pub fn validate(&self) -> Result<(), ExciteError> {
        let bad = |m: String| Err(ExciteError::Invalid(m));
        if !(self.period_s.is_finite() && self.period_s > 0.0) {
            return bad(format!("period {} s: must be positive", self.period_s));
        }
        if !(2..=MAX_HARMONICS).contains(&self.harmonics) {
            return bad(format!(
                "{} harmonics: 2 to {MAX_HARMONICS} (the rest conditions take two per joint)",
                self.harmonics
            ));
        }
        if self.periods == 0 {
            return bad("0 periods: at least 1".into());
        }
        if self.period_s * f64::from(self.periods) > MAX_RUN_S {
            return bad(format!(
                "{} periods of {} s: at most {MAX_RUN_S} s in all",
                self.periods, self.period_s
            ));
        }
        if !(self.amplitude.is_finite() && self.amplitude > 0.0) {
            return bad(format!(
                "amplitude {}: must be positive (1 is the largest the limits allow)",
                self.amplitude
            ));
        }
        Ok(())
    }
}

/// The bounds the excitation keeps within, and the model that gives its torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    /// Soft joint limits (the bound is [`JOINT_MARGIN_RAD`] inside), rad.
    pub q_min: Joints,
    /// Upper soft joint limits, rad; `q_min` holds the lower ones.
    pub q_max: Joints,
    /// Speed limits (the bound is [`SPEED_FRACTION`] of them), rad/s.
    pub qd_max: Joints,
    /// The stop deceleration (the bound is [`ACCEL_FRACTION`] of it), rad/s².
    pub qdd_max: Joints,
    /// Torque saturation (the bound is [`TORQUE_FRACTION`] of it), N·m.
    pub tau_max: Joints,
    /// Lower corner (x, y, z) of the Cartesian safe volume, inches.
    pub safe_min_in: Cartesian,
    /// Upper corner (x, y, z) of the Cartesian safe volume, inches.
    pub safe_max_in: Cartesian,
    /// The dynamics whose inverse gives the torque a motion needs (friction included).
    pub model: ArmModel,
    /// Arm geometry, for the tip's position in the safe-volume check.
    pub kinematics: Kinematics,
    /// The check's sampling interval: the control period, s.
    pub dt_s: f64,
}

/// A bound of the envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// The soft joint limits less [`JOINT_MARGIN_RAD`].
    Joint,
    /// [`SPEED_FRACTION`] of the speed limits.
    Speed,
    /// [`ACCEL_FRACTION`] of the stop deceleration.
    Acceleration,
    /// [`TORQUE_FRACTION`] of the torque saturation.
    Torque,
    /// The Cartesian safe volume: a tip that starts inside stays inside, one outside stays out.
    SafeVolume,
}

impl Limit {
    /// The configuration keys it comes from.
    pub fn key(self) -> &'static str {
        match self {
            Limit::Joint => "limits.q_min_rad, q_max_rad",
            Limit::Speed => "limits.qd_max_rad_s",
            Limit::Acceleration => "limits.qdd_max_rad_s2",
            Limit::Torque => "controller.tau_max_nm",
            Limit::SafeVolume => "limits.safe_min_in, safe_max_in",
        }
    }
}

/// Why an excitation is refused.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ExciteError {
    /// A parameter out of range ([`ExciteParams::validate`]); the text says which.
    #[error("{0}")]
    Invalid(String),
    /// The first sample outside the envelope; `joint` is 1-based (none for the volume).
    #[error("at t = {t_s:.3} s {message}")]
    Limit {
        /// Time of the sample, s.
        t_s: f64,
        /// The bound it breaks.
        limit: Limit,
        /// The joint, 1-based; `None` for the safe volume.
        joint: Option<usize>,
        /// What the joint or tip would do and the bound it passes, for a person.
        message: String,
    },
    /// The envelope leaves a joint too little motion (`joint` 1-based).
    #[error("{message}")]
    TooSmall {
        /// The joint, 1-based.
        joint: usize,
        /// The bound that sized the joint's motion.
        limit: Limit,
        /// The most the joint could move from the held pose, rad (under [`MIN_EXCURSION_RAD`]).
        excursion_rad: f64,
        /// The explanation, with what to change, for a person.
        message: String,
    },
}

impl Envelope {
    /// The envelope of `cfg`: its limits, torque saturation, model and control period.
    pub fn from_config(cfg: &Config) -> Self {
        let l = Limits::from_config(cfg);
        Self {
            q_min: l.q_min,
            q_max: l.q_max,
            qd_max: l.qd_max,
            qdd_max: l.motion.qdd,
            tau_max: cfg.controller.tau_max_nm.into(),
            safe_min_in: l.safe_min_in,
            safe_max_in: l.safe_max_in,
            model: ArmModel::from_config(&cfg.model),
            kinematics: Kinematics::new(cfg.model.link_length_in),
            dt_s: l.period_s,
        }
    }

    /// The joint bound [lo, hi] of joint `j` (0-based), rad.
    pub fn q_bounds(&self, j: usize) -> (f64, f64) {
        (
            self.q_min[j] + JOINT_MARGIN_RAD,
            self.q_max[j] - JOINT_MARGIN_RAD,
        )
    }
    /// The speed bound of joint `j` (0-based), rad/s.
    pub fn qd_bound(&self, j: usize) -> f64 {
        SPEED_FRACTION * self.qd_max[j]
    }
    /// The acceleration bound of joint `j` (0-based), rad/s².
    pub fn qdd_bound(&self, j: usize) -> f64 {
        ACCEL_FRACTION * self.qdd_max[j]
    }
    /// The torque bound of joint `j` (0-based), N·m.
    pub fn tau_bound(&self, j: usize) -> f64 {
        TORQUE_FRACTION * self.tau_max[j]
    }

    /// Whether the tip at pose `q` is inside the safe volume (its boundary included).
    pub fn inside_safe_volume(&self, q: &Joints) -> bool {
        in_box(&self.safe_min_in, &self.safe_max_in, &self.kinematics.fk(q))
    }

    /// The torque or safe-volume bound `s` breaks, if any (see [`Envelope::violation`]).
    fn torque_or_volume(&self, s: &Setpoint, inside: bool) -> Option<Limit> {
        let tau = self.model.inverse(&s.q, &s.qd, &s.qdd);
        if (0..3).any(|j| !at_most(tau[j].abs(), self.tau_bound(j))) {
            Some(Limit::Torque)
        } else if self.inside_safe_volume(&s.q) != inside {
            Some(Limit::SafeVolume)
        } else {
            None
        }
    }

    /// What `limit` means for joint `j` (0-based), for messages.
    fn describe(&self, limit: Limit, j: usize) -> String {
        match limit {
            Limit::Joint => {
                let (lo, hi) = self.q_bounds(j);
                format!(
                    "its soft limits less the {JOINT_MARGIN_RAD} rad margin, [{lo:.4}, {hi:.4}] rad \
                     ({})",
                    limit.key()
                )
            }
            Limit::Speed => format!(
                "{SPEED_FRACTION} × {} = {} rad/s",
                limit.key(),
                self.qd_bound(j)
            ),
            Limit::Acceleration => format!(
                "{ACCEL_FRACTION} × {} = {} rad/s²",
                limit.key(),
                self.qdd_bound(j)
            ),
            Limit::Torque => format!(
                "{TORQUE_FRACTION} × {} = {} N·m",
                limit.key(),
                self.tau_bound(j)
            ),
            Limit::SafeVolume => format!(
                "the safe volume ({:.1}, {:.1}, {:.1}) .. ({:.1}, {:.1}, {:.1}) in ({})",
                self.safe_min_in[0],
                self.safe_min_in[1],
                self.safe_min_in[2],
                self.safe_max_in[0],
                self.safe_max_in[1],
                self.safe_max_in[2],
                limit.key()
            ),
        }
    }

    /// The first bound `s` breaks at `t_s` (joints in order: position, speed, acceleration,
    /// torque; then the volume), where a tip that starts `inside` the volume must stay
    /// inside and one that starts outside must stay outside.
    pub fn violation(&self, t_s: f64, s: &Setpoint, inside: bool) -> Option<ExciteError> {
        let tau = self.model.inverse(&s.q, &s.qd, &s.qdd);
        let fail = |limit, j: usize, what: String| {
            Some(ExciteError::Limit {
                t_s,
                limit,
                joint: Some(j + 1),
                message: format!(
                    "joint {} would {what}, beyond {}",
                    j + 1,
                    self.describe(limit, j)
                ),
            })
        };
        for j in 0..3 {
            let (lo, hi) = self.q_bounds(j);
            if !(s.q[j] >= lo && s.q[j] <= hi) {
                return fail(Limit::Joint, j, format!("be at {:.4} rad", s.q[j]));
            }
            if !at_most(s.qd[j].abs(), self.qd_bound(j)) {
                return fail(
                    Limit::Speed,
                    j,
                    format!("move at {:.3} rad/s", s.qd[j].abs()),
                );
            }
            if !at_most(s.qdd[j].abs(), self.qdd_bound(j)) {
                return fail(
                    Limit::Acceleration,
                    j,
                    format!("accelerate at {:.3} rad/s²", s.qdd[j].abs()),
                );
            }
            if !at_most(tau[j].abs(), self.tau_bound(j)) {
                return fail(
                    Limit::Torque,
                    j,
                    format!(
                        "need {:.3} N·m (the model's inverse dynamics)",
                        tau[j].abs()
                    ),
                );
            }
        }
        if self.inside_safe_volume(&s.q) != inside {
            let p = self.kinematics.fk(&s.q);
            let what = if inside {
                "leave"
            } else {
                "enter (it starts outside, and the daemon refuses a path that leaves the volume once inside)"
            };
            return Some(ExciteError::Limit {
                t_s,
                limit: Limit::SafeVolume,
                joint: None,
                message: format!(
                    "the tip would be at ({:.3}, {:.3}, {:.3}) in and {what} {}",
                    p[0],
                    p[1],
                    p[2],
                    self.describe(Limit::SafeVolume, 0)
                ),
            });
        }
        None
    }
}

/// `v ≤ bound`, false for NaN (so that a NaN is a violation).
fn at_most(v: f64, bound: f64) -> bool {
    v <= bound
}

/// The excitation: the Fourier series of each joint, run for whole periods; before 0 and
/// after the end it holds the held pose. Sampling is real-time safe.
#[derive(Debug, Clone, PartialEq)]
pub struct Excitation {
    hold: Joints,
    omega: f64,
    periods: u32,
    /// a_l and b_l of harmonic l = index + 1, one value per joint (rad/s).
    a: Vec<Joints>,
    b: Vec<Joints>,
    offset: Joints,
}

/// How an excitation came out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Design {
    /// Column-scaled condition number of the stacked regressor over
    /// [`CONDITION_SAMPLES`] samples of one period, of the trajectory as built.
    pub condition: f64,
    /// The same for the seed's first random coefficients, sized the same way (what the
    /// search started from).
    pub initial_condition: f64,
    /// Evaluations of the criterion the search made.
    pub evaluations: usize,
    /// Largest |q − hold| per joint, rad.
    pub excursion_rad: Joints,
    /// The bound that sized each joint's motion at amplitude 1.
    pub sized_by: [Limit; 3],
}

impl Design {
    /// One line for a person: the condition number and how the motion was sized.
    pub fn summary(&self) -> String {
        let name = |l: Limit| match l {
            Limit::Joint => "joint",
            Limit::Speed => "speed",
            Limit::Acceleration => "acceleration",
            Limit::Torque => "torque",
            Limit::SafeVolume => "safe-volume",
        };
        format!(
            "excitation condition number {:.3} (column-scaled regressor, {CONDITION_SAMPLES} \
             samples of one period; {:.3} for the seed's random coefficients before the \
             search), largest excursion {:.3}, {:.3}, {:.3} rad, sized by the {}, {}, {} \
             limits",
            self.condition,
            self.initial_condition,
            self.excursion_rad[0],
            self.excursion_rad[1],
            self.excursion_rad[2],
            name(self.sized_by[0]),
            name(self.sized_by[1]),
            name(self.sized_by[2]),
        )
    }
}

impl Excitation {
    /// The optimised excitation from rest at `hold`, checked against `env`.
    pub fn optimised(
        hold: Joints,
        params: &ExciteParams,
        env: &Envelope,
    ) -> Result<(Self, Design), ExciteError> {
        Self::build(hold, params, env, true)
    }

    /// The excitation of the seed's first random coefficients, sized and checked the same
    /// way but not optimised (for comparison).
    pub fn unoptimised(
        hold: Joints,
        params: &ExciteParams,
        env: &Envelope,
    ) -> Result<(Self, Design), ExciteError> {
        Self::build(hold, params, env, false)
    }

    fn build(
        hold: Joints,
        params: &ExciteParams,
        env: &Envelope,
        optimise: bool,
    ) -> Result<(Self, Design), ExciteError> {
        params.validate()?;
        let inside = env.inside_safe_volume(&hold);
        if let Some(e) = env.violation(0.0, &Setpoint::rest(hold), inside) {
            return Err(e);
        }
        let n = params.harmonics;
        let omega = TAU / params.period_s;
        let coarse = Grid::new(
            omega,
            n,
            (0..CONDITION_SAMPLES)
                .map(|k| k as f64 * params.period_s / CONDITION_SAMPLES as f64)
                .collect(),
        );
        let scorer = Scorer {
            env,
            hold,
            inside,
            grid: &coarse,
        };
        let mut rng = fastrand::Rng::with_seed(params.seed);
        let (x, initial_x, evaluations) = if optimise {
            search(&scorer, &mut rng, n)
        } else {
            let x = random_shape(&mut rng, n);
            (x.clone(), x, 0)
        };
        // Sized again on the check's own grid (every control period of one period), so that
        // peaks between the coarse samples count.
        let steps = (params.period_s / env.dt_s).ceil() as usize;
        let fine = Grid::new(omega, n, (0..=steps).map(|k| k as f64 * env.dt_s).collect());
        let fine_scorer = Scorer {
            grid: &fine,
            ..scorer
        };
        let finish = |x: &[f64]| {
            let sized = fine_scorer.size(x);
            let scale = sized.scale * FIT_HEADROOM * params.amplitude;
            Self::from_shape(hold, omega, params.periods, x, &scale)
        };
        let sized = fine_scorer.size(&x);
        for j in 0..3 {
            let excursion = sized.excursion[j] * FIT_HEADROOM;
            if excursion.is_nan() || excursion < MIN_EXCURSION_RAD {
                let limit = sized.sized_by[j];
                let why = match limit {
                    Limit::Joint => "the held pose is too close to its limit".to_string(),
                    Limit::SafeVolume => {
                        "the held pose is too close to the safe volume's boundary".into()
                    }
                    _ => "the period is too short (lengthen --period-s or use fewer --harmonics)"
                        .into(),
                };
                return Err(ExciteError::TooSmall {
                    joint: j + 1,
                    limit,
                    excursion_rad: excursion,
                    message: format!(
                        "joint {} could move at most {excursion:.4} rad from the held pose, less \
                         than the {MIN_EXCURSION_RAD} rad an identification needs: {} leaves no \
                         more, {why}",
                        j + 1,
                        env.describe(limit, j)
                    ),
                });
            }
        }
        let traj = finish(&x);
        traj.check(env)?;
        let states = |t: &Excitation| -> f64 {
            condition_number(coarse.t.iter().map(|&t_s| t.eval(t_s)), env.model.g)
        };
        let condition = states(&traj);
        let initial_condition = states(&finish(&initial_x));
        let excursion_rad = Joints::from_fn(|j, _| {
            fine.t
                .iter()
                .map(|&t| (traj.eval(t).q[j] - hold[j]).abs())
                .fold(0.0, f64::max)
        });
        Ok((
            traj,
            Design {
                condition,
                initial_condition,
                evaluations,
                excursion_rad,
                sized_by: sized.sized_by,
            },
        ))
    }

    /// The series for shape `x` (projected), joint j scaled by `scale[j]`.
    fn from_shape(hold: Joints, omega: f64, periods: u32, x: &[f64], scale: &Joints) -> Self {
        let n = x.len() / 6;
        let mut x = x.to_vec();
        project(&mut x, n);
        let coeff = |j: usize, i: usize| x[j * 2 * n + i] * scale[j];
        let a: Vec<Joints> = (0..n)
            .map(|l| Joints::from_fn(|j, _| coeff(j, l)))
            .collect();
        let b: Vec<Joints> = (0..n)
            .map(|l| Joints::from_fn(|j, _| coeff(j, n + l)))
            .collect();
        let offset = hold
            + b.iter()
                .enumerate()
                .map(|(l, b)| b / (omega * (l + 1) as f64))
                .sum::<Joints>();
        Self {
            hold,
            omega,
            periods,
            a,
            b,
            offset,
        }
    }

    /// The series at `t_s` (not held outside the run). Real-time safe.
    pub fn eval(&self, t_s: f64) -> Setpoint {
        let mut s = Setpoint {
            q: self.offset,
            qd: Joints::zeros(),
            qdd: Joints::zeros(),
        };
        for (l, (a, b)) in self.a.iter().zip(&self.b).enumerate() {
            let w = self.omega * (l + 1) as f64;
            let (sin, cos) = (w * t_s).sin_cos();
            s.q += (a * sin - b * cos) / w;
            s.qd += a * cos + b * sin;
            s.qdd += (b * cos - a * sin) * w;
        }
        s
    }

    /// The held pose, where the run starts and ends.
    pub fn hold(&self) -> Joints {
        self.hold
    }

    /// One period, s.
    pub fn period_s(&self) -> f64 {
        TAU / self.omega
    }

    /// Coefficients a_jl, b_jl (rad/s): `[l − 1][j]`.
    pub fn coefficients(&self) -> (&[Joints], &[Joints]) {
        (&self.a, &self.b)
    }

    /// Samples every control period of the whole run against `env`: the first sample out
    /// of it, by time.
    pub fn check(&self, env: &Envelope) -> Result<(), ExciteError> {
        let inside = env.inside_safe_volume(&self.hold);
        let n = (self.duration() / env.dt_s).ceil() as u64;
        for k in 0..=n {
            let t = (k as f64 * env.dt_s).min(self.duration());
            if let Some(e) = env.violation(t, &self.eval(t), inside) {
                return Err(e);
            }
        }
        Ok(())
    }
}

impl Trajectory for Excitation {
    fn sample(&self, t_s: f64) -> Result<Setpoint, TrajError> {
        Ok(if t_s <= 0.0 || t_s >= self.duration() {
            Setpoint::rest(self.hold)
        } else {
            self.eval(t_s)
        })
    }

    fn duration(&self) -> f64 {
        self.period_s() * f64::from(self.periods)
    }
}

/// The column-scaled condition number of the regressor stacked over `states`: each
/// column divided by its norm, cond = √(λmax / λmin) of the scaled YᵀY (infinite when a
/// column is zero or the columns are dependent).
pub fn condition_number(states: impl IntoIterator<Item = Setpoint>, g: f64) -> f64 {
    let mut gram = [[0.0; PARAMS]; PARAMS];
    for s in states {
        let y = regressor(&s.q, &s.qd, &s.qdd, g);
        for r in 0..3 {
            // The rows are sparse: accumulate the products of their non-zero entries only.
            let mut nz = [(0usize, 0.0); PARAMS];
            let mut count = 0;
            for c in 0..PARAMS {
                if y[(r, c)] != 0.0 {
                    nz[count] = (c, y[(r, c)]);
                    count += 1;
                }
            }
            for i in 0..count {
                let (ci, vi) = nz[i];
                for &(ck, vk) in &nz[i..count] {
                    gram[ci][ck] += vi * vk;
                }
            }
        }
    }
    let norm: [f64; PARAMS] = std::array::from_fn(|i| gram[i][i].sqrt());
    if norm.iter().any(|n| !(*n > 0.0 && n.is_finite())) {
        return f64::INFINITY;
    }
    let scaled = SMatrix::<f64, PARAMS, PARAMS>::from_fn(|i, k| {
        let (i, k) = (i.min(k), i.max(k));
        gram[i][k] / (norm[i] * norm[k])
    });
    let ev = SymmetricEigen::new(scaled).eigenvalues;
    let (min, max) = (ev.min(), ev.max());
    if min > 0.0 && max.is_finite() {
        (max / min).sqrt()
    } else {
        f64::INFINITY
    }
}

/// Projects shape `x` (per joint j: a_j1..a_jN, then b_j1..b_jN) orthogonally onto the
/// rest conditions Σ_l a_jl = 0 and Σ_l l·b_jl = 0.
fn project(x: &mut [f64], n: usize) {
    let l2: f64 = (1..=n).map(|l| (l * l) as f64).sum();
    for j in 0..3 {
        let (a, b) = x[j * 2 * n..(j + 1) * 2 * n].split_at_mut(n);
        let mean = a.iter().sum::<f64>() / n as f64;
        a.iter_mut().for_each(|v| *v -= mean);
        let k = b
            .iter()
            .enumerate()
            .map(|(l, v)| (l + 1) as f64 * v)
            .sum::<f64>()
            / l2;
        b.iter_mut()
            .enumerate()
            .for_each(|(l, v)| *v -= k * (l + 1) as f64);
    }
}

/// A standard normal shape for `n` harmonics (Box–Muller on the seeded generator).
fn random_shape(rng: &mut fastrand::Rng, n: usize) -> Vec<f64> {
    (0..6 * n)
        .map(|_| {
            let (u, v) = (1.0 - rng.f64(), rng.f64());
            (-2.0 * u.ln()).sqrt() * (TAU * v).cos()
        })
        .collect()
}

/// sin and cos of every harmonic at the sample times.
struct Grid {
    omega: f64,
    n: usize,
    t: Vec<f64>,
    /// [k * n + l]: sin(ω (l + 1) t_k), cos(ω (l + 1) t_k).
    sin: Vec<f64>,
    cos: Vec<f64>,
}

impl Grid {
    fn new(omega: f64, n: usize, t: Vec<f64>) -> Self {
        let (mut sin, mut cos) = (
            Vec::with_capacity(t.len() * n),
            Vec::with_capacity(t.len() * n),
        );
        for &t in &t {
            for l in 1..=n {
                let (s, c) = (omega * l as f64 * t).sin_cos();
                sin.push(s);
                cos.push(c);
            }
        }
        Self {
            omega,
            n,
            t,
            sin,
            cos,
        }
    }

    /// The unscaled motion of shape `x` (projected) at sample k: q − hold, q̇, q̈.
    fn motion(&self, x: &[f64], k: usize) -> (Joints, Joints, Joints) {
        let n = self.n;
        let (sin, cos) = (&self.sin[k * n..(k + 1) * n], &self.cos[k * n..(k + 1) * n]);
        let (mut d, mut v, mut a) = (Joints::zeros(), Joints::zeros(), Joints::zeros());
        for j in 0..3 {
            let (ca, cb) = x[j * 2 * n..(j + 1) * 2 * n].split_at(n);
            for l in 0..n {
                let w = self.omega * (l + 1) as f64;
                d[j] += (ca[l] * sin[l] - cb[l] * (cos[l] - 1.0)) / w;
                v[j] += ca[l] * cos[l] + cb[l] * sin[l];
                a[j] += (cb[l] * cos[l] - ca[l] * sin[l]) * w;
            }
        }
        (d, v, a)
    }
}

/// A shape sized to the envelope.
struct Sized {
    /// Per joint: the factor on the shape's coefficients.
    scale: Joints,
    /// Largest |q − hold| per joint at that scale.
    excursion: Joints,
    sized_by: [Limit; 3],
    /// The sized motion at the grid's samples.
    states: Vec<Setpoint>,
}

/// Sizes and scores shapes on one grid.
#[derive(Clone, Copy)]
struct Scorer<'a> {
    env: &'a Envelope,
    hold: Joints,
    inside: bool,
    grid: &'a Grid,
}

impl Scorer<'_> {
    /// Each joint's motion as large as its joint, speed and acceleration bounds allow, then
    /// a common factor (bisection) for the torque and the safe volume.
    fn size(&self, x: &[f64]) -> Sized {
        let n = self.grid.n;
        let mut x = x.to_vec();
        project(&mut x, n);
        let motion: Vec<_> = (0..self.grid.t.len())
            .map(|k| self.grid.motion(&x, k))
            .collect();
        let mut scale = Joints::repeat(f64::INFINITY);
        let mut sized_by = [Limit::Joint; 3];
        for j in 0..3 {
            let (lo, hi) = self.env.q_bounds(j);
            let mut bound = |s: f64, limit| {
                if s < scale[j] {
                    scale[j] = s;
                    sized_by[j] = limit;
                }
            };
            for (d, v, a) in &motion {
                if d[j] > 0.0 {
                    bound((hi - self.hold[j]) / d[j], Limit::Joint);
                } else if d[j] < 0.0 {
                    bound((lo - self.hold[j]) / d[j], Limit::Joint);
                }
                bound(self.env.qd_bound(j) / v[j].abs(), Limit::Speed);
                bound(self.env.qdd_bound(j) / a[j].abs(), Limit::Acceleration);
            }
            if !scale[j].is_finite() {
                scale[j] = 0.0;
            }
        }
        let states = |f: f64| -> Vec<Setpoint> {
            let s = scale * f;
            motion
                .iter()
                .map(|(d, v, a)| Setpoint {
                    q: self.hold + d.component_mul(&s),
                    qd: v.component_mul(&s),
                    qdd: a.component_mul(&s),
                })
                .collect()
        };
        // The linear bounds hold by construction (to rounding): only the torque and the
        // volume are left.
        let first_violation = |st: &[Setpoint]| {
            st.iter()
                .find_map(|s| self.env.torque_or_volume(s, self.inside))
        };
        let mut st = states(1.0);
        let mut factor = 1.0;
        if let Some(limit) = first_violation(&st) {
            // The hold pose itself is inside (checked first): bisect on [0, 1].
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..14 {
                let mid = 0.5 * (lo + hi);
                if first_violation(&states(mid)).is_some() {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            factor = lo;
            st = states(lo);
            sized_by = [limit; 3];
        }
        let scale = scale * factor;
        let excursion = Joints::from_fn(|j, _| {
            st.iter()
                .map(|s| (s.q[j] - self.hold[j]).abs())
                .fold(0.0, f64::max)
        });
        Sized {
            scale,
            excursion,
            sized_by,
            states: st,
        }
    }

    /// The criterion: the condition number of the sized shape.
    fn score(&self, x: &[f64]) -> f64 {
        let sized = self.size(x);
        let c = condition_number(sized.states.iter().copied(), self.env.model.g);
        if c.is_nan() {
            f64::INFINITY
        } else {
            c
        }
    }
}

/// Random restarts, then compass searches from the best: the best shape, the first random
/// shape, and the evaluations made.
fn search(scorer: &Scorer, rng: &mut fastrand::Rng, n: usize) -> (Vec<f64>, Vec<f64>, usize) {
    let mut evals = 0;
    let mut score = |x: &[f64]| {
        evals += 1;
        scorer.score(x)
    };
    let mut starts: Vec<(f64, Vec<f64>)> = (0..RESTARTS)
        .map(|_| {
            let x = random_shape(rng, n);
            (score(&x), x)
        })
        .collect();
    let first = starts[0].1.clone();
    starts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let budget = (EVALUATIONS - RESTARTS) / LOCAL_SEARCHES;
    let mut best = starts[0].clone();
    for (f0, x0) in starts.into_iter().take(LOCAL_SEARCHES) {
        let (f, x) = compass(&mut score, rng, f0, x0, budget);
        if f < best.0 {
            best = (f, x);
        }
    }
    (best.1, first, evals)
}

/// Compass search from `x` (score `f`): each coordinate in a random order, a step of ±h,
/// the first improvement taken; h halves after a sweep without one.
fn compass(
    score: &mut impl FnMut(&[f64]) -> f64,
    rng: &mut fastrand::Rng,
    mut f: f64,
    mut x: Vec<f64>,
    budget: usize,
) -> (f64, Vec<f64>) {
    // Each joint's scale is sized away: give every joint's coefficients unit RMS, so that
    // one step length suits them all.
    let n2 = x.len() / 3;
    for block in x.chunks_mut(n2) {
        let rms = (block.iter().map(|v| v * v).sum::<f64>() / n2 as f64).sqrt();
        if rms > 0.0 {
            block.iter_mut().for_each(|v| *v /= rms);
        }
    }
    let mut h = 0.5;
    let mut used = 0;
    let mut order: Vec<usize> = (0..x.len()).collect();
    while used < budget && h > 1e-3 {
        rng.shuffle(&mut order);
        let mut improved = false;
        'sweep: for &i in &order {
            for step in [h, -h] {
                if used >= budget {
                    break 'sweep;
                }
                x[i] += step;
                let g = score(&x);
                used += 1;
                if g < f {
                    f = g;
                    improved = true;
                    break;
                }
                x[i] -= step;
            }
        }
        if !improved {
            h *= 0.5;
        }
    }
    (f, x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};
    use std::sync::OnceLock;

    const HANGING: [f64; 3] = [0.0, PI, FRAC_PI_2];

    fn env() -> Envelope {
        Envelope::from_config(&Config::default())
    }

    /// The default excitation from the hanging pose, built once for all the tests.
    fn default_run() -> &'static (Excitation, Design) {
        static RUN: OnceLock<(Excitation, Design)> = OnceLock::new();
        RUN.get_or_init(|| {
            let t0 = std::time::Instant::now();
            let r = Excitation::optimised(Joints::from(HANGING), &ExciteParams::default(), &env())
                .unwrap();
            eprintln!(
                "optimised in {:.2} s: {:?}",
                t0.elapsed().as_secs_f64(),
                r.1
            );
            r
        })
    }

    #[test]
    fn starts_and_ends_at_rest_at_the_held_pose() {
        let (x, _) = default_run();
        let hold = Joints::from(HANGING);
        assert_eq!(x.duration(), 30.0);
        for k in 0..=3 {
            let s = x.eval(k as f64 * 10.0);
            assert!((s.q - hold).amax() < 1e-9, "{k}: {s:?}");
            assert!(s.qd.amax() < 1e-9 && s.qdd.amax() < 1e-9, "{k}: {s:?}");
        }
        // The sampled trajectory is continuous into the hold at both ends.
        for t in [1e-7, x.duration() - 1e-7] {
            let s = x.sample(t).unwrap();
            assert!(
                (s.q - hold).amax() < 1e-9 && s.qd.amax() < 1e-5,
                "{t}: {s:?}"
            );
        }
        assert_eq!(x.sample(-1.0).unwrap(), Setpoint::rest(hold));
        assert_eq!(x.sample(31.0).unwrap(), Setpoint::rest(hold));
        // And it moves in between.
        assert!(x.eval(2.5).qd.amax() > 0.1);
    }

    #[test]
    fn derivatives_are_those_of_the_position() {
        let (x, _) = default_run();
        let h = 1e-5;
        for k in 0..200 {
            let t = 0.0731 + k as f64 * 0.15;
            let s = x.eval(t);
            let (p, m) = (x.eval(t + h), x.eval(t - h));
            let qd = (p.q - m.q) / (2.0 * h);
            let qdd = (p.qd - m.qd) / (2.0 * h);
            assert!((qd - s.qd).amax() < 1e-6, "t={t}: {qd} vs {}", s.qd);
            assert!((qdd - s.qdd).amax() < 1e-6, "t={t}: {qdd} vs {}", s.qdd);
        }
    }

    #[test]
    fn is_deterministic_for_a_seed_and_differs_across_seeds() {
        let (x, d) = default_run();
        let again =
            Excitation::optimised(Joints::from(HANGING), &ExciteParams::default(), &env()).unwrap();
        assert_eq!(&again.0, x);
        assert_eq!(again.1.condition, d.condition);
        let other = Excitation::optimised(
            Joints::from(HANGING),
            &ExciteParams {
                seed: 2,
                ..ExciteParams::default()
            },
            &env(),
        )
        .unwrap();
        assert!((other.0.eval(3.3).q - x.eval(3.3).q).amax() > 1e-3);
        assert_ne!(other.0.coefficients(), x.coefficients());
    }

    /// Every control period within the bounds, computed here from the configuration.
    #[test]
    fn every_sample_is_within_the_limits_and_the_torque_bound() {
        let (x, d) = default_run();
        let cfg = Config::default();
        let l = &cfg.limits;
        let model = ArmModel::from_config(&cfg.model);
        let mut peak_qd = Joints::zeros();
        for k in 0..=30_000 {
            let s = x.sample(k as f64 * 1e-3).unwrap();
            let tau = model.inverse(&s.q, &s.qd, &s.qdd);
            for j in 0..3 {
                assert!(s.q[j] >= l.q_min_rad[j] + 0.1 && s.q[j] <= l.q_max_rad[j] - 0.1);
                assert!(s.qd[j].abs() <= 0.5 * l.qd_max_rad_s[j]);
                assert!(s.qdd[j].abs() <= l.qdd_max_rad_s2[j]);
                assert!(tau[j].abs() <= 0.8 * cfg.controller.tau_max_nm[j]);
                peak_qd[j] = peak_qd[j].max(s.qd[j].abs());
            }
        }
        // The motion uses the envelope: each joint is sized to touch one of its bounds.
        assert!(d.excursion_rad.min() > 0.3, "{d:?}");
        eprintln!("peak speeds {peak_qd}, {d:?}");
    }

    #[test]
    fn optimisation_improves_the_condition_number() {
        let (_, d) = default_run();
        let (_, raw) =
            Excitation::unoptimised(Joints::from(HANGING), &ExciteParams::default(), &env())
                .unwrap();
        eprintln!(
            "condition: optimised {:.2}, unoptimised {:.2}",
            d.condition, raw.condition
        );
        assert!(d.condition < raw.condition, "{d:?} vs {raw:?}");
        assert_eq!(raw.condition, d.initial_condition);
        // Measured 2.11 (3.54 before the search); the bound leaves a margin.
        assert!(d.condition < 4.0, "{d:?}");
        // Other seeds too, and a short period from another pose.
        for seed in [7, 42] {
            let p = ExciteParams {
                seed,
                period_s: 4.0,
                periods: 1,
                ..ExciteParams::default()
            };
            let q0 = Joints::new(0.5, 2.0, 0.3);
            let (_, opt) = Excitation::optimised(q0, &p, &env()).unwrap();
            let (_, raw) = Excitation::unoptimised(q0, &p, &env()).unwrap();
            eprintln!("seed {seed}: {opt:?}, unoptimised {:.2}", raw.condition);
            assert!(opt.condition < raw.condition && opt.condition < 4.0);
        }
    }

    #[test]
    fn a_reduced_amplitude_scales_the_motion() {
        let (x, d) = default_run();
        let p = ExciteParams {
            amplitude: 0.3,
            ..ExciteParams::default()
        };
        let (small, ds) = Excitation::optimised(Joints::from(HANGING), &p, &env()).unwrap();
        let hold = Joints::from(HANGING);
        for t in [1.0, 4.2, 7.7] {
            let (a, b) = (x.eval(t), small.eval(t));
            assert!(((b.q - hold) - (a.q - hold) * 0.3).amax() < 1e-12);
            assert!((b.qd - a.qd * 0.3).amax() < 1e-12);
        }
        assert!((ds.excursion_rad - d.excursion_rad * 0.3).amax() < 1e-9);
        assert!(ds.condition.is_finite());
    }

    #[test]
    fn too_large_an_amplitude_is_refused_naming_the_limit() {
        let p = ExciteParams {
            amplitude: 1.5,
            ..ExciteParams::default()
        };
        let e = Excitation::optimised(Joints::from(HANGING), &p, &env()).unwrap_err();
        let msg = e.to_string();
        match &e {
            ExciteError::Limit {
                t_s, joint, limit, ..
            } => {
                assert!(*t_s > 0.0 && *t_s < 10.0, "{msg}");
                let key = limit.key();
                assert!(msg.contains(key), "{msg}");
                let j = joint.unwrap();
                assert!(msg.contains(&format!("joint {j} would")), "{msg}");
            }
            other => panic!("{other:?}"),
        }
        assert!(msg.starts_with("at t = "), "{msg}");
    }

    #[test]
    fn too_short_a_period_is_refused_naming_the_acceleration_limit() {
        let p = ExciteParams {
            period_s: 0.3,
            ..ExciteParams::default()
        };
        let e = Excitation::optimised(Joints::from(HANGING), &p, &env()).unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(
                e,
                ExciteError::TooSmall {
                    limit: Limit::Acceleration,
                    ..
                }
            ),
            "{msg}"
        );
        assert!(
            msg.contains("limits.qdd_max_rad_s2") && msg.contains("period is too short"),
            "{msg}"
        );
    }

    #[test]
    fn a_pose_outside_the_envelope_or_bad_parameters_are_refused() {
        let e = Excitation::optimised(
            Joints::new(0.0, 3.95, FRAC_PI_2),
            &ExciteParams::default(),
            &env(),
        )
        .unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with("at t = 0.000 s joint 2 would be at 3.9500 rad")
                && msg.contains("limits.q_min_rad, q_max_rad"),
            "{msg}"
        );
        for p in [
            ExciteParams {
                harmonics: 1,
                ..ExciteParams::default()
            },
            ExciteParams {
                period_s: 0.0,
                ..ExciteParams::default()
            },
            ExciteParams {
                amplitude: f64::NAN,
                ..ExciteParams::default()
            },
            ExciteParams {
                periods: 0,
                ..ExciteParams::default()
            },
        ] {
            let e = Excitation::optimised(Joints::from(HANGING), &p, &env()).unwrap_err();
            assert!(matches!(e, ExciteError::Invalid(_)), "{e:?}");
        }
    }

    #[test]
    fn a_tip_inside_the_safe_volume_stays_inside() {
        // Arm up and forward: the tip at about (10, 0, 10) in, inside the box.
        let q0 = Joints::new(0.0, 0.8, 0.2);
        let env = env();
        assert!(env.inside_safe_volume(&q0));
        let p = ExciteParams {
            period_s: 4.0,
            periods: 1,
            ..ExciteParams::default()
        };
        let (x, _) = Excitation::optimised(q0, &p, &env).unwrap();
        for k in 0..=4000 {
            assert!(env.inside_safe_volume(&x.sample(k as f64 * 1e-3).unwrap().q));
        }
    }

    #[test]
    fn an_excitation_keeps_the_daemons_safe_volume_rule() {
        // The envelope's side-of-the-boundary check against the rule's one home, on every
        // control period of the default run (from the hanging pose, outside the volume).
        let cfg = Config::default();
        let (x, _) = default_run();
        let tips = (0..=(x.duration() / cfg.period_s()).ceil() as u64).map(|k| {
            env()
                .kinematics
                .fk(&x.sample(k as f64 * cfg.period_s()).unwrap().q)
        });
        assert_eq!(
            Limits::from_config(&cfg).first_exit_from_safe_volume(tips),
            None
        );
    }

    #[test]
    fn the_condition_number_is_that_of_the_scaled_stacked_regressor() {
        // Against a direct SVD of the stacked, column-scaled regressor.
        let (x, d) = default_run();
        let m = CONDITION_SAMPLES;
        let mut y = nalgebra::DMatrix::<f64>::zeros(3 * m, PARAMS);
        for k in 0..m {
            let s = x.eval(k as f64 * 10.0 / m as f64);
            let r = regressor(&s.q, &s.qd, &s.qdd, 9.81);
            y.view_mut((3 * k, 0), (3, PARAMS)).copy_from(&r);
        }
        for mut c in y.column_iter_mut() {
            let n = c.norm();
            c /= n;
        }
        let sv = y.singular_values();
        let cond = sv.max() / sv.min();
        assert!((cond - d.condition).abs() < 1e-6 * cond, "{cond} vs {d:?}");
    }
}
