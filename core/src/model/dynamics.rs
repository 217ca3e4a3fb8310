//! Rigid-body dynamics in motor angles (report §1.3), with DESIGN.md's joint 1.
//!
//! Joints 2, 3: D(θ) θ̈ + C(θ, θ̇) θ̇ + G(θ) + friction(θ̇) = τ, with
//! D = [[p1, −p3 s], [−p3 s, p2]], s = sin(θ3 − θ2),
//! C θ̇ = [−p3 c θ̇3², p3 c θ̇2²], c = cos(θ3 − θ2),
//! G = [−p4 g sin θ2, −p5 g cos θ3] = ∂V/∂θ with V = p4 g cos θ2 − p5 g sin θ3.
//! Joint 1 (base yaw) is a decoupled inertia J1 with the same friction model.

use crate::Joints;
use armd_config::ModelConfig;
use nalgebra::{Matrix2, Vector2};

/// Dynamic parameters of the arm (SI units). Every method is real-time safe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmModel {
    /// p1..p5 of joints 2, 3 (module docs): p1, p2, p3 kg·m², p4, p5 kg·m.
    pub p: [f64; 5],
    /// Gravity, m/s².
    pub g: f64,
    /// Base inertia J1, kg·m².
    pub j1: f64,
    /// Viscous friction per joint, N·m·s/rad.
    pub viscous: Joints,
    /// Coulomb friction per joint, N·m.
    pub coulomb: Joints,
}

/// Speed over which Coulomb friction rises to its full value, rad/s. A smooth sign keeps the
/// fixed-step integrator from chattering around zero speed.
const COULOMB_SMOOTHING_RAD_S: f64 = 1e-3;

/// The sign of a speed as Coulomb friction sees it: tanh(ω / 1 mrad/s).
pub(crate) fn smooth_sign(w: f64) -> f64 {
    (w / COULOMB_SMOOTHING_RAD_S).tanh()
}

impl Default for ArmModel {
    fn default() -> Self {
        Self::from_config(&ModelConfig::default())
    }
}

impl ArmModel {
    /// The dynamics of a `[model]` section; its link length is for
    /// [`Kinematics`](super::Kinematics).
    pub fn from_config(c: &ModelConfig) -> Self {
        Self {
            p: c.p,
            g: c.g,
            j1: c.j1_kg_m2,
            viscous: Joints::from(c.viscous_friction),
            coulomb: Joints::from(c.coulomb_friction_nm),
        }
    }

    /// A copy with friction switched off (for energy checks).
    pub fn frictionless(mut self) -> Self {
        self.viscous = Joints::zeros();
        self.coulomb = Joints::zeros();
        self
    }

    /// Inertia matrix D of joints 2, 3.
    pub fn mass(&self, q: &Joints) -> Matrix2<f64> {
        Trig::of(q).mass(&self.p)
    }

    /// Coriolis and centrifugal torques C(θ, θ̇) θ̇ of joints 2, 3.
    pub fn coriolis(&self, q: &Joints, qd: &Joints) -> Vector2<f64> {
        Trig::of(q).coriolis(&self.p, qd)
    }

    /// Gravity torques G(θ) of joints 2, 3.
    pub fn gravity(&self, q: &Joints) -> Vector2<f64> {
        Trig::of(q).gravity(&self.p, self.g)
    }

    /// Friction torque of every joint at speed `qd` (opposes motion when subtracted from τ).
    pub fn friction(&self, qd: &Joints) -> Joints {
        let viscous = self.viscous.component_mul(qd);
        if self.coulomb == Joints::zeros() {
            // The common case: skip three tanh per call of the integrator's inner loop.
            return viscous;
        }
        viscous + self.coulomb.component_mul(&qd.map(smooth_sign))
    }

    /// Forward dynamics: θ̈ for torque τ at state (θ, θ̇).
    pub fn forward(&self, q: &Joints, qd: &Joints, tau: &Joints) -> Joints {
        let trig = Trig::of(q);
        let f = self.friction(qd);
        let rhs = Vector2::new(tau[1] - f[1], tau[2] - f[2])
            - trig.coriolis(&self.p, qd)
            - trig.gravity(&self.p, self.g);
        // Closed-form 2×2 solve; det = p1 p2 − p3² sin² > 0 because the config demands
        // p1 p2 > p3².
        let [p1, p2, p3, ..] = self.p;
        let off = -p3 * trig.s32;
        let det = p1 * p2 - off * off;
        Joints::new(
            (tau[0] - f[0]) / self.j1,
            (p2 * rhs[0] - off * rhs[1]) / det,
            (p1 * rhs[1] - off * rhs[0]) / det,
        )
    }

    /// Inverse dynamics: τ that produces θ̈ at state (θ, θ̇), friction included.
    pub fn inverse(&self, q: &Joints, qd: &Joints, qdd: &Joints) -> Joints {
        let trig = Trig::of(q);
        let f = self.friction(qd);
        let t = trig.mass(&self.p) * Vector2::new(qdd[1], qdd[2])
            + trig.coriolis(&self.p, qd)
            + trig.gravity(&self.p, self.g);
        Joints::new(self.j1 * qdd[0] + f[0], t[0] + f[1], t[1] + f[2])
    }

    /// Gravity torque of all three joints (zero on the base).
    pub fn gravity3(&self, q: &Joints) -> Joints {
        let g = self.gravity(q);
        Joints::new(0.0, g[0], g[1])
    }

    /// Potential energy V = p4 g cos θ2 − p5 g sin θ3, J.
    pub fn potential_energy(&self, q: &Joints) -> f64 {
        self.p[3] * self.g * q[1].cos() - self.p[4] * self.g * q[2].sin()
    }

    /// Kinetic energy ½ θ̇ᵀ D θ̇ plus ½ J1 θ̇1², J.
    pub fn kinetic_energy(&self, q: &Joints, qd: &Joints) -> f64 {
        let w = Vector2::new(qd[1], qd[2]);
        0.5 * w.dot(&(self.mass(q) * w)) + 0.5 * self.j1 * qd[0] * qd[0]
    }

    /// Total mechanical energy, J.
    pub fn energy(&self, q: &Joints, qd: &Joints) -> f64 {
        self.kinetic_energy(q, qd) + self.potential_energy(q)
    }
}

/// The trigonometry of one pose, computed once per evaluation: two `sin_cos` calls give
/// every term (the difference angle by the addition formulas).
struct Trig {
    s2: f64,
    c3: f64,
    /// sin(θ3 − θ2), cos(θ3 − θ2).
    s32: f64,
    c32: f64,
}

impl Trig {
    fn of(q: &Joints) -> Self {
        let (s2, c2) = q[1].sin_cos();
        let (s3, c3) = q[2].sin_cos();
        Self {
            s2,
            c3,
            s32: s3 * c2 - c3 * s2,
            c32: c3 * c2 + s3 * s2,
        }
    }

    fn mass(&self, p: &[f64; 5]) -> Matrix2<f64> {
        let off = -p[2] * self.s32;
        Matrix2::new(p[0], off, off, p[1])
    }

    fn coriolis(&self, p: &[f64; 5], qd: &Joints) -> Vector2<f64> {
        let p3c = p[2] * self.c32;
        Vector2::new(-p3c * qd[2] * qd[2], p3c * qd[1] * qd[1])
    }

    fn gravity(&self, p: &[f64; 5], g: f64) -> Vector2<f64> {
        Vector2::new(-p[3] * g * self.s2, -p[4] * g * self.c3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn gravity_is_the_gradient_of_the_potential() {
        let m = ArmModel::default();
        let h = 1e-6;
        for &(a, b) in &[(0.3, -0.2), (PI, FRAC_PI_2), (2.0, 1.0), (-1.0, 0.5)] {
            let q = Joints::new(0.0, a, b);
            let d2 = (m.potential_energy(&(q + Joints::new(0.0, h, 0.0)))
                - m.potential_energy(&(q - Joints::new(0.0, h, 0.0))))
                / (2.0 * h);
            let d3 = (m.potential_energy(&(q + Joints::new(0.0, 0.0, h)))
                - m.potential_energy(&(q - Joints::new(0.0, 0.0, h))))
                / (2.0 * h);
            let g = m.gravity(&q);
            assert!((g[0] - d2).abs() < 1e-8 && (g[1] - d3).abs() < 1e-8);
        }
    }

    #[test]
    fn matches_the_reports_fcn() {
        // The report's MATLAB `fcn`, transcribed with its explicit inv(D) form.
        let (q2, w2, q3, w3, t2, t3): (f64, f64, f64, f64, f64, f64) =
            (0.7, -1.2, 0.4, 2.5, 0.3, -0.1);
        let (p1, p2, p3, p4, p5, g) = (0.0300, 0.0128, 0.0076, 0.0753, 0.0298, 9.81);
        let s = (q3 - q2).sin();
        let c = (q3 - q2).cos();
        let det = p1 * p2 - p3 * p3 * s * s;
        let inv = [[p2 / det, p3 * s / det], [p3 * s / det, p1 / det]];
        let rhs = [
            t2 - (-p3 * c * w3 * w3) + p4 * g * q2.sin() - 0.04 * w2,
            t3 - (p3 * c * w2 * w2) + p5 * g * q3.cos() - 0.037 * w3,
        ];
        let a2 = inv[0][0] * rhs[0] + inv[0][1] * rhs[1];
        let a3 = inv[1][0] * rhs[0] + inv[1][1] * rhs[1];
        let m = ArmModel::default();
        let out = m.forward(
            &Joints::new(0.0, q2, q3),
            &Joints::new(0.0, w2, w3),
            &Joints::new(0.0, t2, t3),
        );
        assert!((out[1] - a2).abs() < 1e-10 && (out[2] - a3).abs() < 1e-10);
    }

    #[test]
    fn inverse_undoes_forward() {
        let m = ArmModel::default();
        let q = Joints::new(0.1, 1.0, -0.4);
        let qd = Joints::new(0.5, -0.3, 0.8);
        let tau = Joints::new(0.2, 1.5, -0.7);
        let back = m.inverse(&q, &qd, &m.forward(&q, &qd, &tau));
        assert!((back - tau).norm() < 1e-12);
    }

    #[test]
    fn hanging_pose_is_an_equilibrium() {
        let m = ArmModel::default();
        let a = m.forward(
            &Joints::new(0.0, PI, FRAC_PI_2),
            &Joints::zeros(),
            &Joints::zeros(),
        );
        assert!(a.norm() < 1e-14);
    }

    #[test]
    fn the_shipped_speed_limits_are_the_torque_limits_bang_bang_peak_over_the_largest_step() {
        // docs/daemon.md, "Speed limits": from rest, at the torque limit, the fastest motion
        // over a step of size s peaks at √(a·s) (accelerate half way, brake half way), with
        // a the largest |θ̈| any pose and torque within the limits give (gravity included).
        // The defaults are that, rounded up to the next whole rad/s.
        let cfg = armd_config::Config::default();
        let m = ArmModel::from_config(&cfg.model);
        let tau_max = cfg.controller.tau_max_nm;
        let mut a_max = [0.0f64; 3];
        let n = 120;
        for i in 0..=n {
            for k in 0..=n {
                let q2 = cfg.limits.q_min_rad[1]
                    + (cfg.limits.q_max_rad[1] - cfg.limits.q_min_rad[1]) * i as f64 / n as f64;
                let q3 = cfg.limits.q_min_rad[2]
                    + (cfg.limits.q_max_rad[2] - cfg.limits.q_min_rad[2]) * k as f64 / n as f64;
                let q = Joints::new(0.0, q2, q3);
                for signs in 0..8 {
                    let sign = |b: u32| if signs & (1 << b) != 0 { 1.0 } else { -1.0 };
                    let tau = Joints::new(
                        sign(0) * tau_max[0],
                        sign(1) * tau_max[1],
                        sign(2) * tau_max[2],
                    );
                    let a = m.forward(&q, &Joints::zeros(), &tau);
                    for (best, a) in a_max.iter_mut().zip(a.iter()) {
                        *best = best.max(a.abs());
                    }
                }
            }
        }
        for (j, (a, limit)) in a_max.iter().zip(cfg.limits.qd_max_rad_s).enumerate() {
            let peak = (a * cfg.daemon.max_step_rad).sqrt();
            assert_eq!(
                limit,
                peak.ceil(),
                "joint {}: a_max {a} rad/s², peak {peak} rad/s",
                j + 1
            );
        }
    }

    /// The acceleration each joint may be asked for at once, everywhere within the soft
    /// limits, leaving half the torque limit to feedback, friction and Coriolis terms: the
    /// largest box |θ̈i| ≤ ai such that |τ| = |D(θ)θ̈ + G(θ)| ≤ τmax/2 for every pose and
    /// every corner of the box, the box's shape that of each joint alone (J1, and D's
    /// diagonal against the gravity it must also hold), scaled down until the coupled joints
    /// fit together.
    fn planning_accelerations(cfg: &armd_config::Config) -> Joints {
        let m = ArmModel::from_config(&cfg.model);
        let budget = Joints::from(cfg.controller.tau_max_nm) * 0.5;
        let l = &cfg.limits;
        let n = 120;
        let poses = (0..=n).flat_map(move |i| {
            (0..=n).map(move |k| {
                let f = |j: usize, s: usize| {
                    l.q_min_rad[j] + (l.q_max_rad[j] - l.q_min_rad[j]) * s as f64 / n as f64
                };
                Joints::new(0.0, f(1, i), f(2, k))
            })
        });
        let poses: Vec<Joints> = poses.collect();
        let mut alone = Joints::new(budget[0] / m.j1, f64::MAX, f64::MAX);
        for q in &poses {
            let (d, g) = (m.mass(q), m.gravity(q));
            for j in 0..2 {
                alone[j + 1] = alone[j + 1].min((budget[j + 1] - g[j].abs()) / d[(j, j)]);
            }
        }
        let fits = |a: &Joints| {
            poses.iter().all(|q| {
                (0..4).all(|signs| {
                    let sign = |b: u32| if signs & (1 << b) != 0 { 1.0 } else { -1.0 };
                    let qdd = Joints::new(a[0], sign(0) * a[1], sign(1) * a[2]);
                    let tau = m.inverse(q, &Joints::zeros(), &qdd) - m.friction(&Joints::zeros());
                    (0..3).all(|i| tau[i].abs() <= budget[i] + 1e-12)
                })
            })
        };
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if fits(&(alone * mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        alone * lo
    }

    #[test]
    fn the_shipped_acceleration_and_jerk_limits_are_half_the_torque_at_the_worst_pose() {
        // docs/daemon.md, "Motion limits": the box of accelerations the three joints can
        // be asked for at once, everywhere within the soft limits, on half the torque
        // limit, rounded down; jerk reaches each in 50 ms.
        let cfg = armd_config::Config::default();
        let a = planning_accelerations(&cfg);
        for j in 0..3 {
            assert_eq!(
                cfg.limits.qdd_max_rad_s2[j],
                a[j].floor(),
                "joint {}: {a:?}",
                j + 1
            );
            assert_eq!(
                cfg.limits.qddd_max_rad_s3[j],
                cfg.limits.qdd_max_rad_s2[j] / 0.05
            );
        }
    }
}
