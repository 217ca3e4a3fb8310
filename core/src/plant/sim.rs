//! The simulated plant: the arm's dynamics integrated with fixed-step RK4.
//!
//! The arm integrated is `[plant.truth]` where the configuration has one (the arm as it
//! really is), else the controller's own `[model]`. The commanded torque is rounded to the
//! actuators' resolution (`plant.torque_quantum_nm`), reaches the arm
//! `plant.actuation_delay_periods` periods late, and is held over each control period (a
//! zero-order hold, as an amplifier does) while friction and gravity act continuously
//! inside the integrator. The sensors add seeded noise and encoder quantisation.
//! Accuracy (measured by `rk4_accuracy_at_default_substeps`): with the default 2 substeps
//! per 1 ms period, a freely swinging arm stays within 1e-10 rad of a 100-substep reference
//! over 2 s (measured: ~4e-13 rad; 1 substep gives ~6e-12). RK4's global error shrinks as
//! h⁴; the closed loop's fastest mode (Kp = 60 on p2 ≈ 68 rad/s) has h·ω ≈ 0.03.

use super::{Plant, PlantError, SensorReading};
use crate::model::ArmModel;
use crate::Joints;
use armd_config::PlantConfig;
use std::f64::consts::TAU;

/// The longest actuation delay, periods: the largest delay line.
const MAX_DELAY: usize = PlantConfig::MAX_ACTUATION_DELAY_PERIODS as usize;

/// Integrated arm dynamics with optional torque quantisation, actuation delay, encoder
/// quantisation and sensor noise.
#[derive(Debug, Clone)]
pub struct SimPlant {
    /// The arm integrated: the truth, not necessarily the controller's model.
    model: ArmModel,
    q: Joints,
    qd: Joints,
    /// The torque applied over the current period.
    tau: Joints,
    /// The last torque commanded (quantised, zero when disabled), held through `elapse`.
    commanded: Joints,
    torque_quantum: Joints,
    /// Commanded torques on their way to the arm: a ring of one entry per period of delay
    /// (at most `MAX_DELAY`), allocated once here, never resized, so the real-time path
    /// allocates nothing; `head` is the oldest, due this period.
    pending: Box<[Joints]>,
    head: usize,
    period_s: f64,
    substeps: u32,
    counts_per_rev: u32,
    noise_rad: f64,
    rng: fastrand::Rng,
}

impl SimPlant {
    /// A plant at rest at `q0`. `model` is the controller's arm (`[model]`); when `cfg` has
    /// a `[plant.truth]`, each dynamic parameter it gives replaces the model's, and that
    /// arm is the one integrated. No torque reaches the arm in its first
    /// `cfg.actuation_delay_periods` periods.
    pub fn new(model: ArmModel, cfg: &PlantConfig, period_s: f64, q0: Joints) -> Self {
        let model = match &cfg.truth {
            Some(t) => ArmModel {
                p: t.p.unwrap_or(model.p),
                g: t.g.unwrap_or(model.g),
                j1: t.j1_kg_m2.unwrap_or(model.j1),
                viscous: t.viscous_friction.map_or(model.viscous, Joints::from),
                coulomb: t.coulomb_friction_nm.map_or(model.coulomb, Joints::from),
            },
            None => model,
        };
        Self {
            model,
            q: q0,
            qd: Joints::zeros(),
            tau: Joints::zeros(),
            commanded: Joints::zeros(),
            torque_quantum: Joints::from(cfg.torque_quantum_nm),
            // Validation bounds the delay; clamp anyway for a hand-made config.
            pending: vec![Joints::zeros(); (cfg.actuation_delay_periods as usize).min(MAX_DELAY)]
                .into_boxed_slice(),
            head: 0,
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

    /// The arm this plant integrates (the truth, or the model when there is none).
    pub fn truth(&self) -> &ArmModel {
        &self.model
    }

    /// The torque applied over the last period advanced, N·m (after quantisation and
    /// delay).
    pub fn applied_torque(&self) -> Joints {
        self.tau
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

    /// `tau` rounded to the actuators' resolution, halves away from zero (as the serial
    /// link's DAC counts are); joints with a zero quantum pass exactly.
    fn quantise(&self, tau: &Joints) -> Joints {
        Joints::from_fn(|i, _| {
            let step = self.torque_quantum[i];
            if step > 0.0 {
                (tau[i] / step).round() * step
            } else {
                tau[i]
            }
        })
    }

    /// Commands `tau` for the coming period: with a delay of N periods (N = the ring's
    /// length) it is applied N periods from now, and the torque commanded N periods ago
    /// is applied now.
    fn command(&mut self, tau: Joints) {
        self.commanded = tau;
        if self.pending.is_empty() {
            self.tau = tau;
        } else {
            self.tau = std::mem::replace(&mut self.pending[self.head], tau);
            self.head = (self.head + 1) % self.pending.len();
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

    /// Commands `tau_nm` (zero unless `enable`; the zero travels through the delay like
    /// any command), quantised, and advances the simulation by one period with the torque
    /// due now.
    fn write(&mut self, tau_nm: &Joints, enable: bool) -> Result<(), PlantError> {
        let tau = if enable {
            self.quantise(tau_nm)
        } else {
            Joints::zeros()
        };
        self.command(tau);
        self.advance();
        Ok(())
    }

    /// Each missed period commands the last torque again (the amplifier holds it).
    fn elapse(&mut self, periods: u64) {
        for _ in 0..periods {
            self.command(self.commanded);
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

    /// RK4 of `m.forward` with the torque held, written out here: `periods` periods of
    /// `substeps` steps of 1 ms / `substeps`, from (q, qd).
    fn reference(m: &ArmModel, q: Joints, qd: Joints, tau: Joints, periods: usize) -> Joints {
        let (mut q, mut w) = (q, qd);
        let h = 0.001 / 2.0;
        for _ in 0..periods * 2 {
            let k1 = m.forward(&q, &w, &tau);
            let w2 = w + k1 * (h / 2.0);
            let k2 = m.forward(&(q + w * (h / 2.0)), &w2, &tau);
            let w3 = w + k2 * (h / 2.0);
            let k3 = m.forward(&(q + w2 * (h / 2.0)), &w3, &tau);
            let w4 = w + k3 * h;
            let k4 = m.forward(&(q + w3 * h), &w4, &tau);
            q += (w + w2 * 2.0 + w3 * 2.0 + w4) * (h / 6.0);
            w += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        q
    }

    /// Each p 10 % off the model's, in both directions.
    const TRUTH_P_RATIO: [f64; 5] = [1.1, 0.9, 1.1, 1.1, 0.9];

    fn truth_p() -> [f64; 5] {
        let p = ArmModel::default().p;
        std::array::from_fn(|i| p[i] * TRUTH_P_RATIO[i])
    }

    #[test]
    fn without_a_truth_the_plant_integrates_the_model_bit_for_bit() {
        let q0 = Joints::new(0.0, FRAC_PI_2, 0.0);
        let tau = Joints::new(0.1, 0.2, -0.1);
        let m = ArmModel::default();
        let mut p = plant(m, 2, q0);
        for _ in 0..500 {
            p.write(&tau, true).unwrap();
        }
        assert_eq!(p.truth(), &m);
        assert_eq!(p.q(), reference(&m, q0, Joints::zeros(), tau, 500));
        // A truth that repeats every value of the model is the same arm, bit for bit.
        let c = armd_config::ModelConfig::default();
        let cfg = PlantConfig {
            truth: Some(armd_config::TruthConfig {
                g: Some(c.g),
                p: Some(c.p),
                j1_kg_m2: Some(c.j1_kg_m2),
                viscous_friction: Some(c.viscous_friction),
                coulomb_friction_nm: Some(c.coulomb_friction_nm),
            }),
            ..PlantConfig::default()
        };
        let mut same = SimPlant::new(m, &cfg, 0.001, q0);
        for _ in 0..500 {
            same.write(&tau, true).unwrap();
        }
        assert_eq!((same.q(), same.qd()), (p.q(), p.qd()));
    }

    #[test]
    fn free_motion_follows_the_truth_not_the_model() {
        // Released from horizontal with zero torque; the truth's p are the model's ± 10 %.
        let q0 = Joints::new(0.0, FRAC_PI_2, 0.0);
        let model = ArmModel::default();
        let cfg = PlantConfig {
            truth: Some(armd_config::TruthConfig {
                p: Some(truth_p()),
                ..Default::default()
            }),
            ..PlantConfig::default()
        };
        let mut p = SimPlant::new(model, &cfg, 0.001, q0);
        let truth = ArmModel {
            p: truth_p(),
            ..model
        };
        assert_eq!(p.truth(), &truth);
        for _ in 0..1000 {
            p.write(&Joints::zeros(), true).unwrap();
        }
        let want = reference(&truth, q0, Joints::zeros(), Joints::zeros(), 1000);
        let as_model = reference(&model, q0, Joints::zeros(), Joints::zeros(), 1000);
        assert!((p.q() - want).amax() < 1e-9, "{:e}", (p.q() - want).amax());
        // The model's arm would be elsewhere after 1 s.
        let off = (p.q() - as_model).amax();
        assert!(off > 0.01, "truth and model differ by only {off:e} rad");
    }

    #[test]
    fn a_delayed_torque_step_arrives_exactly_n_periods_later() {
        const N: usize = 7;
        let q0 = Joints::new(0.0, PI, FRAC_PI_2);
        let step = Joints::new(0.5, 0.3, -0.2);
        let delayed_cfg = PlantConfig {
            actuation_delay_periods: N as u32,
            ..PlantConfig::default()
        };
        let mut delayed = SimPlant::new(ArmModel::default(), &delayed_cfg, 0.001, q0);
        // The undelayed plant is given the step N periods later by hand.
        let mut shifted = plant(ArmModel::default(), 2, q0);
        for k in 0..300 {
            let cmd = if k >= 10 { step } else { Joints::zeros() };
            let late = if k >= 10 + N { step } else { Joints::zeros() };
            delayed.write(&cmd, true).unwrap();
            shifted.write(&late, true).unwrap();
            assert_eq!(
                (delayed.q(), delayed.qd()),
                (shifted.q(), shifted.qd()),
                "{k}"
            );
            // The base (a free inertia at rest) moves in the period the step arrives.
            let moved = delayed.qd()[0] != 0.0;
            assert_eq!(
                moved,
                k >= 10 + N,
                "period {k}: base speed {}",
                delayed.qd()[0]
            );
            let applied = if k >= 10 + N { step } else { Joints::zeros() };
            assert_eq!(delayed.applied_torque(), applied, "{k}");
        }
        // Missed periods command the held torque again: a disabled write's zero, then
        // N missed periods, and the zero has arrived.
        delayed.write(&step, false).unwrap();
        assert_eq!(delayed.applied_torque(), step);
        delayed.elapse(N as u64 - 1);
        assert_eq!(delayed.applied_torque(), step);
        delayed.elapse(1);
        assert_eq!(delayed.applied_torque(), Joints::zeros());
    }

    #[test]
    fn torques_round_to_the_quantum() {
        // The serial link's DAC step; each torque lies between two steps.
        let quantum = 0.0002;
        let cfg = PlantConfig {
            torque_quantum_nm: [quantum; 3],
            ..PlantConfig::default()
        };
        let q0 = Joints::new(0.0, FRAC_PI_2, 0.0);
        let mut p = SimPlant::new(ArmModel::default(), &cfg, 0.001, q0);
        let mut exact = plant(ArmModel::default(), 2, q0);
        let mut by_hand = plant(ArmModel::default(), 2, q0);
        // 0.65, −1.55 and 1.45 steps: nearest 1, −2 and 1.
        let tau = Joints::new(0.00013, -0.00031, 0.00029);
        let rounded = Joints::new(quantum, -2.0 * quantum, quantum);
        for _ in 0..200 {
            p.write(&tau, true).unwrap();
            exact.write(&tau, true).unwrap();
            by_hand.write(&rounded, true).unwrap();
        }
        assert_eq!(p.applied_torque(), rounded);
        assert_eq!((p.q(), p.qd()), (by_hand.q(), by_hand.qd()));
        assert_ne!(p.q(), exact.q());
        // Halves round away from zero, as the serial link's DAC counts do.
        let cfg4 = PlantConfig {
            torque_quantum_nm: [0.25, 0.25, 0.0],
            ..PlantConfig::default()
        };
        let p4 = SimPlant::new(ArmModel::default(), &cfg4, 0.001, q0);
        assert_eq!(
            p4.quantise(&Joints::new(0.125, -0.375, 0.3)),
            Joints::new(0.25, -0.5, 0.3)
        );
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
