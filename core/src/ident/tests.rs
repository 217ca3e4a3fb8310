//! Identification on synthetic data generated from the model.

use super::estimate::{check_consistency, identify, Options};
use super::*;
use crate::model::regressor::Params;
use crate::model::ArmModel;

const DT: f64 = 0.001;

/// A known model with every parameter away from zero (Coulomb friction on).
fn truth() -> ArmModel {
    ArmModel {
        coulomb: Joints::new(0.02, 0.03, 0.025),
        ..ArmModel::default()
    }
}

/// A sum of sines per joint about the hanging pose: (frequency Hz, amplitude rad) pairs
/// with incommensurate frequencies, so that every column of the regressor varies on its own.
fn trajectory(t: f64) -> (Joints, Joints, Joints) {
    const TERMS: [[(f64, f64, f64); 3]; 3] = [
        [(0.23, 0.9, 0.0), (0.61, 0.4, 1.0), (1.37, 0.12, 2.0)],
        [(0.17, 0.7, 0.5), (0.53, 0.35, 2.5), (1.13, 0.1, 1.2)],
        [(0.29, 0.8, 1.7), (0.71, 0.3, 0.3), (1.51, 0.1, 2.2)],
    ];
    const CENTRE: [f64; 3] = [0.0, std::f64::consts::PI, std::f64::consts::FRAC_PI_2];
    let (mut q, mut qd, mut qdd) = (Joints::zeros(), Joints::zeros(), Joints::zeros());
    for j in 0..3 {
        q[j] = CENTRE[j];
        for &(f, a, phase) in &TERMS[j] {
            let w = 2.0 * std::f64::consts::PI * f;
            let (s, c) = (w * t + phase).sin_cos();
            q[j] += a * s;
            qd[j] += a * w * c;
            qdd[j] -= a * w * w * s;
        }
    }
    (q, qd, qdd)
}

/// Exact samples: the trajectory's own derivatives and τ from the inverse dynamics.
fn exact_samples(m: &ArmModel, seconds: f64) -> Vec<Sample> {
    (0..(seconds / DT) as usize)
        .map(|k| {
            let (q, qd, qdd) = trajectory(k as f64 * DT);
            Sample {
                q,
                qd,
                qdd,
                tau: m.inverse(&q, &qd, &qdd),
            }
        })
        .collect()
}

/// Standard normal numbers from a fixed seed (Box–Muller).
struct Noise(fastrand::Rng);

impl Noise {
    fn gauss(&mut self) -> f64 {
        let u = self.0.f64().max(1e-300);
        let v = self.0.f64();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// A log segment as the daemon records it: q measured at the row's time (plus noise), τ
/// the torque held over the following period (the inverse dynamics at its middle).
fn log_segment(m: &ArmModel, seconds: f64, q_noise: f64, tau_noise: f64) -> Segment {
    let mut noise = Noise(fastrand::Rng::with_seed(7));
    let mut seg = Segment::default();
    for k in 0..(seconds / DT) as usize {
        let t = k as f64 * DT;
        let (q, _, _) = trajectory(t);
        let (qm, qdm, qddm) = trajectory(t + 0.5 * DT);
        let tau = m.inverse(&qm, &qdm, &qddm);
        seg.t.push(t);
        seg.q
            .push([0, 1, 2].map(|j| q[j] + q_noise * noise.gauss()));
        seg.tau
            .push([0, 1, 2].map(|j| tau[j] + tau_noise * noise.gauss()));
    }
    seg
}

fn rel_err(got: &Params, want: &Params) -> Vec<f64> {
    (0..12)
        .map(|j| (got[j] - want[j]).abs() / want[j].abs().max(1e-12))
        .collect()
}

#[test]
fn exact_derivatives_give_the_true_parameters() {
    let m = truth();
    let samples = exact_samples(&m, 20.0);
    let id = identify(&samples, Some(&samples), &Options::default()).unwrap();
    let want = m.params();
    for j in 0..12 {
        assert!(
            (id.params[j] - want[j]).abs() < 1e-8,
            "{}: {} vs {}",
            crate::model::regressor::NAMES[j],
            id.params[j],
            want[j]
        );
    }
    assert!(id.zeroed.is_empty());
    assert!(
        id.fit_rms_nm.iter().all(|r| *r < 1e-9),
        "{:?}",
        id.fit_rms_nm
    );
    assert!(id.condition_number > 1.0 && id.condition_number < 1e3);
    let v = id.validation.unwrap();
    assert!(v.rms_pct.iter().all(|p| *p < 1e-6), "{v:?}");
}

#[test]
fn filtered_noise_free_logs_are_biased_within_the_stated_bounds() {
    let m = truth();
    let samples = prepare(&log_segment(&m, 30.0, 0.0, 0.0), 20.0).unwrap();
    assert_eq!(
        samples.len(),
        30_000 - 200,
        "100 samples trimmed at each end"
    );
    let id = identify(&samples, None, &Options::default()).unwrap();
    let err = rel_err(&id.params, &m.params());
    // Mass and gravity parameters within 0.5 %; friction within 5 % (viscous) and 10 %
    // (Coulomb): the filter rounds the Coulomb torque's step at each reversal, which the
    // sign of the filtered speed does not.
    assert!(err[..6].iter().all(|e| *e < 5e-3), "{err:?}");
    assert!(err[6..9].iter().all(|e| *e < 0.05), "{err:?}");
    assert!(err[9..].iter().all(|e| *e < 0.10), "{err:?}");
}

/// Encoder-like angle noise (σ = 1e-4 rad) and torque noise (σ = 0.02 N·m), one fixed
/// seed: the mass and gravity parameters within 1 %, viscous friction within 5 %,
/// Coulomb friction within 0.005 N·m (measured: 0.22 %, 2.3 %, 0.0013 N·m).
#[test]
fn noisy_logs_land_within_the_stated_bounds() {
    let m = truth();
    let samples = prepare(&log_segment(&m, 30.0, 1e-4, 0.02), 20.0).unwrap();
    let id = identify(&samples, None, &Options::default()).unwrap();
    let want = m.params();
    let err = rel_err(&id.params, &want);
    for j in 0..6 {
        assert!(err[j] < 0.01, "{j}: {err:?}");
    }
    for j in 6..9 {
        assert!(err[j] < 0.05, "{j}: {err:?}");
    }
    for j in 9..12 {
        assert!(
            (id.params[j] - want[j]).abs() < 0.005,
            "{j}: {}",
            id.params[j]
        );
    }
    // The filter passes about 30 Hz of the noise's 500 Hz: 0.02 × √(2·30/500) ≈ 0.007.
    assert!(
        id.fit_rms_nm.iter().all(|r| *r > 0.002 && *r < 0.02),
        "{:?}",
        id.fit_rms_nm
    );
    for j in 0..12 {
        assert!(id.std[j] > 0.0 && id.std[j] < 0.05 * want[j].abs().max(0.02));
    }
}

#[test]
fn a_joint_that_does_not_move_is_named() {
    let m = truth();
    let mut samples = exact_samples(&m, 5.0);
    for s in &mut samples {
        s.qd[0] = 0.0;
        s.qdd[0] = 0.0;
        s.tau = m.inverse(&s.q, &s.qd, &s.qdd);
    }
    let e = identify(&samples, None, &Options::default()).unwrap_err();
    let IdentError::NotExcited { params, .. } = &e else {
        panic!("{e}")
    };
    assert_eq!(
        params,
        &["j1_kg_m2", "viscous_friction[0]", "coulomb_friction_nm[0]"]
    );
    assert!(e.to_string().contains("j1_kg_m2"), "{e}");
}

#[test]
fn an_ill_conditioned_log_names_the_parameters_of_the_weakest_direction() {
    // Joint 1 turns one way at an almost constant speed: its viscous and Coulomb columns
    // are nearly proportional.
    let m = truth();
    let mut samples = exact_samples(&m, 5.0);
    for (k, s) in samples.iter_mut().enumerate() {
        let t = k as f64 * DT;
        let w = 2.0 * std::f64::consts::PI;
        s.q[0] = 1.0 * t + 1e-5 * (w * t).sin();
        s.qd[0] = 1.0 + 1e-5 * w * (w * t).cos();
        s.qdd[0] = -1e-5 * w * w * (w * t).sin();
        s.tau = m.inverse(&s.q, &s.qd, &s.qdd);
    }
    let e = identify(&samples, None, &Options::default()).unwrap_err();
    let msg = e.to_string();
    let IdentError::NotExcited { params, .. } = &e else {
        panic!("{e}")
    };
    assert!(
        params.contains(&"viscous_friction[0]") && params.contains(&"coulomb_friction_nm[0]"),
        "{msg}"
    );
    assert!(
        msg.contains("condition number") && msg.contains("1e4"),
        "{msg}"
    );
}

#[test]
fn too_few_samples_are_refused_with_the_minimum() {
    let samples = exact_samples(&truth(), 0.5);
    let e = identify(&samples, None, &Options::default()).unwrap_err();
    assert_eq!(
        e,
        IdentError::TooShort {
            usable: 500,
            min: MIN_SAMPLES
        }
    );
    assert!(e.to_string().contains("at least 1000"));
}

#[test]
fn inconsistent_estimates_are_named() {
    let mut m = truth();
    m.p[2] = 0.03; // p1·p2 = 3.84e-4 < p3² = 9e-4
    let e = identify(&exact_samples(&m, 5.0), None, &Options::default()).unwrap_err();
    assert!(e.to_string().contains("p1·p2"), "{e}");
    let mut m = truth();
    m.viscous[1] = -0.02;
    let e = identify(&exact_samples(&m, 5.0), None, &Options::default()).unwrap_err();
    assert!(e.to_string().contains("viscous_friction[1]"), "{e}");
    let mut m = truth();
    m.j1 = -0.01;
    let e = identify(&exact_samples(&m, 5.0), None, &Options::default()).unwrap_err();
    assert!(e.to_string().contains("j1_kg_m2"), "{e}");
    // Friction a little below zero, within 3σ: zero.
    let mut raw = truth().params();
    let mut std = Params::repeat(1e-3);
    raw[9] = -2e-3;
    std[10] = 0.0;
    let (p, zeroed) = check_consistency(&raw, &std).unwrap();
    assert_eq!((p[9], zeroed), (0.0, vec!["coulomb_friction_nm[0]"]));
    raw[9] = -4e-3;
    let e = check_consistency(&raw, &std).unwrap_err();
    assert!(e.to_string().contains("coulomb_friction_nm[0]"), "{e}");
}

fn header(names: &[&str]) -> Vec<String> {
    names.iter().map(|s| s.to_string()).collect()
}

#[test]
fn logs_without_a_needed_column_are_named() {
    let h = header(&["t", "q1", "q2", "q3", "tau1", "tau3"]);
    let e = extract("a.csv", &h, &[vec![0.0; 6]]).unwrap_err();
    assert_eq!(e.to_string(), "a.csv: the log has no column `tau2`");
}

#[test]
fn faulted_other_mode_and_off_grid_rows_are_skipped_and_split_segments() {
    let h = header(&[
        "t", "seq", "mode", "q1", "q2", "q3", "tau1", "tau2", "tau3", "faults", "flags",
    ]);
    let held = f64::from(armd_ipc_types::flag::CONTROL_HELD);
    let row = |k: usize, mode: f64, faults: f64, flags: f64| {
        vec![
            k as f64 * DT,
            k as f64,
            mode,
            0.1,
            0.2,
            0.3,
            1.0,
            2.0,
            3.0,
            faults,
            flags,
        ]
    };
    let mut rows: Vec<Vec<f64>> = (0..13).map(|k| row(k, 2.0, 0.0, held)).collect();
    rows[3] = row(3, 4.0, 8.0, held); // faulted
    rows[6] = row(6, 0.0, 0.0, 0.0); // disabled
                                     // A late frame and the one after it: off the sample grid, whatever else is set.
    let off = f64::from(armd_ipc_types::flag::SAMPLE_OFF_GRID);
    rows[10] = row(10, 2.0, 0.0, off + held);
    rows[11] = row(11, 2.0, 0.0, off);
    rows.remove(8); // a lost sample: seq 7 → 9
    let x = extract("log.csv", &h, &rows).unwrap();
    assert_eq!(
        (x.rows, x.faulted, x.other_mode, x.off_grid, x.gaps),
        (12, 1, 1, 2, 1)
    );
    let lens: Vec<usize> = x.segments.iter().map(|s| s.t.len()).collect();
    assert_eq!(lens, [3, 2, 1, 1, 1]);
    assert!(x.has_status);
    let all_faulted: Vec<Vec<f64>> = (0..5).map(|k| row(k, 4.0, 1.0, 0.0)).collect();
    let e = extract("log.csv", &h, &all_faulted).unwrap_err();
    assert!(e.to_string().contains("5 faulted"), "{e}");
}
