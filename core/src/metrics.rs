//! Step-response and tracking metrics.
//!
//! Step metrics follow MATLAB's `stepinfo` conventions, measured against the settled value
//! y_ss (the mean of the last 5 % of samples): rise time from 10 % to 90 % of y_ss − y0,
//! overshoot past y_ss in percent of y_ss − y0, 2 % settling time around y_ss. Steady-state
//! error is |target − y_ss| in percent of the step size. A metric that does not exist for a
//! response (it never moves, never settles) is `None`.

use crate::model::Kinematics;
use crate::Joints;

/// Metrics of one joint's step response; serialized, the object every `--json` report
/// prints for a joint (`null` where a metric is undefined).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct StepMetrics {
    /// 1-based joint number.
    pub joint: usize,
    /// Time from 10 % to 90 % of y_ss − y0, s.
    pub rise_time_s: Option<f64>,
    /// Peak past y_ss, percent of y_ss − y0 (0 without overshoot).
    pub overshoot_pct: Option<f64>,
    /// |target − y_ss|, percent of the step size.
    pub steady_state_error_pct: Option<f64>,
    /// Time (on the axis of `t`) from which the response stays within 2 % of y_ss − y0
    /// around y_ss, s.
    pub settling_time_s: Option<f64>,
}

/// Step metrics of samples `y` at times `t`, for a step from `y0` to `target`.
pub fn step_metrics(joint: usize, t: &[f64], y: &[f64], y0: f64, target: f64) -> StepMetrics {
    let mut m = StepMetrics {
        joint,
        ..Default::default()
    };
    let step = target - y0;
    if y.is_empty() || y.len() != t.len() || step.abs() < 1e-12 {
        return m;
    }
    let tail = (y.len() / 20).max(1);
    let y_ss = y[y.len() - tail..].iter().sum::<f64>() / tail as f64;
    m.steady_state_error_pct = Some(((target - y_ss) / step).abs() * 100.0);
    let moved = y_ss - y0;
    if moved.abs() < 1e-9 * step.abs().max(1.0) {
        return m;
    }
    // Normalised response: 0 at the start, 1 when settled.
    let n = |i: usize| (y[i] - y0) / moved;
    let crossing = |level: f64| {
        (0..y.len()).find(|&i| n(i) >= level).map(|i| {
            if i == 0 {
                t[0]
            } else {
                let (a, b) = (n(i - 1), n(i));
                t[i - 1] + (t[i] - t[i - 1]) * (level - a) / (b - a)
            }
        })
    };
    if let (Some(t10), Some(t90)) = (crossing(0.1), crossing(0.9)) {
        m.rise_time_s = Some(t90 - t10);
    }
    let peak = (0..y.len()).map(n).fold(f64::NEG_INFINITY, f64::max);
    m.overshoot_pct = Some(((peak - 1.0) * 100.0).max(0.0));
    let band = 0.02;
    m.settling_time_s = match (0..y.len()).rev().find(|&i| (n(i) - 1.0).abs() > band) {
        None => Some(t[0]),
        Some(i) if i + 1 < y.len() => Some(t[i + 1]),
        Some(_) => None,
    };
    m
}

/// Tracking metrics of a whole run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingMetrics {
    /// RMS over all samples and joints of θd − θ, rad.
    pub rms_joint_rad: f64,
    /// Largest |θd − θ| of any joint, rad.
    pub max_joint_rad: f64,
    /// RMS over samples of |FK(θd) − FK(θ)|, inches.
    pub rms_cartesian_in: f64,
    /// Largest |FK(θd) − FK(θ)|, inches.
    pub max_cartesian_in: f64,
}

/// Accumulates tracking errors sample by sample without storing them. Real-time safe.
#[derive(Debug, Clone, Copy, Default)]
pub struct TrackingAccumulator {
    n: u64,
    sum_sq_joint: f64,
    max_joint: f64,
    sum_sq_cart: f64,
    max_cart: f64,
}

impl TrackingAccumulator {
    /// Real-time: adds one sample of actual `q` against desired `q_des`.
    pub fn add(&mut self, kin: &Kinematics, q: &Joints, q_des: &Joints) {
        let e = q_des - q;
        let c = (kin.fk(q_des) - kin.fk(q)).norm();
        self.n += 1;
        self.sum_sq_joint += e.norm_squared();
        self.max_joint = self.max_joint.max(e.amax());
        self.sum_sq_cart += c * c;
        self.max_cart = self.max_cart.max(c);
    }

    /// The metrics of the samples added so far (all zero when there are none).
    pub fn finish(&self) -> TrackingMetrics {
        if self.n == 0 {
            return TrackingMetrics::default();
        }
        let n = self.n as f64;
        TrackingMetrics {
            rms_joint_rad: (self.sum_sq_joint / (3.0 * n)).sqrt(),
            max_joint_rad: self.max_joint,
            rms_cartesian_in: (self.sum_sq_cart / n).sqrt(),
            max_cartesian_in: self.max_cart,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_order_step_has_the_textbook_metrics() {
        // y = 1 − e^{−t/τ}: rise 10–90 % = τ ln 9, no overshoot, 2 % settling ≈ τ ln 50.
        let tau = 0.05;
        let t: Vec<f64> = (0..20_000).map(|k| k as f64 * 1e-4).collect();
        let y: Vec<f64> = t.iter().map(|t| 1.0 - (-t / tau).exp()).collect();
        let m = step_metrics(1, &t, &y, 0.0, 1.0);
        assert!((m.rise_time_s.unwrap() - tau * 9f64.ln()).abs() < 1e-4);
        assert_eq!(m.overshoot_pct, Some(0.0));
        assert!((m.settling_time_s.unwrap() - tau * 50f64.ln()).abs() < 2e-4);
        assert!(m.steady_state_error_pct.unwrap() < 1e-6);
    }

    #[test]
    fn underdamped_overshoot_matches_the_formula() {
        // Second order, ζ = 0.5: overshoot = exp(−πζ/√(1−ζ²)) ≈ 16.3 %.
        let (wn, z) = (20.0f64, 0.5f64);
        let wd = wn * (1.0 - z * z).sqrt();
        let t: Vec<f64> = (0..30_000).map(|k| k as f64 * 1e-4).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| {
                2.0 - 2.0
                    * (-z * wn * t).exp()
                    * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin())
            })
            .collect();
        let m = step_metrics(2, &t, &y, 0.0, 2.0);
        let want = 100.0 * (-std::f64::consts::PI * z / (1.0 - z * z).sqrt()).exp();
        assert!((m.overshoot_pct.unwrap() - want).abs() < 0.05, "{m:?}");
    }

    #[test]
    fn offset_response_reports_steady_state_error() {
        let t: Vec<f64> = (0..1000).map(|k| k as f64 * 1e-3).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| 0.49 * (1.0 - (-t / 0.02).exp()))
            .collect();
        let m = step_metrics(3, &t, &y, 0.0, 0.5);
        assert!((m.steady_state_error_pct.unwrap() - 2.0).abs() < 1e-6);
    }

    #[test]
    fn no_motion_has_no_rise_time() {
        let t = [0.0, 0.1, 0.2];
        let m = step_metrics(1, &t, &[0.0; 3], 0.0, 1.0);
        assert_eq!(m.rise_time_s, None);
        assert_eq!(m.steady_state_error_pct, Some(100.0));
    }

    #[test]
    fn tracking_rms_and_max() {
        let kin = Kinematics::default();
        let mut acc = TrackingAccumulator::default();
        let q = Joints::new(0.0, 0.5, 0.2);
        acc.add(&kin, &q, &q);
        acc.add(&kin, &q, &(q + Joints::new(0.0, 0.0, 0.1)));
        let m = acc.finish();
        assert!((m.max_joint_rad - 0.1).abs() < 1e-15);
        assert!((m.rms_joint_rad - (0.01f64 / 6.0).sqrt()).abs() < 1e-15);
        // Rotating link 3 by 0.1 rad moves the tip by its chord 2L sin(0.05).
        let chord = 2.0 * 10.0 * 0.05f64.sin();
        assert!((m.max_cartesian_in - chord).abs() < 1e-12);
        assert!((m.rms_cartesian_in - chord / 2f64.sqrt()).abs() < 1e-12);
    }
}
