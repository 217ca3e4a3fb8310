//! BEFORE #25, re-implemented from the git history (`git show ef299fe^:core/src/supervisor/
//! trajectory.rs`, fn `stop_segment`): the stop was a quintic to rest over
//! T = max(period, max over joints of 1.5·|q̇|/qdd_stop and |q̈|/qdd_stop), to
//! q + q̇·T/2 + q̈·T²/12 clamped to the soft limits, with `qdd_stop` = 20 rad/s² (the old
//! `[limits] qdd_stop_rad_s2` default). Moves were rest-to-rest quintics over a duration
//! the client gave. The quintic itself is still the core's (`traj::Segment::to_rest`).

use armd_core::supervisor::Limits;
use armd_core::traj::{Segment, Setpoint};
use armd_core::Joints;

/// The old `[limits] qdd_stop_rad_s2` default, rad/s².
pub const QDD_STOP: f64 = 20.0;
/// A rest-to-rest quintic's peak speed is this × Δq/T (at T/2).
pub const QUINTIC_PEAK_SPEED: f64 = 1.875;
/// Its peak acceleration is this × Δq/T² (10/√3, at T/2 ∓ T/(2√3)).
pub const QUINTIC_PEAK_ACCEL: f64 = 5.773_502_691_896_258;
/// Its peak jerk is this × Δq/T³ (at either end).
pub const QUINTIC_PEAK_JERK: f64 = 60.0;

/// The old stop from `from` at `t0_s`: its duration and the quintic.
pub fn stop(l: &Limits, t0_s: f64, from: &Setpoint) -> (f64, Segment) {
    let mut t = l.period_s;
    for i in 0..3 {
        let (v, a) = (from.qd[i].abs(), from.qdd[i].abs());
        t = t.max(1.5 * v / QDD_STOP).max(a / QDD_STOP);
    }
    let mut target = from.q;
    for i in 0..3 {
        let h = from.qd[i] * t / 2.0 + from.qdd[i] * t * t / 12.0;
        target[i] = (from.q[i] + h).clamp(l.q_min[i], l.q_max[i]);
    }
    (t, Segment::to_rest(t0_s, from, target, t))
}

/// The old stop's state at `t_s`: after its end the arm held where it ended (the segment
/// itself extrapolates).
pub fn stop_at(seg: &Segment, t1_s: f64, t_s: f64) -> Setpoint {
    if t_s >= t1_s {
        Setpoint::rest(seg.eval(t1_s).q)
    } else {
        seg.eval(t_s)
    }
}

/// The quintic's coefficients of local time τ per joint (as poly.rs computes them, end at
/// rest), for its derivatives in closed form.
fn coeffs(from: &Setpoint, target: &Joints, t: f64) -> [[f64; 6]; 3] {
    [0, 1, 2].map(|j| {
        let (q0, v0, a0) = (from.q[j], from.qd[j], from.qdd[j]);
        let h = target[j] - q0;
        [
            q0,
            v0,
            a0 / 2.0,
            (20.0 * h - 12.0 * v0 * t - 3.0 * a0 * t * t) / (2.0 * t.powi(3)),
            (-30.0 * h + 16.0 * v0 * t + 3.0 * a0 * t * t) / (2.0 * t.powi(4)),
            (12.0 * h - 6.0 * v0 * t - a0 * t * t) / (2.0 * t.powi(5)),
        ]
    })
}

/// Analytically, the old stop's peak |q̈| and |q⃛| per joint over [0, T]: q̈ is a cubic
/// and q⃛ a quadratic in τ, so each peaks at an end or where its derivative vanishes.
pub fn peaks(from: &Setpoint, target: &Joints, t: f64) -> (Joints, Joints) {
    let c = coeffs(from, target, t);
    let mut acc = Joints::zeros();
    let mut jerk = Joints::zeros();
    for (j, c) in c.iter().enumerate() {
        let qdd =
            |x: f64| 2.0 * c[2] + 6.0 * c[3] * x + 12.0 * c[4] * x * x + 20.0 * c[5] * x.powi(3);
        let qddd = |x: f64| 6.0 * c[3] + 24.0 * c[4] * x + 60.0 * c[5] * x * x;
        // Roots of q⃛ (extrema of q̈) and of q⁗ = 24c4 + 120c5τ (extremum of q⃛).
        let mut at = vec![0.0, t];
        let (qa, qb, qc) = (60.0 * c[5], 24.0 * c[4], 6.0 * c[3]);
        if qa.abs() > 1e-300 {
            let disc = qb * qb - 4.0 * qa * qc;
            if disc >= 0.0 {
                at.push((-qb + disc.sqrt()) / (2.0 * qa));
                at.push((-qb - disc.sqrt()) / (2.0 * qa));
            }
            at.push(-qb / (2.0 * qa));
        } else if qb.abs() > 1e-300 {
            at.push(-qc / qb);
        }
        for x in at.into_iter().filter(|x| (0.0..=t).contains(x)) {
            acc[j] = acc[j].max(qdd(x).abs());
            jerk[j] = jerk[j].max(qddd(x).abs());
        }
    }
    (acc, jerk)
}
