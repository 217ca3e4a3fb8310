//! Range checks that serde's types cannot express. Each failure names the dotted key.

use crate::types::*;

/// A value out of its range: the dotted key and the reason.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{key}`: {reason}")]
pub struct InvalidValue {
    /// The dotted key, e.g. `limits.q_min_rad[1]`.
    pub key: String,
    /// What is wrong with its value.
    pub reason: String,
}

type Invalid = InvalidValue;

fn bad(key: impl Into<String>, reason: impl Into<String>) -> InvalidValue {
    InvalidValue {
        key: key.into(),
        reason: reason.into(),
    }
}

fn positive(key: &str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(key, format!("must be a finite number > 0, got {v}")))
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(key, format!("must be a finite number >= 0, got {v}")))
    }
}

fn finite(key: &str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(bad(key, format!("must be finite, got {v}")))
    }
}

fn each(
    key: &str,
    values: &[f64],
    check: fn(&str, f64) -> Result<(), Invalid>,
) -> Result<(), Invalid> {
    values
        .iter()
        .enumerate()
        .try_for_each(|(i, &v)| check(&format!("{key}[{i}]"), v))
}

fn ordered(key_lo: &str, lo: &PerJoint, key_hi: &str, hi: &PerJoint) -> Result<(), Invalid> {
    each(key_lo, lo, finite)?;
    each(key_hi, hi, finite)?;
    for i in 0..3 {
        if lo[i] >= hi[i] {
            return Err(bad(
                format!("{key_lo}[{i}]"),
                format!("must be below {key_hi}[{i}] ({} >= {})", lo[i], hi[i]),
            ));
        }
    }
    Ok(())
}

impl Config {
    /// Checks every value's range; the error names the dotted key and the reason.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        let rate = self.loop_.rate_hz;
        if !(1..=10_000).contains(&rate) {
            return Err(bad(
                "loop.rate_hz",
                format!("must be between 1 and 10000 Hz, got {rate}"),
            ));
        }
        self.model.validate()?;
        self.plant.validate(&self.model)?;
        self.controller.validate()?;
        self.trajectory.validate()?;
        self.limits.validate()?;
        self.daemon.validate()?;
        self.rt.validate()?;
        self.serial
            .validate(self.plant.kind, &self.controller.tau_max_nm)
    }
}

impl SerialConfig {
    fn validate(&self, kind: PlantKind, tau_max: &PerJoint) -> Result<(), Invalid> {
        if kind == PlantKind::Serial && self.port.is_empty() {
            return Err(bad("serial.port", "must name the serial device"));
        }
        if self.baud == 0 {
            return Err(bad("serial.baud", "must be > 0"));
        }
        positive("serial.handshake_timeout_ms", self.handshake_timeout_ms)?;
        if !(1..=10_000).contains(&self.link_timeout_periods) {
            return Err(bad(
                "serial.link_timeout_periods",
                format!(
                    "must be between 1 and 10000, got {}",
                    self.link_timeout_periods
                ),
            ));
        }
        positive("serial.reconnect_interval_ms", self.reconnect_interval_ms)?;
        if !(1..=65_535).contains(&self.device_watchdog_max_ms) {
            return Err(bad(
                "serial.device_watchdog_max_ms",
                format!(
                    "must be between 1 and 65535 ms (the Info field is a u16), got {}",
                    self.device_watchdog_max_ms
                ),
            ));
        }
        for (i, &c) in self.encoder_counts_per_rev.iter().enumerate() {
            if c == 0 || c > i32::MAX as u32 {
                return Err(bad(
                    format!("serial.encoder_counts_per_rev[{i}]"),
                    format!("must be between 1 and {}, got {c}", i32::MAX),
                ));
            }
        }
        each(
            "serial.encoder_offset_rad",
            &self.encoder_offset_rad,
            finite,
        )?;
        each(
            "serial.torque_nm_per_count",
            &self.torque_nm_per_count,
            positive,
        )?;
        // The controller's saturation must fit the i16 torque field, or the wire would clip
        // torques the controller believes it commands.
        for (i, (&tau, &scale)) in tau_max.iter().zip(&self.torque_nm_per_count).enumerate() {
            let full_scale = f64::from(i16::MAX) * scale;
            if kind == PlantKind::Serial && tau > full_scale {
                return Err(bad(
                    format!("serial.torque_nm_per_count[{i}]"),
                    format!(
                        "full scale {full_scale} N·m is below controller.tau_max_nm[{i}] = {tau}"
                    ),
                ));
            }
        }
        Ok(())
    }
}

impl DaemonConfig {
    fn validate(&self) -> Result<(), Invalid> {
        let p = &self.service_prefix;
        if p.is_empty()
            || p.len() > 64
            || !p
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "/_-.".contains(c))
        {
            return Err(bad(
                "daemon.service_prefix",
                format!("must be 1 to 64 characters of A-Z a-z 0-9 / _ - ., got `{p}`"),
            ));
        }
        positive("daemon.setpoint_timeout_ms", self.setpoint_timeout_ms)?;
        positive("daemon.max_setpoint_jump_rad", self.max_setpoint_jump_rad)?;
        non_negative("daemon.joint_limit_margin_rad", self.joint_limit_margin_rad)?;
        positive("daemon.diagnostics_hz", self.diagnostics_hz)?;
        non_negative("daemon.bumpless_ms", self.bumpless_ms)?;
        positive("daemon.max_move_s", self.max_move_s)?;
        positive("daemon.max_step_rad", self.max_step_rad)?;
        // armctl sends a keep-alive every 50 ms; beyond a second, a jogging client that died
        // would drive the arm on for that long.
        let j = self.jog_timeout_ms;
        if !(j.is_finite() && (60.0..=1000.0).contains(&j)) {
            return Err(bad(
                "daemon.jog_timeout_ms",
                format!("must be 60 to 1000 ms (armctl jog sends one every 50 ms), got {j}"),
            ));
        }
        Ok(())
    }
}

impl RtConfig {
    fn validate(&self) -> Result<(), Invalid> {
        if self.priority > 99 {
            return Err(bad(
                "rt.priority",
                format!(
                    "must be 0 (normal scheduling) or 1 to 99, got {}",
                    self.priority
                ),
            ));
        }
        if self.cpu_dma_latency_us < -1 {
            return Err(bad(
                "rt.cpu_dma_latency_us",
                format!(
                    "must be >= 0 µs or -1 (leave alone), got {}",
                    self.cpu_dma_latency_us
                ),
            ));
        }
        if self.cpu < -1 {
            return Err(bad(
                "rt.cpu",
                format!("must be a CPU number or -1 (unpinned), got {}", self.cpu),
            ));
        }
        Ok(())
    }
}

impl ModelConfig {
    fn validate(&self) -> Result<(), Invalid> {
        positive("model.link_length_in", self.link_length_in)?;
        self.validate_dynamics("model")
    }

    /// The dynamic parameters' rules, with keys under `section` (`model`, `plant.truth`).
    fn validate_dynamics(&self, section: &str) -> Result<(), Invalid> {
        non_negative(&format!("{section}.g"), self.g)?;
        each(&format!("{section}.p"), &self.p, positive)?;
        let [p1, p2, p3, ..] = self.p;
        if p1 * p2 <= p3 * p3 {
            return Err(bad(
                format!("{section}.p"),
                format!("p1·p2 must exceed p3² so that the inertia matrix is positive definite ({} <= {})", p1 * p2, p3 * p3),
            ));
        }
        positive(&format!("{section}.j1_kg_m2"), self.j1_kg_m2)?;
        each(
            &format!("{section}.viscous_friction"),
            &self.viscous_friction,
            non_negative,
        )?;
        each(
            &format!("{section}.coulomb_friction_nm"),
            &self.coulomb_friction_nm,
            non_negative,
        )
    }
}

impl PlantConfig {
    fn validate(&self, model: &ModelConfig) -> Result<(), Invalid> {
        if !(1..=1000).contains(&self.substeps) {
            return Err(bad(
                "plant.substeps",
                format!("must be between 1 and 1000, got {}", self.substeps),
            ));
        }
        each("plant.initial_q_rad", &self.initial_q_rad, finite)?;
        non_negative("plant.sensor_noise_rad", self.sensor_noise_rad)?;
        each(
            "plant.torque_quantum_nm",
            &self.torque_quantum_nm,
            non_negative,
        )?;
        let max_delay = Self::MAX_ACTUATION_DELAY_PERIODS;
        if self.actuation_delay_periods > max_delay {
            return Err(bad(
                "plant.actuation_delay_periods",
                format!(
                    "must be between 0 and {max_delay} control periods, got {}",
                    self.actuation_delay_periods
                ),
            ));
        }
        // `[model]` is valid by now, so only a key given in `[plant.truth]` can fail here.
        self.truth_of(model).validate_dynamics("plant.truth")
    }
}

impl ControllerConfig {
    fn validate(&self) -> Result<(), Invalid> {
        each("controller.kp", &self.kp, non_negative)?;
        each("controller.kd", &self.kd, non_negative)?;
        each("controller.ki", &self.ki, non_negative)?;
        positive(
            "controller.integral_threshold_rad",
            self.integral_threshold_rad,
        )?;
        each("controller.tau_max_nm", &self.tau_max_nm, positive)?;
        each("controller.ff_inertia", &self.ff_inertia, non_negative)?;
        each("controller.ctc_kp", &self.ctc_kp, non_negative)?;
        each("controller.ctc_kd", &self.ctc_kd, non_negative)
    }
}

impl TrajectoryConfig {
    fn validate(&self) -> Result<(), Invalid> {
        positive("trajectory.delta_s", self.delta_s)?;
        if self.delta_s > 0.1 {
            return Err(bad(
                "trajectory.delta_s",
                format!("must be at most 0.1 s, got {}", self.delta_s),
            ));
        }
        non_negative("trajectory.lead_in_min_s", self.lead_in_min_s)?;
        positive(
            "trajectory.lead_in_max_speed_rad_s",
            self.lead_in_max_speed_rad_s,
        )
    }
}

impl LimitsConfig {
    fn validate(&self) -> Result<(), Invalid> {
        ordered(
            "limits.q_min_rad",
            &self.q_min_rad,
            "limits.q_max_rad",
            &self.q_max_rad,
        )?;
        each("limits.qd_max_rad_s", &self.qd_max_rad_s, positive)?;
        each("limits.qdd_max_rad_s2", &self.qdd_max_rad_s2, positive)?;
        each("limits.qddd_max_rad_s3", &self.qddd_max_rad_s3, positive)?;
        let f = self.plan_speed_fraction;
        if !(f.is_finite() && f > 0.0 && f <= 1.0) {
            return Err(bad(
                "limits.plan_speed_fraction",
                format!("must be in (0, 1], got {f}"),
            ));
        }
        ordered(
            "limits.safe_min_in",
            &self.safe_min_in,
            "limits.safe_max_in",
            &self.safe_max_in,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_file_equals_defaults() {
        let parsed = Config::from_toml_str(crate::DEFAULT_TOML, "armd.toml").unwrap();
        assert_eq!(parsed, Config::default());
    }

    #[test]
    fn empty_file_is_the_defaults() {
        assert_eq!(Config::from_toml_str("", "x").unwrap(), Config::default());
    }

    fn err(text: &str) -> String {
        Config::from_toml_str(text, "bad.toml")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn unknown_key_is_named() {
        let e = err("[controller]\nkpp = [1.0, 1.0, 1.0]\n");
        assert!(e.contains("bad.toml") && e.contains("kpp"), "{e}");
    }

    #[test]
    fn unknown_section_is_named() {
        let e = err("[controler]\n");
        assert!(e.contains("controler"), "{e}");
    }

    #[test]
    fn out_of_range_values_name_key_and_reason() {
        let cases = [
            ("[loop]\nrate_hz = 0\n", "loop.rate_hz"),
            (
                "[controller]\nkp = [60.0, -1.0, 60.0]\n",
                "controller.kp[1]",
            ),
            (
                "[controller]\ntau_max_nm = [5.0, 5.0, 0.0]\n",
                "controller.tau_max_nm[2]",
            ),
            (
                "[limits]\nq_min_rad = [4.0, 0.0, 0.0]\n",
                "limits.q_min_rad[0]",
            ),
            (
                "[model]\np = [0.001, 0.001, 0.0076, 0.0753, 0.0298]\n",
                "model.p",
            ),
            ("[plant]\nsubsteps = 0\n", "plant.substeps"),
            (
                "[plant.truth]\np = [0.03, 0.0128, -0.0076, 0.0753, 0.0298]\n",
                "plant.truth.p[2]",
            ),
            // Each value valid, the inertia matrix not positive definite.
            (
                "[plant.truth]\np = [0.001, 0.001, 0.0076, 0.0753, 0.0298]\n",
                "plant.truth.p",
            ),
            // Valid alone, not with the model's p2 and p3.
            ("[plant.truth]\np = [0.004, 0.0128, 0.0076, 0.0753, 0.0298]\n", "plant.truth.p"),
            ("[plant.truth]\nj1_kg_m2 = 0.0\n", "plant.truth.j1_kg_m2"),
            (
                "[plant.truth]\nviscous_friction = [0.04, -0.01, 0.037]\n",
                "plant.truth.viscous_friction[1]",
            ),
            (
                "[plant.truth]\ncoulomb_friction_nm = [0.0, 0.0, nan]\n",
                "plant.truth.coulomb_friction_nm[2]",
            ),
            ("[plant.truth]\ng = -9.81\n", "plant.truth.g"),
            (
                "[plant]\ntorque_quantum_nm = [0.0002, -0.0002, 0.0002]\n",
                "plant.torque_quantum_nm[1]",
            ),
            (
                "[plant]\nactuation_delay_periods = 101\n",
                "plant.actuation_delay_periods",
            ),
            (
                "[plant]\nkind = \"serial\"\n[serial]\ntorque_nm_per_count = [0.0001, 0.0002, 0.0002]\n",
                "serial.torque_nm_per_count[0]",
            ),
            ("[serial]\nlink_timeout_periods = 0\n", "serial.link_timeout_periods"),
        ];
        for (text, key) in cases {
            let e = err(text);
            assert!(e.contains(&format!("`{key}`")), "{text}: {e}");
            assert!(e.starts_with("bad.toml"), "{e}");
        }
    }

    #[test]
    fn the_truth_replaces_only_the_keys_it_gives() {
        let cfg = Config::from_toml_str(
            "[plant]\nactuation_delay_periods = 100\n[plant.truth]\np = [0.033, 0.01408, 0.00836, 0.08283, 0.03278]\nviscous_friction = [0.05, 0.05, 0.05]\n",
            "x",
        )
        .unwrap();
        let truth = cfg.plant.truth_of(&cfg.model);
        assert_eq!(truth.p, [0.033, 0.01408, 0.00836, 0.08283, 0.03278]);
        assert_eq!(truth.viscous_friction, [0.05; 3]);
        let model = ModelConfig::default();
        assert_eq!(cfg.model, model);
        assert_eq!(truth.g, model.g);
        assert_eq!(truth.j1_kg_m2, model.j1_kg_m2);
        assert_eq!(truth.coulomb_friction_nm, model.coulomb_friction_nm);
        // No section: the truth is the model.
        let plain = Config::default();
        assert_eq!(plain.plant.truth, None);
        assert_eq!(plain.plant.truth_of(&plain.model), plain.model);
        // An unknown key in the section is refused like any other.
        let e = err("[plant.truth]\np3 = 0.1\n");
        assert!(e.contains("unknown field `p3`"), "{e}");
    }

    #[test]
    fn the_shipped_files_commented_truth_is_valid() {
        // Uncomment the `[plant.truth]` example of armd.toml: a valid, different arm.
        let mut text = String::new();
        let mut in_truth = false;
        for line in crate::DEFAULT_TOML.lines() {
            in_truth = (in_truth && line.starts_with("# ")) || line == "# [plant.truth]";
            text.push_str(if in_truth { &line[2..] } else { line });
            text.push('\n');
        }
        let cfg = Config::from_toml_str(&text, "armd.toml").unwrap();
        let truth = cfg.plant.truth.expect("the example is in the file");
        assert_eq!(truth.p, Some([0.0330, 0.01408, 0.00836, 0.08283, 0.03278]));
        assert_eq!(truth.g, Some(9.81));
    }

    #[test]
    fn wrong_type_is_a_parse_error() {
        let e = err("[loop]\nrate_hz = \"fast\"\n");
        assert!(e.contains("rate_hz"), "{e}");
    }

    #[test]
    fn controller_names_round_trip() {
        for k in ControllerKind::ALL {
            assert_eq!(k.name().parse::<ControllerKind>().unwrap(), k);
        }
        assert!("pdd"
            .parse::<ControllerKind>()
            .unwrap_err()
            .contains("pid-ff"));
    }
}
