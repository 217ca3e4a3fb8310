//! How a refusal reads: the time (and where in a lead-in), the point, the joint and the
//! configuration key, so that a user can mend the trajectory or the setting; and
//! [`PlanError`], the one error of [`plan`](crate::plan), [`check`](crate::check) and
//! [`predict`](crate::predict).

use crate::line::LineError;
use armd_core::sim::SimError;
use armd_core::supervisor::Violation;
use armd_core::traj::excite::ExciteError;
use armd_core::traj::TrajError;
use armd_core::Cartesian;

/// Why a plan is refused before anything moves. Its text is the whole sentence the clients
/// print after "trajectory refused: " (they show it as one line, never as a chain), so it
/// includes the text of the error it keeps as its source.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The trajectory cannot be sampled at `t` s of the plan (a point out of reach, a
    /// trajectory that defines nothing).
    #[error("{}", sample_text(*.t, *.lead_s, .source))]
    Sample {
        /// Time of the sample in the whole plan, s.
        t: f64,
        /// The plan's lead-in, s (0: none).
        lead_s: f64,
        /// Why the sample failed.
        #[source]
        source: TrajError,
    },
    /// No lead-in joins the held pose to the start of the motion.
    #[error("{0}")]
    LeadIn(#[source] TrajError),
    /// The waypoints of a file define no spline.
    #[error("{0}")]
    Spline(#[source] TrajError),
    /// An excitation that leaves its envelope (the limits, the safe volume) or has too
    /// little room to excite a joint.
    #[error("{0}")]
    Excite(#[source] ExciteError),
    /// A state the daemon's checks reject; `message` names the time, the joint, its limit
    /// and the configuration key.
    #[error("{message}")]
    Limits {
        /// The limit broken.
        violation: Violation,
        /// The sentence the user reads.
        message: String,
    },
    /// The path between two points sent leaves the limits (the daemon would refuse the
    /// later point).
    #[error("{0}")]
    Between(String),
    /// The tip leaves the safe volume once inside it, or during the path proper.
    #[error("{0}")]
    SafeVolume(String),
    /// The offline simulator stops: the daemon would refuse, reject a setpoint or fault.
    #[error("{0}")]
    Simulation(#[source] SimError),
    /// The offline simulator predicts a speed over a joint's limit: the daemon would fault.
    #[error("{0}")]
    OverSpeed(String),
    /// No straight line can be planned ([`crate::line`]).
    #[error("{0}")]
    Line(#[source] LineError),
    /// A plan that keeps the daemon's own motion limits ([`crate::Plan::motion_limited`])
    /// breaks one (a joint too fast, accelerating or jerking too hard, or the stop from a
    /// point leaving the soft limits); `message` names the time, the tip, the joint and the
    /// configuration key.
    #[error("{message}")]
    Motion {
        /// The joint, 0-based.
        joint: usize,
        /// The configuration key of the limit broken.
        key: &'static str,
        /// The sentence the user reads.
        message: String,
    },
}

/// "at t = 1.234 s (0.123 s into the path)" for a time `t` of the whole trajectory.
pub(crate) fn when(t: f64, lead_s: f64) -> String {
    if lead_s <= 0.0 {
        format!("at t = {t:.3} s")
    } else if t < lead_s {
        format!("at t = {t:.3} s (during the {lead_s:.3} s lead-in)")
    } else {
        format!(
            "at t = {t:.3} s ({:.3} s into the path, after a {lead_s:.3} s lead-in)",
            t - lead_s
        )
    }
}

pub(crate) fn point(p: &Cartesian) -> String {
    format!("({:.3}, {:.3}, {:.3}) in", p[0], p[1], p[2])
}

/// The refusal of a sample of the plan that failed at `t`.
pub(crate) fn refusal_at(t: f64, lead_s: f64, e: &TrajError) -> PlanError {
    PlanError::Sample {
        t,
        lead_s,
        source: *e,
    }
}

fn sample_text(t: f64, lead_s: f64, e: &TrajError) -> String {
    match e {
        TrajError::Unreachable {
            point: p, source, ..
        } => {
            format!(
                "{} the path reaches {}: {source}",
                when(t, lead_s),
                point(p)
            )
        }
        TrajError::Invalid(why) => format!("{}: {why}", when(t, lead_s)),
        TrajError::LeadIn(why) => format!("{}: {e}: {why}", when(t, lead_s)),
    }
}

/// The refusal of a state the daemon's checks would reject, naming the configuration keys.
pub(crate) fn violation(
    at: &str,
    v: Violation,
    l: &armd_config::LimitsConfig,
    tip: &str,
) -> PlanError {
    PlanError::Limits {
        violation: v,
        message: violation_text(at, v, l, tip),
    }
}

fn violation_text(at: &str, v: Violation, l: &armd_config::LimitsConfig, tip: &str) -> String {
    match v {
        Violation::NonFinite { joint } => format!("{at} joint {} is not finite", joint + 1),
        Violation::OutsideJointLimits { joint, q } => format!(
            "{at} joint {} would be at {q:.4} rad, outside its soft limits [{}, {}] rad \
             (limits.q_min_rad, q_max_rad); the tip would be at {tip}",
            joint + 1,
            l.q_min_rad[joint],
            l.q_max_rad[joint],
        ),
        Violation::OverSpeed { joint, qd } => format!(
            "{at} joint {} would move at {:.3} rad/s, over its limit of {} rad/s \
             (limits.qd_max_rad_s); the tip would be at {tip}",
            joint + 1,
            qd.abs(),
            l.qd_max_rad_s[joint],
        ),
    }
}
