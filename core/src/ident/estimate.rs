//! Least squares on the stacked regressor, its statistics, and the physical checks.
//!
//! Y (3N × 12) stacks [`regressor`] of every sample, τ (3N) the torques. Each column of Y is
//! scaled to unit 2-norm (Ys = Y S, S = diag(1/‖y_j‖)) so that the condition number does
//! not depend on the parameters' units; κ = σ_max / σ_min of Ys, from its SVD. Then
//! π̂ = S Ys⁺ τ, the residual r = τ − Y π̂, σ² = ‖r‖² / (3N − 12) and
//! cov(π̂) = σ² (YᵀY)⁻¹ = σ² S V Σ⁻² Vᵀ S.

use super::{IdentError, Sample, DEFAULT_MAX_CONDITION, MIN_SAMPLES};
use crate::model::regressor::{regressor, Params, NAMES, PARAMS};
use crate::Joints;
use nalgebra::{DMatrix, DVector};
use std::cmp::Ordering;

/// A column of Y whose RMS over the samples is below this (in its own SI unit) is not
/// excited at all.
pub const EXCITATION_FLOOR: f64 = 1e-6;
/// A mass or gravity parameter (p1..p5, J1) whose standard deviation exceeds this fraction
/// of its value is not identified.
pub const MAX_RELATIVE_STD: f64 = 0.5;
/// A friction estimate below zero but within this many standard deviations of it is
/// zero within the data's precision: written as 0.
pub const FRICTION_ZERO_SIGMAS: f64 = 3.0;
/// A friction estimate below zero by less than this (N·m, N·m·s/rad) is zero too: far
/// below anything a motor or an encoder resolves (noise-free simulated logs come within
/// 1e-7 of zero).
pub const FRICTION_NEGLIGIBLE: f64 = 1e-6;

/// Settings of [`identify`]. Defaults: g = 9.81 m/s², [`DEFAULT_MAX_CONDITION`],
/// [`MIN_SAMPLES`].
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Gravity, m/s² (p4, p5 multiply it).
    pub g: f64,
    /// Bound on κ of the column-scaled stacked regressor.
    pub max_condition: f64,
    /// Fewest training samples.
    pub min_samples: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            g: 9.81,
            max_condition: DEFAULT_MAX_CONDITION,
            min_samples: MIN_SAMPLES,
        }
    }
}

/// Torque prediction error on logs not used for the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Validation {
    /// Validation samples compared.
    pub samples: usize,
    /// RMS of measured − predicted torque per joint, N·m.
    pub rms_nm: [f64; 3],
    /// The same in percent of the RMS measured torque per joint.
    pub rms_pct: [f64; 3],
}

/// What [`identify`] found: the estimate, its precision and the fit's errors.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// π̂ after the physical checks (friction within noise below zero set to 0).
    pub params: Params,
    /// The unconstrained least-squares solution.
    pub raw: Params,
    /// Standard deviation of each parameter.
    pub std: Params,
    /// κ of the column-scaled stacked regressor.
    pub condition_number: f64,
    /// RMS of the fit's residual per joint, N·m.
    pub fit_rms_nm: [f64; 3],
    /// Training samples in the fit.
    pub samples: usize,
    /// Friction parameters set to 0 (estimate in [−max(3σ, 1e-6), 0)).
    pub zeroed: Vec<&'static str>,
    /// Prediction error on the validation samples, when given.
    pub validation: Option<Validation>,
}

/// Estimates π from `train` and, when given, the prediction error on `validate`.
pub fn identify(
    train: &[Sample],
    validate: Option<&[Sample]>,
    opts: &Options,
) -> Result<Identification, IdentError> {
    let n = train.len();
    if n < opts.min_samples.max(PARAMS) {
        return Err(IdentError::TooShort {
            usable: n,
            min: opts.min_samples.max(PARAMS),
        });
    }
    let mut y = DMatrix::<f64>::zeros(3 * n, PARAMS);
    let mut tau = DVector::<f64>::zeros(3 * n);
    for (k, s) in train.iter().enumerate() {
        y.fixed_view_mut::<3, PARAMS>(3 * k, 0)
            .copy_from(&regressor(&s.q, &s.qd, &s.qdd, opts.g));
        tau.fixed_rows_mut::<3>(3 * k).copy_from(&s.tau);
    }
    let norms: Vec<f64> = (0..PARAMS).map(|j| y.column(j).norm()).collect();
    let unexcited: Vec<&'static str> = (0..PARAMS)
        .filter(|&j| {
            (norms[j] / (n as f64).sqrt()).partial_cmp(&EXCITATION_FLOOR) != Some(Ordering::Greater)
                && norms[j] / (n as f64).sqrt() != EXCITATION_FLOOR
        })
        .map(|j| NAMES[j])
        .collect();
    if !unexcited.is_empty() {
        return Err(IdentError::NotExcited {
            params: unexcited,
            detail: format!(
                "their regressor columns are zero (RMS below {EXCITATION_FLOOR:e}): the joint \
                 they belong to does not move or accelerate"
            ),
        });
    }
    let mut ys = y.clone();
    for (j, norm) in norms.iter().enumerate() {
        ys.column_mut(j).scale_mut(1.0 / norm);
    }
    let svd = ys.svd(true, true);
    let sv = &svd.singular_values;
    let (imax, imin) = (sv.imax(), sv.imin());
    let condition_number = sv[imax] / sv[imin];
    let v_t = svd.v_t.as_ref().expect("V was computed");
    if condition_number.partial_cmp(&opts.max_condition) != Some(Ordering::Less)
        && condition_number != opts.max_condition
    {
        let v = v_t.row(imin);
        let big = v.amax();
        let mut named: Vec<(f64, &'static str)> = (0..PARAMS)
            .filter(|&j| v[j].abs() >= 0.5 * big)
            .map(|j| (v[j].abs(), NAMES[j]))
            .collect();
        named.sort_by(|a, b| b.0.total_cmp(&a.0));
        return Err(IdentError::NotExcited {
            params: named.iter().map(|(_, name)| *name).collect(),
            detail: format!(
                "the condition number of the column-scaled regressor is {condition_number:.3e}, \
                 above the bound {:.0e}; they are the largest components of the least excited \
                 direction (smallest singular vector)",
                opts.max_condition
            ),
        });
    }
    let u = svd.u.as_ref().expect("U was computed");
    let ut_tau = u.transpose() * &tau;
    let scaled =
        v_t.transpose() * DVector::from_iterator(PARAMS, (0..PARAMS).map(|i| ut_tau[i] / sv[i]));
    let raw = Params::from_iterator((0..PARAMS).map(|j| scaled[j] / norms[j]));
    let residual = &tau - &y * DVector::from_column_slice(raw.as_slice());
    let dof = (3 * n - PARAMS) as f64;
    let sigma2 = residual.norm_squared() / dof;
    let std = Params::from_iterator((0..PARAMS).map(|j| {
        let var: f64 = (0..PARAMS)
            .map(|i| (v_t[(i, j)] / sv[i]).powi(2))
            .sum::<f64>();
        (sigma2 * var).sqrt() / norms[j]
    }));
    let mut fit_rms_nm = [0.0; 3];
    for (j, rms) in fit_rms_nm.iter_mut().enumerate() {
        let sum: f64 = (0..n).map(|k| residual[3 * k + j].powi(2)).sum();
        *rms = (sum / n as f64).sqrt();
    }
    for j in 0..6 {
        if std[j] > MAX_RELATIVE_STD * raw[j].abs() {
            return Err(IdentError::NotExcited {
                params: vec![NAMES[j]],
                detail: format!(
                    "{} = {:.4e} ± {:.1e} (one standard deviation above {:.0} % of the value)",
                    NAMES[j],
                    raw[j],
                    std[j],
                    MAX_RELATIVE_STD * 100.0
                ),
            });
        }
    }
    let (params, zeroed) = check_consistency(&raw, &std)?;
    let validation = validate.map(|v| validation(v, &params, opts.g));
    Ok(Identification {
        params,
        raw,
        std,
        condition_number,
        fit_rms_nm,
        samples: n,
        zeroed,
        validation,
    })
}

/// The physical checks: p1 > 0, p2 > 0, p1·p2 > p3² (D positive definite at every pose),
/// J1 > 0, friction ≥ 0 (an estimate in [−max(3σ, 1e-6), 0) becomes 0), and p3, p4, p5 > 0 as the
/// configuration requires.
pub fn check_consistency(
    raw: &Params,
    std: &Params,
) -> Result<(Params, Vec<&'static str>), IdentError> {
    let bad = |what: String| Err(IdentError::Inconsistent(what));
    for (j, unit) in [(0, ""), (1, ""), (5, " kg·m²")] {
        if raw[j].partial_cmp(&0.0) != Some(Ordering::Greater) {
            return bad(format!("{} = {:.4e}{unit} must be > 0", NAMES[j], raw[j]));
        }
    }
    let (p1, p2, p3) = (raw[0], raw[1], raw[2]);
    if (p1 * p2).partial_cmp(&(p3 * p3)) != Some(Ordering::Greater) {
        return bad(format!(
            "p1·p2 = {:.4e} must exceed p3² = {:.4e} (the inertia matrix must be positive \
             definite)",
            p1 * p2,
            p3 * p3
        ));
    }
    for j in 2..5 {
        if raw[j].partial_cmp(&0.0) != Some(Ordering::Greater) {
            return bad(format!(
                "{} = {:.4e} must be > 0 (model.p must be positive)",
                NAMES[j], raw[j]
            ));
        }
    }
    let mut params = *raw;
    let mut zeroed = Vec::new();
    for j in 6..12 {
        if raw[j] >= 0.0 {
            continue;
        }
        if raw[j] >= -(FRICTION_ZERO_SIGMAS * std[j]).max(FRICTION_NEGLIGIBLE) {
            params[j] = 0.0;
            zeroed.push(NAMES[j]);
        } else {
            return bad(format!(
                "{} = {:.4e} ± {:.1e} is negative (friction must be ≥ 0)",
                NAMES[j], raw[j], std[j]
            ));
        }
    }
    Ok((params, zeroed))
}

/// Y(sample) π: the torque the model with `params` predicts at every sample.
pub fn predict(samples: &[Sample], params: &Params, g: f64) -> Vec<Joints> {
    samples
        .iter()
        .map(|s| regressor(&s.q, &s.qd, &s.qdd, g) * params)
        .collect()
}

fn validation(samples: &[Sample], params: &Params, g: f64) -> Validation {
    let predicted = predict(samples, params, g);
    let n = samples.len().max(1) as f64;
    let mut rms_nm = [0.0; 3];
    let mut rms_pct = [0.0; 3];
    for j in 0..3 {
        let err: f64 = samples
            .iter()
            .zip(&predicted)
            .map(|(s, p)| (s.tau[j] - p[j]).powi(2))
            .sum();
        let scale: f64 = samples.iter().map(|s| s.tau[j].powi(2)).sum();
        rms_nm[j] = (err / n).sqrt();
        let rms_tau = (scale / n).sqrt();
        rms_pct[j] = if rms_tau > 0.0 {
            100.0 * rms_nm[j] / rms_tau
        } else {
            f64::NAN
        };
    }
    Validation {
        samples: samples.len(),
        rms_nm,
        rms_pct,
    }
}
