//! How a refusal reads: the time (and where in a lead-in), the point, the joint and the
//! configuration key, so that a user can mend the trajectory or the setting.

use armd_core::supervisor::Violation;
use armd_core::traj::TrajError;
use armd_core::Cartesian;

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

pub(crate) fn refusal_at(t: f64, lead_s: f64, e: &TrajError) -> String {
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
    }
}

/// The refusal of a state the daemon's checks would reject, naming the configuration keys.
pub(crate) fn violation(
    at: &str,
    v: Violation,
    l: &armd_config::LimitsConfig,
    tip: &str,
) -> String {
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
