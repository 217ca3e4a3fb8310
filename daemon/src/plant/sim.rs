//! The simulated plant: the model integrated with fixed-step RK4.
//!
//! The commanded torque is held over each control period (a zero-order hold, as an
//! amplifier does) while friction and gravity act continuously inside the integrator.
//! Accuracy (measured by `rk4_accuracy_at_default_substeps`): with the default 2 substeps
//! per 1 ms period, a freely swinging arm stays within 1e-10 rad of a 100-substep reference
//! over 2 s (measured: ~4e-13 rad; 1 substep gives ~6e-12). RK4's global error shrinks as
//! h⁴; the closed loop's fastest mode (Kp = 60 on p2 ≈ 68 rad/s) has h·ω ≈ 0.03.

use super::{Plant, PlantError, SensorReading};
use crate::model::ArmModel;
use crate::Joints;
use armd_config::PlantConfig;
use std::f64::consts::TAU;

/// Integrated arm dynamics with optional encoder quantisation and sensor noise.
#[derive(Debug, Clone)]
pub struct SimPlant {
    model: ArmModel,
    q: Joints,
    qd: Joints,
    tau: Joints,
    period_s: f64,
    substeps: u32,
    counts_per_rev: u32,
    noise_rad: f64,
    rng: fastrand::Rng,
}

impl SimPlant {
    /// A plant at rest at `q0`.
    pub fn new(model: ArmModel, cfg: &PlantConfig, period_s: f64, q0: Joints) -> Self {
        Self {
            model,
            q: q0,
            qd: Joints::zeros(),
            tau: Joints::zeros(),
            period_s,
            substeps: cfg.substeps,
            counts_per_rev: cfg.encoder_counts_per_rev,
            noise_rad: cfg.sensor_noise_rad,
            rng: fastrand::Rng::with_seed(cfg.noise_seed),
        }
    }

    /// True joint angles, rad (not what the sensors report).
    pub fn q(&self) -> Joints {
        self.q
    }

    /// True joint speeds, rad/s.
    pub fn qd(&self) -> Joints {
        self.qd
    }

    /// Puts the arm in a state, e.g. a released pose for a natural-response test.
    pub fn set_state(&mut self, q: Joints, qd: Joints) {
        self.q = q;
        self.qd = qd;
    }

    /// Advances one control period with the held torque. Real-time safe.
    pub fn advance(&mut self) {
        let h = self.period_s / f64::from(self.substeps);
        for _ in 0..self.substeps {
            self.rk4_step(h);
        }
    }

    fn rk4_step(&mut self, h: f64) {
        let m = &self.model;
        let tau = &self.tau;
        let (q, w) = (self.q, self.qd);
        let a1 = m.forward(&q, &w, tau);
        let (q2, w2) = (q + w * (h / 2.0), w + a1 * (h / 2.0));
        let a2 = m.forward(&q2, &w2, tau);
        let (q3, w3) = (q + w2 * (h / 2.0), w + a2 * (h / 2.0));
        let a3 = m.forward(&q3, &w3, tau);
        let (q4, w4) = (q + w3 * h, w + a3 * h);
        let a4 = m.forward(&q4, &w4, tau);
        self.q = q + (w + w2 * 2.0 + w3 * 2.0 + w4) * (h / 6.0);
        self.qd = w + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (h / 6.0);
    }

    fn measure(&mut self) -> Joints {
        let mut q = self.q;
        if self.noise_rad > 0.0 {
            for v in q.iter_mut() {
                *v += self.noise_rad * self.gaussian();
            }
        }
        if self.counts_per_rev > 0 {
            let step = TAU / f64::from(self.counts_per_rev);
            q = q.map(|v| (v / step).round() * step);
        }
        q
    }

    /// Standard normal sample (Box–Muller).
    fn gaussian(&mut self) -> f64 {
        let u1 = 1.0 - self.rng.f64(); // (0, 1]: ln stays finite
        let u2 = self.rng.f64();
        (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
    }
}

impl Plant for SimPlant {
    fn read(&mut self) -> Result<SensorReading, PlantError> {
        Ok(SensorReading {
            q: self.measure(),
            periods: None,
        })
    }

    /// Holds `tau_nm` (zero unless `enable`) and advances the simulation by one period.
    fn write(&mut self, tau_nm: &Joints, enable: bool) -> Result<(), PlantError> {
        self.tau = if enable { *tau_nm } else { Joints::zeros() };
        self.advance();
        Ok(())
    }

    fn elapse(&mut self, periods: u64) {
        for _ in 0..periods {
            self.advance();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn plant(model: ArmModel, substeps: u32, q0: Joints) -> SimPlant {
        let cfg = PlantConfig {
            substeps,
            ..PlantConfig::default()
        };
        SimPlant::new(model, &cfg, 0.001, q0)
    }

    #[test]
    fn hanging_arm_stays_put() {
        let mut p = plant(ArmModel::default(), 2, Joints::new(0.0, PI, FRAC_PI_2));
        for _ in 0..5000 {
            p.write(&Joints::zeros(), true).unwrap();
        }
        assert!((p.q() - Joints::new(0.0, PI, FRAC_PI_2)).norm() < 1e-12);
    }

    #[test]
    fn energy_is_conserved_without_friction_or_torque() {
        // Released from horizontal with some base spin; 10 s at the default step.
        let m = ArmModel::default().frictionless();
        let mut p = plant(m, 2, Joints::new(0.0, FRAC_PI_2, 0.0));
        p.set_state(Joints::new(0.0, FRAC_PI_2, 0.0), Joints::new(1.0, 0.0, 0.0));
        let e0 = m.energy(&p.q(), &p.qd());
        let mut worst = 0.0f64;
        for _ in 0..10_000 {
            p.write(&Joints::zeros(), true).unwrap();
            worst = worst.max((m.energy(&p.q(), &p.qd()) - e0).abs());
        }
        // The swing exchanges about 2 J between V and K; drift stays below 1e-9 J.
        assert!(worst < 1e-9, "energy drift {worst:e} J over 10 s");
    }

    #[test]
    fn friction_dissipates_energy() {
        let m = ArmModel::default();
        let mut p = plant(m, 2, Joints::new(0.0, FRAC_PI_2, 0.0));
        let mut e = m.energy(&p.q(), &p.qd());
        for _ in 0..50 {
            for _ in 0..100 {
                p.write(&Joints::zeros(), true).unwrap();
            }
            let e2 = m.energy(&p.q(), &p.qd());
            assert!(e2 <= e + 1e-12);
            e = e2;
        }
    }

    #[test]
    fn rk4_accuracy_at_default_substeps() {
        let q0 = Joints::new(0.0, FRAC_PI_2, 0.0);
        let default = PlantConfig::default().substeps;
        let mut a = plant(ArmModel::default(), default, q0);
        let mut b = plant(ArmModel::default(), 100, q0);
        let mut worst = 0.0f64;
        for _ in 0..2000 {
            a.write(&Joints::new(0.1, 0.2, -0.1), true).unwrap();
            b.write(&Joints::new(0.1, 0.2, -0.1), true).unwrap();
            worst = worst.max((a.q() - b.q()).amax());
        }
        assert!(worst < 1e-10, "{worst:e}");
    }

    #[test]
    fn a_disabled_write_applies_zero_torque() {
        let q0 = Joints::new(0.0, FRAC_PI_2, 0.0);
        let mut a = plant(ArmModel::default(), 2, q0);
        let mut b = plant(ArmModel::default(), 2, q0);
        for _ in 0..100 {
            a.write(&Joints::new(1.0, 1.0, 1.0), false).unwrap();
            b.write(&Joints::zeros(), true).unwrap();
        }
        assert_eq!(a.q(), b.q());
    }

    #[test]
    fn encoder_quantises_readings() {
        let cfg = PlantConfig {
            encoder_counts_per_rev: 4096,
            ..PlantConfig::default()
        };
        let mut p = SimPlant::new(
            ArmModel::default(),
            &cfg,
            0.001,
            Joints::new(0.1234, 1.0, 0.5),
        );
        let step = TAU / 4096.0;
        let q = p.read().unwrap().q;
        for v in q.iter() {
            assert!(((v / step) - (v / step).round()).abs() < 1e-9);
        }
        assert!((q[0] - 0.1234).abs() <= step / 2.0);
    }
}
