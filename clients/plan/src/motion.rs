//! The daemon's own motion limits on a plan that keeps them ([`Plan::motion_limited`]):
//! each joint's speed within `limits.qd_max_rad_s × plan_speed_fraction`, its acceleration
//! within `limits.qdd_max_rad_s2` and its jerk within `limits.qddd_max_rad_s3`; and the
//! daemon's look-ahead rule on every point sent: the jerk-limited stop from it, should the
//! buffer run dry there, stays within the soft joint limits.

use crate::build::Plan;
use crate::refusal::{point, refusal_at, when, PlanError};
use armd_core::supervisor::Limits;
use armd_core::traj::otg::{Generator, Motion};
use armd_core::traj::{Setpoint, Trajectory};
use armd_core::{Cartesian, Joints};

/// Half the interval of the central difference of q̈ that gives the jerk, s: the exact q̈
/// (through the Jacobian) differenced, the jerk of the profile held between switches.
const JERK_H_S: f64 = 1e-4;

/// The first motion limit the state `s` at `t` breaks, with the tip named.
pub(crate) fn check_state(
    plan: &Plan,
    limits: &Limits,
    t: f64,
    s: &Setpoint,
    tip: &Cartesian,
) -> Result<(), PlanError> {
    let m = &limits.motion;
    let jerk = jerk(plan, t)?;
    let broken = (0..3).find_map(|j| {
        if s.qd[j].abs() > m.qd[j] {
            Some((j, s.qd[j].abs(), m.qd[j], "rad/s", "move at", SPEED))
        } else if s.qdd[j].abs() > m.qdd[j] {
            Some((
                j,
                s.qdd[j].abs(),
                m.qdd[j],
                "rad/s²",
                "accelerate at",
                ACCEL,
            ))
        } else if jerk[j].abs() > m.qddd[j] {
            Some((j, jerk[j].abs(), m.qddd[j], "rad/s³", "jerk at", JERK))
        } else {
            None
        }
    });
    let Some((joint, value, limit, unit, verb, key)) = broken else {
        return Ok(());
    };
    Err(PlanError::Motion {
        joint,
        key,
        message: format!(
            "{} joint {} would {verb} {value:.3} {unit}, over the daemon's motion limit of \
             {limit:.3} {unit} ({key}); the tip would be at {}: slow the line down \
             (--speed-scale, --duration) or keep it away from the stretched, folded and \
             over-the-base poses",
            when(t, plan.lead_s),
            joint + 1,
            point(tip)
        ),
    })
}

const SPEED: &str = "limits.qd_max_rad_s × plan_speed_fraction";
const ACCEL: &str = "limits.qdd_max_rad_s2";
const JERK: &str = "limits.qddd_max_rad_s3";

/// q⃛ at `t` by the central difference of the exact q̈ (one-sided at the ends).
fn jerk(plan: &Plan, t: f64) -> Result<Joints, PlanError> {
    let end = plan.duration();
    let (a, b) = ((t - JERK_H_S).max(0.0), (t + JERK_H_S).min(end));
    if b <= a {
        return Ok(Joints::zeros());
    }
    let at = |t: f64| {
        plan.traj
            .sample(t)
            .map(|s| s.qdd)
            .map_err(|e| refusal_at(t, plan.lead_s, &e))
    };
    Ok((at(b)? - at(a)?) / (b - a))
}

/// The daemon's look-ahead check on a point: the jerk-limited stop from `s` at the motion
/// limits keeps every joint within its soft limits.
pub(crate) struct StopCheck {
    gen: Generator,
    stop: Motion,
}

impl StopCheck {
    pub(crate) fn new(limits: &Limits) -> Self {
        Self {
            gen: Generator::new(limits.period_s),
            stop: Motion::default(),
        }
    }

    pub(crate) fn point(
        &mut self,
        plan: &Plan,
        limits: &Limits,
        t: f64,
        s: &Setpoint,
    ) -> Result<(), PlanError> {
        let (lo, hi) = (limits.q_min, limits.q_max);
        let range = self
            .gen
            .to_velocity(0.0, s, &Joints::zeros(), &limits.motion, &mut self.stop)
            .map(|_| self.stop.position_range());
        let bad = match range {
            Ok(r) => (0..3)
                .find(|&j| r[j].0 < lo[j] || r[j].1 > hi[j])
                .map(|j| (j, if r[j].0 < lo[j] { r[j].0 } else { r[j].1 })),
            Err(_) => Some((0, s.q[0])),
        };
        let Some((joint, q)) = bad else {
            return Ok(());
        };
        Err(PlanError::Motion {
            joint,
            key: "limits.q_min_rad, q_max_rad",
            message: format!(
                "{} the stop from this point (should the trajectory buffer run dry there) \
                 would take joint {} to {q:.4} rad, outside its soft limits [{}, {}] rad \
                 (limits.q_min_rad, q_max_rad): the daemon would refuse the point; keep the \
                 line farther from the joint's limit or slow it down",
                when(t, plan.lead_s),
                joint + 1,
                lo[joint],
                hi[joint]
            ),
        })
    }
}
