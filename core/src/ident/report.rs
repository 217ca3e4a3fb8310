//! The identified parameters as the configuration's `[model]` values, and as a table.

use super::Identification;
use crate::model::regressor::{Params, NAMES, PARAMS};
use armd_config::ModelConfig;
use std::fmt::Write as _;

/// π split as `[model]` spells it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelValues {
    /// p1..p5: p1, p2, p3 kg·m², p4, p5 kg·m.
    pub p: [f64; 5],
    /// Base inertia J1, kg·m².
    pub j1_kg_m2: f64,
    /// Viscous friction per joint, N·m·s/rad.
    pub viscous_friction: [f64; 3],
    /// Coulomb friction per joint, N·m.
    pub coulomb_friction_nm: [f64; 3],
}

impl ModelValues {
    /// Splits π, in the order of [`NAMES`].
    pub fn of(v: &Params) -> Self {
        Self {
            p: [v[0], v[1], v[2], v[3], v[4]],
            j1_kg_m2: v[5],
            viscous_friction: [v[6], v[7], v[8]],
            coulomb_friction_nm: [v[9], v[10], v[11]],
        }
    }

    /// `base` with these values (link length and g kept).
    pub fn over(&self, base: &ModelConfig) -> ModelConfig {
        ModelConfig {
            p: self.p,
            j1_kg_m2: self.j1_kg_m2,
            viscous_friction: self.viscous_friction,
            coulomb_friction_nm: self.coulomb_friction_nm,
            ..base.clone()
        }
    }

    /// `controller.ff_inertia` of PID + feed-forward (τ += J θ̈d per joint): the diagonal
    /// of the inertia, [J1, p1, p2].
    pub fn ff_inertia(&self) -> [f64; 3] {
        [self.j1_kg_m2, self.p[0], self.p[1]]
    }
}

/// Unit of each parameter, in the order of π.
pub const UNITS: [&str; PARAMS] = [
    "kg·m²",
    "kg·m²",
    "kg·m²",
    "kg·m",
    "kg·m",
    "kg·m²",
    "N·m·s/rad",
    "N·m·s/rad",
    "N·m·s/rad",
    "N·m",
    "N·m",
    "N·m",
];

/// The parameter table (value ± standard deviation), the condition number, the fit and
/// validation errors.
pub fn table(id: &Identification) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<24} {:>13} {:>11}  unit",
        "parameter", "value", "± std"
    );
    for j in 0..PARAMS {
        let note = if id.zeroed.contains(&NAMES[j]) {
            format!("  (estimate {:.3e}: zero within its precision)", id.raw[j])
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "{:<24} {:>13.6e} {:>11.2e}  {}{note}",
            NAMES[j], id.params[j], id.std[j], UNITS[j]
        );
    }
    let _ = writeln!(
        s,
        "condition number (column-scaled regressor): {:.3e}",
        id.condition_number
    );
    let _ = writeln!(s, "samples: {}", id.samples);
    let [a, b, c] = id.fit_rms_nm;
    let _ = writeln!(s, "fit RMS per joint: {a:.4e} {b:.4e} {c:.4e} N·m");
    if let Some(v) = &id.validation {
        let [a, b, c] = v.rms_nm;
        let [x, y, z] = v.rms_pct;
        let _ = writeln!(
            s,
            "validation RMS per joint ({} samples): {a:.4e} {b:.4e} {c:.4e} N·m \
             ({x:.2} % {y:.2} % {z:.2} % of the RMS torque)",
            v.samples
        );
    }
    s
}
