//! The dynamics written linear in the parameters: τ = Y(θ, θ̇, θ̈) π, with
//! π = (p1, p2, p3, p4, p5, J1, b1, b2, b3, c1, c2, c3) (viscous b, Coulomb c per joint).
//! Identification (least squares on logged motion) and the choice of an exciting
//! trajectory (the condition number of the stacked Y) both use this one copy; a test holds
//! it equal to [`ArmModel::inverse`].
//!
//! With s = sin(θ3 − θ2), c = cos(θ3 − θ2) and σ(ω) the smooth sign of the friction model:
//!
//! | τ | p1 | p2 | p3 | p4 | p5 | J1 | b_i | c_i |
//! |---|---|---|---|---|---|---|---|---|
//! | τ1 | | | | | | θ̈1 | θ̇1 | σ(θ̇1) |
//! | τ2 | θ̈2 | | −s θ̈3 − c θ̇3² | −g sin θ2 | | | θ̇2 | σ(θ̇2) |
//! | τ3 | | θ̈3 | −s θ̈2 + c θ̇2² | | −g cos θ3 | | θ̇3 | σ(θ̇3) |

use super::dynamics::smooth_sign;
use super::ArmModel;
use crate::Joints;
use nalgebra::{SMatrix, SVector};

/// Number of identifiable parameters.
pub const PARAMS: usize = 12;

/// The parameters' names, in the order of π.
pub const NAMES: [&str; PARAMS] = [
    "p1",
    "p2",
    "p3",
    "p4",
    "p5",
    "j1_kg_m2",
    "viscous_friction[0]",
    "viscous_friction[1]",
    "viscous_friction[2]",
    "coulomb_friction_nm[0]",
    "coulomb_friction_nm[1]",
    "coulomb_friction_nm[2]",
];

/// One sample's regressor: three joint torques by twelve parameters.
pub type Regressor = SMatrix<f64, 3, PARAMS>;
/// The parameter vector π.
pub type Params = SVector<f64, PARAMS>;

/// Y(θ, θ̇, θ̈) for gravity `g` (m/s²).
pub fn regressor(q: &Joints, qd: &Joints, qdd: &Joints, g: f64) -> Regressor {
    let (s, c) = (q[2] - q[1]).sin_cos();
    let mut y = Regressor::zeros();
    y[(0, 5)] = qdd[0];
    y[(1, 0)] = qdd[1];
    y[(1, 2)] = -s * qdd[2] - c * qd[2] * qd[2];
    y[(1, 3)] = -g * q[1].sin();
    y[(2, 1)] = qdd[2];
    y[(2, 2)] = -s * qdd[1] + c * qd[1] * qd[1];
    y[(2, 4)] = -g * q[2].cos();
    for j in 0..3 {
        y[(j, 6 + j)] = qd[j];
        y[(j, 9 + j)] = smooth_sign(qd[j]);
    }
    y
}

impl ArmModel {
    /// π of this model.
    pub fn params(&self) -> Params {
        let mut v = Params::zeros();
        v.fixed_rows_mut::<5>(0).copy_from_slice(&self.p);
        v[5] = self.j1;
        for j in 0..3 {
            v[6 + j] = self.viscous[j];
            v[9 + j] = self.coulomb[j];
        }
        v
    }

    /// This model with π replaced (gravity kept).
    pub fn with_params(&self, v: &Params) -> ArmModel {
        ArmModel {
            p: [v[0], v[1], v[2], v[3], v[4]],
            g: self.g,
            j1: v[5],
            viscous: Joints::new(v[6], v[7], v[8]),
            coulomb: Joints::new(v[9], v[10], v[11]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic spread of states (no RNG dependency): a low-discrepancy walk.
    fn states() -> impl Iterator<Item = (Joints, Joints, Joints)> {
        (0..500).map(|k| {
            let f = |a: f64, m: f64| ((k as f64 * a).fract() - 0.5) * m;
            (
                Joints::new(f(0.618, 6.0), f(0.414, 6.0), f(0.732, 6.0)),
                Joints::new(f(0.236, 8.0), f(0.302, 8.0), f(0.577, 8.0)),
                Joints::new(f(0.851, 40.0), f(0.123, 40.0), f(0.9, 40.0)),
            )
        })
    }

    #[test]
    fn the_regressor_times_the_parameters_is_the_inverse_dynamics() {
        let m = ArmModel {
            coulomb: Joints::new(0.03, 0.05, 0.04),
            ..ArmModel::default()
        };
        for (q, qd, qdd) in states() {
            let tau = regressor(&q, &qd, &qdd, m.g) * m.params();
            let want = m.inverse(&q, &qd, &qdd);
            assert!(
                (tau - want).amax() < 1e-12,
                "{tau} vs {want} at {q} {qd} {qdd}"
            );
        }
    }

    #[test]
    fn params_round_trip() {
        let m = ArmModel {
            coulomb: Joints::new(0.01, 0.02, 0.03),
            ..ArmModel::default()
        };
        assert_eq!(m.with_params(&m.params()), m);
        assert_eq!(NAMES.len(), PARAMS);
    }
}
