//! Forward and inverse kinematics in DESIGN.md's conventions, lengths in inches.

use crate::{Cartesian, Joints};
use nalgebra::Matrix3;
use std::f64::consts::FRAC_PI_2;
use thiserror::Error;

/// Why a Cartesian target has no joint solution (or no joint rates).
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum IkError {
    /// A coordinate of the target is NaN or infinite.
    #[error("target ({x}, {y}, {z}) in is not finite")]
    NonFinite {
        /// Target x, inches.
        x: f64,
        /// Target y, inches.
        y: f64,
        /// Target z, inches.
        z: f64,
    },
    /// The target is farther from the shoulder than the stretched arm reaches (2L).
    #[error("target is {distance_in:.3} in from the shoulder, beyond the reach of {reach_in} in")]
    OutOfReach {
        /// Distance of the target from the shoulder, inches.
        distance_in: f64,
        /// The reach 2L, inches.
        reach_in: f64,
    },
    /// The target is the shoulder itself (the origin).
    #[error("target is at the shoulder axis, where the elbow angle is undefined")]
    AtShoulder,
    /// From [`Kinematics::joint_rates`]: J is singular at the pose.
    #[error("pose is singular (arm stretched, folded or over the base axis): Cartesian rates have no joint solution")]
    Singular,
}

/// The arm's kinematics: two planar links of equal length on a base yaw joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Link length L, inches.
    pub link_in: f64,
}

impl Default for Kinematics {
    fn default() -> Self {
        Self { link_in: 10.0 }
    }
}

impl Kinematics {
    /// Kinematics with link length `link_in`, inches.
    pub fn new(link_in: f64) -> Self {
        Self { link_in }
    }

    /// Tip position, inches: R = L(sin θ2 + cos θ3), z = L(cos θ2 − sin θ3),
    /// x = R cos θ1, y = R sin θ1. Real-time safe.
    pub fn fk(&self, q: &Joints) -> Cartesian {
        let l = self.link_in;
        let r = l * (q[1].sin() + q[2].cos());
        let z = l * (q[1].cos() - q[2].sin());
        Cartesian::new(r * q[0].cos(), r * q[0].sin(), z)
    }

    /// Joint angles for a tip position, inches (elbow-up branch of the report). Real-time safe.
    pub fn ik(&self, p: &Cartesian) -> Result<Joints, IkError> {
        let (x, y, z) = (p[0], p[1], p[2]);
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            return Err(IkError::NonFinite { x, y, z });
        }
        let l = self.link_in;
        let r = x.hypot(y);
        let d = r.hypot(z);
        if d > 2.0 * l {
            return Err(IkError::OutOfReach {
                distance_in: d,
                reach_in: 2.0 * l,
            });
        }
        if d == 0.0 {
            return Err(IkError::AtShoulder);
        }
        let beta = z.atan2(r);
        // max(0) guards the rounding of L² − d²/4 at full stretch.
        let gamma = (l * l - d * d / 4.0).max(0.0).sqrt().atan2(d / 2.0);
        Ok(Joints::new(
            y.atan2(x),
            FRAC_PI_2 - gamma - beta,
            gamma - beta,
        ))
    }

    /// Jacobian ∂p/∂q (inches per radian). Real-time safe.
    pub fn jacobian(&self, q: &Joints) -> Matrix3<f64> {
        let l = self.link_in;
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (s3, c3) = q[2].sin_cos();
        let r = l * (s2 + c3);
        let (r2, r3) = (l * c2, -l * s3);
        let (z2, z3) = (-l * s2, -l * c3);
        Matrix3::new(
            -r * s1,
            r2 * c1,
            r3 * c1, //
            r * c1,
            r2 * s1,
            r3 * s1, //
            0.0,
            z2,
            z3,
        )
    }

    /// Tip acceleration p̈ = J q̈ + J̇ q̇, inches/s². Real-time safe.
    pub fn tip_acceleration(&self, q: &Joints, qd: &Joints, qdd: &Joints) -> Cartesian {
        let l = self.link_in;
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (s3, c3) = q[2].sin_cos();
        let r = l * (s2 + c3);
        let rd = l * (c2 * qd[1] - s3 * qd[2]);
        let rdd = l * (-s2 * qd[1].powi(2) + c2 * qdd[1] - c3 * qd[2].powi(2) - s3 * qdd[2]);
        let zdd = l * (-c2 * qd[1].powi(2) - s2 * qdd[1] + s3 * qd[2].powi(2) - c3 * qdd[2]);
        let (w, a) = (qd[0], qdd[0]);
        Cartesian::new(
            rdd * c1 - 2.0 * rd * s1 * w - r * c1 * w * w - r * s1 * a,
            rdd * s1 + 2.0 * rd * c1 * w - r * s1 * w * w + r * c1 * a,
            zdd,
        )
    }

    /// Joint velocity and acceleration that realise a tip velocity and acceleration at `q`:
    /// q̇ = J⁻¹ ṗ, q̈ = J⁻¹ (p̈ − J̇ q̇). Real-time safe.
    pub fn joint_rates(
        &self,
        q: &Joints,
        pd: &Cartesian,
        pdd: &Cartesian,
    ) -> Result<(Joints, Joints), IkError> {
        let j = self.jacobian(q);
        // det J = −R L² cos(θ2 − θ3); scale-free test against L³.
        if j.determinant().abs() < 1e-9 * self.link_in.powi(3) {
            return Err(IkError::Singular);
        }
        let lu = j.lu();
        let qd = lu.solve(pd).ok_or(IkError::Singular)?;
        let bias = self.tip_acceleration(q, &qd, &Joints::zeros());
        let qdd = lu.solve(&(pdd - bias)).ok_or(IkError::Singular)?;
        Ok((qd, qdd))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_check_point() {
        let k = Kinematics::default();
        let q = k.ik(&Cartesian::new(13.5, 0.0, 8.0)).unwrap();
        // Independent values (platform-facts.md), not this code's output.
        assert!((q[0] - 0.0).abs() < 1e-12);
        assert!((q[1] - 0.367124246170104).abs() < 1e-12);
        assert!((q[2] - 0.1337619330526).abs() < 1e-12);
        let p = k.fk(&q);
        assert!((p - Cartesian::new(13.5, 0.0, 8.0)).norm() < 1e-12);
    }

    #[test]
    fn fk_of_ik_is_identity_on_a_grid() {
        let k = Kinematics::default();
        let mut n = 0;
        for ix in -10..=10 {
            for iy in -10..=10 {
                for iz in -10..=10 {
                    let p = Cartesian::new(ix as f64 * 1.9, iy as f64 * 1.9, iz as f64 * 1.9);
                    if p.norm() > 19.99 || p.norm() < 0.5 {
                        continue;
                    }
                    let back = k.fk(&k.ik(&p).unwrap());
                    assert!((back - p).norm() < 1e-9, "{p:?} -> {back:?}");
                    n += 1;
                }
            }
        }
        assert!(n > 4000, "{n} points");
    }

    #[test]
    fn hanging_pose_points_straight_down() {
        let k = Kinematics::default();
        let p = k.fk(&Joints::new(0.3, std::f64::consts::PI, FRAC_PI_2));
        assert!((p - Cartesian::new(0.0, 0.0, -20.0)).norm() < 1e-12);
    }

    #[test]
    fn unreachable_and_bad_targets_are_errors() {
        let k = Kinematics::default();
        assert!(matches!(
            k.ik(&Cartesian::new(25.0, 0.0, 0.0)),
            Err(IkError::OutOfReach { .. })
        ));
        assert!(matches!(
            k.ik(&Cartesian::new(f64::NAN, 0.0, 0.0)),
            Err(IkError::NonFinite { .. })
        ));
        assert!(matches!(
            k.ik(&Cartesian::new(0.0, 0.0, 0.0)),
            Err(IkError::AtShoulder)
        ));
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let k = Kinematics::default();
        let q = Joints::new(0.4, 0.7, -0.3);
        let j = k.jacobian(&q);
        let h = 1e-6;
        for c in 0..3 {
            let mut dq = Joints::zeros();
            dq[c] = h;
            let col = (k.fk(&(q + dq)) - k.fk(&(q - dq))) / (2.0 * h);
            assert!((col - j.column(c)).norm() < 1e-6, "column {c}");
        }
    }

    #[test]
    fn joint_rates_invert_the_forward_map() {
        let k = Kinematics::default();
        let q = Joints::new(0.2, 0.5, 0.1);
        let qd = Joints::new(0.3, -0.7, 1.1);
        let qdd = Joints::new(-2.0, 0.5, 3.0);
        let pd = k.jacobian(&q) * qd;
        let pdd = k.tip_acceleration(&q, &qd, &qdd);
        let (qd2, qdd2) = k.joint_rates(&q, &pd, &pdd).unwrap();
        assert!((qd2 - qd).norm() < 1e-10);
        assert!((qdd2 - qdd).norm() < 1e-9);
    }

    #[test]
    fn tip_acceleration_matches_second_difference_along_a_path() {
        let k = Kinematics::default();
        let path = |t: f64| Joints::new(0.3 * t, 0.5 + 0.2 * t * t, 0.1 - 0.4 * t);
        let (t, h) = (0.7, 1e-4);
        let num = (k.fk(&path(t + h)) - 2.0 * k.fk(&path(t)) + k.fk(&path(t - h))) / (h * h);
        let ana = k.tip_acceleration(
            &path(t),
            &Joints::new(0.3, 0.4 * t, -0.4),
            &Joints::new(0.0, 0.4, 0.0),
        );
        assert!((num - ana).norm() < 1e-4, "{num:?} vs {ana:?}");
    }

    #[test]
    fn stretched_arm_is_singular() {
        let k = Kinematics::default();
        let q = Joints::new(0.0, FRAC_PI_2, 0.0); // both links horizontal
        let r = k.joint_rates(&q, &Cartesian::new(1.0, 0.0, 0.0), &Cartesian::zeros());
        assert_eq!(r, Err(IkError::Singular));
    }
}
