//! The report's three-point numerical derivatives (§4.6), kept as an option.

use super::{Setpoint, TrajError, Trajectory};

/// Wraps a trajectory and replaces its exact q̇, q̈ by central differences of its positions
/// at t ± δ: q̇ = (q₊ − q₋)/2δ, q̈ = (q₊ − 2q + q₋)/δ². (The report's MATLAB has these with
/// the samples swapped; its C code is right and this follows it.)
#[derive(Debug, Clone)]
pub struct ThreePoint<T> {
    /// The trajectory whose positions are differenced.
    pub inner: T,
    /// Step δ of the differences, s.
    pub delta_s: f64,
}

impl<T: Trajectory> Trajectory for ThreePoint<T> {
    fn sample(&self, t_s: f64) -> Result<Setpoint, TrajError> {
        let d = self.delta_s;
        let q = self.inner.sample(t_s)?.q;
        let before = self.inner.sample(t_s - d)?.q;
        let after = self.inner.sample(t_s + d)?.q;
        Ok(Setpoint {
            q,
            qd: (after - before) / (2.0 * d),
            qdd: (after - 2.0 * q + before) / (d * d),
        })
    }

    fn duration(&self) -> f64 {
        self.inner.duration()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Kinematics;
    use crate::traj::CartesianPath;

    #[test]
    fn approximates_the_exact_derivatives() {
        let exact = CartesianPath::report_circle(Kinematics::default());
        let num = ThreePoint {
            inner: exact,
            delta_s: 0.005,
        };
        for k in 1..100 {
            let t = k as f64 * 0.1;
            let (a, b) = (exact.sample(t).unwrap(), num.sample(t).unwrap());
            assert_eq!(a.q, b.q);
            // Truncation error O(δ²) on a path whose joint speeds are ~0.3 rad/s.
            assert!(
                (a.qd - b.qd).amax() < 1e-4 && (a.qdd - b.qdd).amax() < 5e-3,
                "t={t}"
            );
        }
    }
}
