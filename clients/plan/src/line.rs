//! A straight line of the tip in Cartesian space (`armctl move --xyz … --linear`): from the
//! tip's position at the pose the arm holds, at rest, to a target, the distance along the
//! line s(t) ∈ [0, L] a time-optimal jerk-limited profile (Ruckig with one degree of
//! freedom) within path limits in in/s, in/s², in/s³, and the joints followed through
//! inverse kinematics with exact derivatives: q̇ = J⁻¹ṗ and q̈ = J⁻¹(p̈ − J̇q̇)
//! ([`Kinematics::joint_rates`], as the report's Cartesian paths do), ṗ = ṡ·u, p̈ = s̈·u
//! for the line's unit direction u.

use armd_core::model::Kinematics;
use armd_core::traj::{Setpoint, TrajError, Trajectory};
use armd_core::{Cartesian, Joints};
use rsruckig::prelude::{
    ControlInterface, DataArrayOrVec, InputParameter, Ruckig, ThrowErrorHandler,
    Trajectory as Profile,
};

/// The largest change of a joint between the held pose and the inverse kinematics of its
/// tip that still counts as the same pose, rad (IK is exact to ~1e-12 rad).
const SAME_POSE_RAD: f64 = 1e-6;
/// A line shorter than this has nothing to move, inches.
const MIN_LENGTH_IN: f64 = 1e-9;

/// The limits of the motion along the line: tip speed, acceleration and jerk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathLimits {
    /// |ṡ| bound, in/s.
    pub v_in_s: f64,
    /// |s̈| bound, in/s².
    pub a_in_s2: f64,
    /// |s⃛| bound, in/s³.
    pub j_in_s3: f64,
}

impl Default for PathLimits {
    /// 10 in/s, 50 in/s², 500 in/s³: a 5 in line takes about 0.8 s. Across the workspace
    /// away from the stretched, folded and over-the-base poses, J⁻¹ is at most ~0.3 rad/in,
    /// so the joints stay well within the shipped motion limits (joint 2's 0.75·15 rad/s,
    /// 33 rad/s², 660 rad/s³, the tightest); near those poses the check refuses the line.
    fn default() -> Self {
        Self {
            v_in_s: 10.0,
            a_in_s2: 50.0,
            j_in_s3: 500.0,
        }
    }
}

impl PathLimits {
    /// The limits of a motion `scale` times as fast (as the core scales its moves): speed
    /// × s, acceleration × s², jerk × s³, the same line in 1/s the time.
    pub fn scaled(&self, scale: f64) -> Self {
        Self {
            v_in_s: self.v_in_s * scale,
            a_in_s2: self.a_in_s2 * scale.powi(2),
            j_in_s3: self.j_in_s3 * scale.powi(3),
        }
    }

    fn valid(&self) -> bool {
        [self.v_in_s, self.a_in_s2, self.j_in_s3]
            .iter()
            .all(|x| x.is_finite() && *x > 0.0)
    }
}

/// Why no line can be planned. The text is the sentence the clients print.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LineError {
    /// The target, a limit or the duration is not finite and positive.
    #[error("the line's target, path limits or duration are not finite and positive")]
    BadInput,
    /// The tip is at the target already.
    #[error("the tip is at the target ({:.3}, {:.3}, {:.3}) in already: nothing to move", .at[0], .at[1], .at[2])]
    AtTarget {
        /// The tip, inches.
        at: Cartesian,
    },
    /// The held pose is not the inverse kinematics of its own tip (the other elbow
    /// branch, or a base angle beyond ±π): the line would start with a jump.
    #[error(
        "the arm holds q = [{:.4}, {:.4}, {:.4}] rad, which is not the inverse kinematics' \
         pose for its tip (elbow-up, base angle within ±π): move with --joint to such a pose \
         first", .held[0], .held[1], .held[2]
    )]
    OtherBranch {
        /// The pose held.
        held: Joints,
    },
    /// `--duration` is shorter than the time-optimal profile.
    #[error(
        "--duration {asked_s} s is shorter than the fastest the line can be within its path \
         limits ({optimum_s:.3} s): give at least that, or no --duration"
    )]
    TooShort {
        /// The duration asked for, s.
        asked_s: f64,
        /// The time-optimal duration, s.
        optimum_s: f64,
    },
    /// The generator found no profile (its own words).
    #[error("the trajectory generator found no profile along the line: {0}")]
    Generator(String),
}

/// The line from the tip at the held pose to the target, followed through IK.
#[derive(Debug, Clone)]
pub struct Line {
    from: Cartesian,
    to: Cartesian,
    /// Unit direction from `from` to `to`.
    dir: Cartesian,
    length_in: f64,
    profile: Profile<1>,
    optimum_s: f64,
    kin: Kinematics,
}

impl Line {
    /// The line from the tip of `held` (at rest) to `to`, time-optimal within `limits`, or
    /// stretched to `duration_s` (refused when shorter than the optimum).
    pub fn new(
        kin: Kinematics,
        held: Joints,
        to: Cartesian,
        limits: &PathLimits,
        duration_s: Option<f64>,
    ) -> Result<Self, LineError> {
        let finite = to.iter().chain(held.iter()).all(|x| x.is_finite());
        if !finite || !limits.valid() || duration_s.is_some_and(|d| !(d.is_finite() && d > 0.0)) {
            return Err(LineError::BadInput);
        }
        let from = kin.fk(&held);
        // A start the IK does not return would make the first point a jump from the hold.
        if kin
            .ik(&from)
            .map_or(true, |q| (q - held).amax() > SAME_POSE_RAD)
        {
            return Err(LineError::OtherBranch { held });
        }
        let length_in = (to - from).norm();
        if length_in < MIN_LENGTH_IN {
            return Err(LineError::AtTarget { at: from });
        }
        let optimum = profile(length_in, limits, None)?;
        let optimum_s = optimum.get_duration();
        let profile = match duration_s {
            None => optimum,
            Some(d) if d < optimum_s => {
                return Err(LineError::TooShort {
                    asked_s: d,
                    optimum_s,
                })
            }
            Some(d) => profile(length_in, limits, Some(d))?,
        };
        Ok(Self {
            from,
            to,
            dir: (to - from) / length_in,
            length_in,
            profile,
            optimum_s,
            kin,
        })
    }

    /// Where the line starts (the tip at the held pose) and ends, inches.
    pub fn ends(&self) -> (Cartesian, Cartesian) {
        (self.from, self.to)
    }

    /// Its length, inches.
    pub fn length_in(&self) -> f64 {
        self.length_in
    }

    /// The time-optimal duration within the path limits, s (the duration when not stretched).
    pub fn optimum_s(&self) -> f64 {
        self.optimum_s
    }

    /// Distance along the line, its rate and acceleration at `t_s`: at rest at the start
    /// before 0, at rest exactly at the target from the end on.
    pub fn along(&self, t_s: f64) -> (f64, f64, f64) {
        if t_s >= self.profile.get_duration() {
            return (self.length_in, 0.0, 0.0);
        }
        let mut p = DataArrayOrVec::<f64, 1>::new(None, 0.0);
        let mut v = DataArrayOrVec::<f64, 1>::new(None, 0.0);
        let mut a = DataArrayOrVec::<f64, 1>::new(None, 0.0);
        self.profile.at_time(
            t_s.max(0.0),
            &mut Some(&mut p),
            &mut Some(&mut v),
            &mut Some(&mut a),
            &mut None,
            &mut None,
        );
        (p[0], v[0], a[0])
    }

    /// The tip at `t_s`, inches.
    pub fn tip(&self, t_s: f64) -> Cartesian {
        self.from + self.dir * self.along(t_s).0
    }
}

/// The 1-DoF profile from rest at 0 to rest at `length_in`, stretched to `min_s` if given.
fn profile(
    length_in: f64,
    limits: &PathLimits,
    min_s: Option<f64>,
) -> Result<Profile<1>, LineError> {
    let mut otg = Ruckig::<1, ThrowErrorHandler>::new(None, 1e-3);
    let mut inp = InputParameter::<1>::new(None);
    inp.control_interface = ControlInterface::Position;
    inp.current_position[0] = 0.0;
    inp.current_velocity[0] = 0.0;
    inp.current_acceleration[0] = 0.0;
    inp.target_position[0] = length_in;
    inp.target_velocity[0] = 0.0;
    inp.target_acceleration[0] = 0.0;
    inp.max_velocity[0] = limits.v_in_s;
    inp.max_acceleration[0] = limits.a_in_s2;
    inp.max_jerk[0] = limits.j_in_s3;
    inp.minimum_duration = min_s;
    let mut out = Profile::<1>::new(None);
    otg.calculate(&inp, &mut out)
        .map_err(|e| LineError::Generator(e.to_string()))?;
    Ok(out)
}

impl Trajectory for Line {
    fn sample(&self, t_s: f64) -> Result<Setpoint, TrajError> {
        let (s, sd, sdd) = self.along(t_s);
        let p = self.from + self.dir * s;
        let fail = |source| TrajError::Unreachable {
            t_s,
            point: p,
            source,
        };
        let q = self.kin.ik(&p).map_err(fail)?;
        let (qd, qdd) = self
            .kin
            .joint_rates(&q, &(self.dir * sd), &(self.dir * sdd))
            .map_err(fail)?;
        Ok(Setpoint { q, qd, qdd })
    }
    fn duration(&self) -> f64 {
        self.profile.get_duration()
    }
}

#[cfg(test)]
mod tests;
