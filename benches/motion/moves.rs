//! Move times: the time-optimal move (`Generator::to_rest` from rest at the shipped motion
//! limits, what `armctl move` without `--duration` runs now) against the quintics of
//! before: 2 s (the duration `armctl step --move-duration` defaulted to, and `armctl
//! move`'s help example), and the shortest quintic that keeps the motion speed limit
//! (1.875·Δq/T ≤ q̇ limit), and that keeps the acceleration and jerk limits too
//! (5.77·Δq/T² ≤ q̈ limit, 60·Δq/T³ ≤ q⃛ limit): the generator's own limits.

use super::before::{QUINTIC_PEAK_ACCEL, QUINTIC_PEAK_JERK, QUINTIC_PEAK_SPEED};
use super::Rng;
use armd_core::supervisor::Limits;
use armd_core::traj::{Generator, Motion, Setpoint};
use armd_core::Joints;
use std::f64::consts::{FRAC_PI_2, PI};

/// The old fixed duration, s.
pub const OLD_S: f64 = 2.0;
/// Random pairs of poses.
pub const PAIRS: usize = 20;

pub struct MoveCase {
    pub name: String,
    pub largest_rad: f64,
    pub optimal_s: f64,
    /// Shortest quintic within the speed limit, s.
    pub quintic_qd_s: f64,
    /// Shortest quintic within the speed, acceleration and jerk limits, s.
    pub quintic_all_s: f64,
}

/// The report's moves, then `PAIRS` random pairs within the soft limits.
pub fn measure(l: &Limits, rng: &mut Rng) -> (Vec<MoveCase>, Vec<MoveCase>) {
    let down = Joints::new(0.0, PI, FRAC_PI_2);
    let horizontal = Joints::new(0.0, FRAC_PI_2, 0.0);
    let up = Joints::zeros();
    let report = [
        ("hanging → upright (the report's start pose)", down, up),
        ("horizontal → upright", horizontal, up),
        ("hanging → horizontal", down, horizontal),
        (
            "upright → every joint +0.5 rad (the step)",
            up,
            Joints::repeat(0.5),
        ),
        ("joint 1 alone, 0 → 0.5 rad", up, Joints::new(0.5, 0.0, 0.0)),
    ];
    let mut gen = Generator::new(l.period_s);
    let mut m = Motion::default();
    let mut one = |name: String, a: Joints, b: Joints| {
        gen.to_rest(0.0, &Setpoint::rest(a), &b, &l.motion, None, &mut m)
            .expect("a move between poses within the limits plans");
        let dq = (b - a).abs();
        let mut qd_s = 0.0_f64;
        let mut all_s = 0.0_f64;
        for i in 0..3 {
            qd_s = qd_s.max(QUINTIC_PEAK_SPEED * dq[i] / l.motion.qd[i]);
            let acc = (QUINTIC_PEAK_ACCEL * dq[i] / l.motion.qdd[i]).sqrt();
            let jerk = (QUINTIC_PEAK_JERK * dq[i] / l.motion.qddd[i]).cbrt();
            all_s = all_s.max(acc).max(jerk);
        }
        MoveCase {
            name,
            largest_rad: dq.max(),
            optimal_s: m.duration(),
            quintic_qd_s: qd_s,
            quintic_all_s: qd_s.max(all_s),
        }
    };
    let named = report
        .iter()
        .map(|(n, a, b)| one(n.to_string(), *a, *b))
        .collect();
    let random = (0..PAIRS)
        .map(|k| {
            let a = rng.pose(l);
            let b = rng.pose(l);
            one(format!("random pair {}", k + 1), a, b)
        })
        .collect();
    (named, random)
}
