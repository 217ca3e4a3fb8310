//! Joint velocity estimation from sampled angles.

use crate::Joints;
use armd_config::VelocityFilterKind;

/// The report's velocity filter (§2.2.1): ω = (θ − θ_prev)/dt, then averaged with the two
/// previous *filtered* values, or the raw difference. Real-time safe.
#[derive(Debug, Clone, Copy)]
pub struct VelocityFilter {
    kind: VelocityFilterKind,
    dt: f64,
    q_prev: Joints,
    w1: Joints,
    w2: Joints,
}

impl VelocityFilter {
    /// A filter at rest at `q0`, so the first estimate is not a spike.
    pub fn new(kind: VelocityFilterKind, dt: f64, q0: Joints) -> Self {
        Self {
            kind,
            dt,
            q_prev: q0,
            w1: Joints::zeros(),
            w2: Joints::zeros(),
        }
    }

    /// Restarts at rest at `q0`.
    pub fn reset(&mut self, q0: Joints) {
        *self = Self::new(self.kind, self.dt, q0);
    }

    /// Real-time: the velocity estimate after measuring `q`.
    pub fn update(&mut self, q: &Joints) -> Joints {
        self.update_over(q, 1.0)
    }

    /// Real-time: as `update`, when `periods` control periods passed since the previous
    /// sample (the loop skipped deadlines, or the serial device's clock says so, in
    /// fractions of a period): the displacement is divided by the time that really passed,
    /// not by one period. No time passed (`periods` ≤ 0, or not a number) means nothing
    /// new was measured: the estimate stays as it was.
    pub fn update_over(&mut self, q: &Joints, periods: f64) -> Joints {
        // NaN counts as no time either.
        if periods.is_nan() || periods <= 0.0 {
            return self.w1;
        }
        let raw = (q - self.q_prev) / (self.dt * periods);
        self.q_prev = *q;
        let w = match self.kind {
            VelocityFilterKind::Raw => raw,
            VelocityFilterKind::Average3 => (raw + self.w1 + self.w2) / 3.0,
        };
        self.w2 = self.w1;
        self.w1 = w;
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_the_reports_recurrence() {
        // Hand-computed from the report's C code for a ramp of 1 mrad per sample.
        let mut f = VelocityFilter::new(VelocityFilterKind::Average3, 0.001, Joints::zeros());
        let expect = [1.0 / 3.0, 4.0 / 9.0, 16.0 / 27.0];
        for (k, e) in expect.iter().enumerate() {
            let w = f.update(&Joints::repeat(0.001 * (k + 1) as f64));
            assert!((w[0] - e).abs() < 1e-12, "sample {k}: {} vs {e}", w[0]);
        }
        // On a steady ramp the estimate converges to the true speed.
        for k in 3..200 {
            f.update(&Joints::repeat(0.001 * (k + 1) as f64));
        }
        assert!((f.update(&Joints::repeat(0.201))[0] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn skipped_periods_do_not_inflate_the_estimate() {
        // 1 rad/s sampled after 3 periods instead of 1 is still 1 rad/s.
        let mut f = VelocityFilter::new(VelocityFilterKind::Raw, 0.001, Joints::zeros());
        assert!((f.update_over(&Joints::repeat(0.003), 3.0) - Joints::repeat(1.0)).norm() < 1e-12);
    }

    #[test]
    fn samples_a_fraction_of_a_period_apart_are_divided_by_that_fraction() {
        // A serial device's samples 1.25 and 0.75 periods apart (its clock), at 1 rad/s.
        let mut f = VelocityFilter::new(VelocityFilterKind::Raw, 0.001, Joints::zeros());
        assert!((f.update_over(&Joints::repeat(0.00125), 1.25)[0] - 1.0).abs() < 1e-12);
        assert!((f.update_over(&Joints::repeat(0.002), 0.75)[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn no_elapsed_time_leaves_the_estimate_unchanged() {
        let mut f = VelocityFilter::new(VelocityFilterKind::Average3, 0.001, Joints::zeros());
        let w = f.update(&Joints::repeat(0.001));
        let mut untouched = f;
        for p in [0.0, -1.0, f64::NAN] {
            assert_eq!(f.update_over(&Joints::repeat(5.0), p), w);
        }
        // The next real sample is taken against the last real one, as if nothing had come.
        assert_eq!(
            f.update(&Joints::repeat(0.002)),
            untouched.update(&Joints::repeat(0.002))
        );
    }

    #[test]
    fn raw_is_the_backward_difference() {
        let mut f = VelocityFilter::new(VelocityFilterKind::Raw, 0.002, Joints::zeros());
        assert!(
            (f.update(&Joints::new(0.002, 0.004, -0.002)) - Joints::new(1.0, 2.0, -1.0)).norm()
                < 1e-12
        );
    }
}
