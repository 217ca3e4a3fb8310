use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt;
use std::str::FromStr;

/// Three values, one per joint (θ1 base yaw, θ2, θ3).
pub type PerJoint = [f64; 3];

/// The whole configuration file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// `[loop]`.
    #[serde(rename = "loop")]
    pub loop_: LoopConfig,
    /// `[model]`.
    pub model: ModelConfig,
    /// `[plant]`.
    pub plant: PlantConfig,
    /// `[controller]`.
    pub controller: ControllerConfig,
    /// `[trajectory]`.
    pub trajectory: TrajectoryConfig,
    /// `[limits]`.
    pub limits: LimitsConfig,
    /// `[daemon]`.
    pub daemon: DaemonConfig,
    /// `[rt]`.
    pub rt: RtConfig,
    /// `[serial]`.
    pub serial: SerialConfig,
}

/// `[loop]`: the control loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LoopConfig {
    /// Control-loop rate, Hz; the simulated plant advances by exactly one period per cycle.
    pub rate_hz: u32,
}

impl Default for LoopConfig {
    fn default() -> Self {
        Self { rate_hz: 1000 }
    }
}

/// `[model]`: the arm's kinematic and dynamic parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    /// Length of both planar links (kinematics), inches.
    pub link_length_in: f64,
    /// Gravity, m/s².
    pub g: f64,
    /// The report's dynamic parameters p1..p5 (motor-angle form, SI units).
    pub p: [f64; 5],
    /// Base-yaw inertia J1, kg·m² (joint 1 is decoupled).
    pub j1_kg_m2: f64,
    /// Viscous friction per joint, N·m·s/rad.
    pub viscous_friction: PerJoint,
    /// Coulomb friction per joint, N·m.
    pub coulomb_friction_nm: PerJoint,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            link_length_in: 10.0,
            g: 9.81,
            p: [0.0300, 0.0128, 0.0076, 0.0753, 0.0298],
            j1_kg_m2: 0.0167,
            viscous_friction: [0.04, 0.04, 0.037],
            coulomb_friction_nm: [0.0; 3],
        }
    }
}

/// Which plant the loop drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantKind {
    /// The in-process simulated plant.
    Sim,
    /// The motor board over the serial link (`[serial]`, docs/serial-protocol.md).
    Serial,
}

impl PlantKind {
    /// The name used in config files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Sim => "sim",
            PlantKind::Serial => "serial",
        }
    }
}

impl FromStr for PlantKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        [PlantKind::Sim, PlantKind::Serial]
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("unknown plant `{s}` (expected sim or serial)"))
    }
}

/// `[plant]`: the simulated plant and its optional sensor effects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantConfig {
    /// The simulated plant or the motor board over `[serial]`.
    pub kind: PlantKind,
    /// RK4 substeps per control period; the commanded torque is held over the period.
    pub substeps: u32,
    /// Initial joint angles, rad: hanging at rest is (0, π, π/2).
    pub initial_q_rad: PerJoint,
    /// Encoder resolution, counts per revolution; 0 means exact angles.
    pub encoder_counts_per_rev: u32,
    /// Standard deviation of additive angle noise, rad; 0 means none.
    pub sensor_noise_rad: f64,
    /// Seed of the noise generator, so that a noisy run is reproducible.
    pub noise_seed: u64,
    /// Torque resolution of the actuators, N·m per joint: the applied torque is rounded to
    /// a multiple of it (halves away from zero, as the serial link's DAC counts are); 0
    /// means exact torques.
    pub torque_quantum_nm: PerJoint,
    /// The commanded torque reaches the arm this many control periods late (0 to
    /// [`PlantConfig::MAX_ACTUATION_DELAY_PERIODS`]).
    pub actuation_delay_periods: u32,
    /// `[plant.truth]`: the arm as it really is. Absent: the plant integrates `[model]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth: Option<TruthConfig>,
}

impl PlantConfig {
    /// The longest actuation delay accepted, control periods (the plant's fixed-size ring).
    pub const MAX_ACTUATION_DELAY_PERIODS: u32 = 100;

    /// The dynamic parameters the simulated plant integrates: `[model]`'s, with every key
    /// that `[plant.truth]` gives replaced.
    pub fn truth_of(&self, model: &ModelConfig) -> ModelConfig {
        match &self.truth {
            Some(t) => t.apply(model),
            None => model.clone(),
        }
    }
}

/// `[plant.truth]`: the dynamic parameters of the simulated arm, when they differ from the
/// controller's `[model]`. The keys are `[model]`'s dynamic ones; each key left out is
/// `[model]`'s value.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TruthConfig {
    /// Gravity, m/s².
    #[serde(skip_serializing_if = "Option::is_none")]
    pub g: Option<f64>,
    /// The dynamic parameters p1..p5.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub p: Option<[f64; 5]>,
    /// Base-yaw inertia J1, kg·m².
    #[serde(skip_serializing_if = "Option::is_none")]
    pub j1_kg_m2: Option<f64>,
    /// Viscous friction per joint, N·m·s/rad.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub viscous_friction: Option<PerJoint>,
    /// Coulomb friction per joint, N·m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coulomb_friction_nm: Option<PerJoint>,
}

impl TruthConfig {
    /// `model` with the keys given here replaced (`link_length_in` is always the model's).
    pub fn apply(&self, model: &ModelConfig) -> ModelConfig {
        ModelConfig {
            link_length_in: model.link_length_in,
            g: self.g.unwrap_or(model.g),
            p: self.p.unwrap_or(model.p),
            j1_kg_m2: self.j1_kg_m2.unwrap_or(model.j1_kg_m2),
            viscous_friction: self.viscous_friction.unwrap_or(model.viscous_friction),
            coulomb_friction_nm: self
                .coulomb_friction_nm
                .unwrap_or(model.coulomb_friction_nm),
        }
    }
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            kind: PlantKind::Sim,
            substeps: 2,
            initial_q_rad: [0.0, PI, FRAC_PI_2],
            encoder_counts_per_rev: 0,
            sensor_noise_rad: 0.0,
            noise_seed: 1,
            torque_quantum_nm: [0.0; 3],
            actuation_delay_periods: 0,
            truth: None,
        }
    }
}

/// The control law, selected by name (`off`, `pd`, `pid`, `pid-ff`, `model-ff`, `ctc`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Zero torque: the natural response.
    Off,
    /// τ = Kp e + Kd (θ̇d − θ̇).
    Pd,
    /// PD plus Ki times the thresholded trapezoid integral.
    Pid,
    /// PID plus J·θ̈d (the report's §3).
    PidFf,
    /// PID plus the full model at the desired state: D θ̈d + C θ̇d + G + friction.
    ModelFf,
    /// Computed torque: the model's inverse dynamics around an outer PD(+I) loop.
    Ctc,
}

impl ControllerKind {
    /// Every control law, in the order of their codes.
    pub const ALL: [ControllerKind; 6] = [
        ControllerKind::Off,
        ControllerKind::Pd,
        ControllerKind::Pid,
        ControllerKind::PidFf,
        ControllerKind::ModelFf,
        ControllerKind::Ctc,
    ];

    /// The name used in config files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Off => "off",
            ControllerKind::Pd => "pd",
            ControllerKind::Pid => "pid",
            ControllerKind::PidFf => "pid-ff",
            ControllerKind::ModelFf => "model-ff",
            ControllerKind::Ctc => "ctc",
        }
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ControllerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        ControllerKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = ControllerKind::ALL.iter().map(|k| k.name()).collect();
                format!(
                    "unknown controller `{s}` (expected one of {})",
                    names.join(", ")
                )
            })
    }
}

/// How the joint velocity is estimated from measured angles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VelocityFilterKind {
    /// The report's filter: raw difference averaged with the two previous filtered values.
    Average3,
    /// The raw backward difference.
    Raw,
}

/// `[controller]`: gains and limits of the control laws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// The control law the daemon starts with.
    pub kind: ControllerKind,
    /// Joint-space proportional gains (pd, pid, pid-ff, model-ff), N·m/rad.
    pub kp: PerJoint,
    /// Joint-space derivative gains, N·m·s/rad.
    pub kd: PerJoint,
    /// Joint-space integral gains, N·m/(rad·s).
    pub ki: PerJoint,
    /// The integral is reset to zero while |error| is at or above this, rad.
    pub integral_threshold_rad: f64,
    /// Torque saturation per joint, N·m.
    pub tau_max_nm: PerJoint,
    /// Feed-forward inertias J for pid-ff (τ += J·θ̈d), kg·m².
    pub ff_inertia: PerJoint,
    /// Computed torque's outer-loop proportional gains, 1/s².
    pub ctc_kp: PerJoint,
    /// Computed torque's outer-loop derivative gains, 1/s.
    pub ctc_kd: PerJoint,
    /// How the joint velocity is estimated.
    pub velocity_filter: VelocityFilterKind,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            kind: ControllerKind::PidFf,
            kp: [60.0; 3],
            kd: [2.0; 3],
            ki: [10.0; 3],
            integral_threshold_rad: 0.2,
            tau_max_nm: [5.0; 3],
            ff_inertia: [0.0167, 0.03, 0.0128],
            ctc_kp: [1600.0; 3],
            ctc_kd: [80.0; 3],
            velocity_filter: VelocityFilterKind::Average3,
        }
    }
}

/// How a trajectory's desired velocity and acceleration are obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DerivativeKind {
    /// The trajectory's exact derivatives.
    Exact,
    /// The report's three-point finite difference with step `delta_s`.
    ThreePoint,
}

/// `[trajectory]`: derivative method and the lead-in from rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrajectoryConfig {
    /// Exact derivatives or the report's three-point finite difference.
    pub derivatives: DerivativeKind,
    /// The three-point finite difference's step, s.
    pub delta_s: f64,
    /// Shortest lead-in from rest when a trajectory starts away from the arm, s.
    pub lead_in_min_s: f64,
    /// Peak joint speed the lead-in may ask for, rad/s.
    pub lead_in_max_speed_rad_s: f64,
}

impl Default for TrajectoryConfig {
    fn default() -> Self {
        Self {
            derivatives: DerivativeKind::Exact,
            delta_s: 0.005,
            lead_in_min_s: 1.0,
            lead_in_max_speed_rad_s: 1.0,
        }
    }
}

/// `[limits]`: soft joint limits, speed limits and the Cartesian safe volume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LimitsConfig {
    /// Soft joint limits, lower, rad.
    pub q_min_rad: PerJoint,
    /// Soft joint limits, upper, rad.
    pub q_max_rad: PerJoint,
    /// Joint speed limits, rad/s. The defaults are the peak speed of the fastest motion the
    /// torque limit allows over the largest accepted step (`daemon.max_step_rad`): a
    /// bang-bang move at the model's worst-case acceleration, rounded up (docs/daemon.md,
    /// "Speed limits"). A controller working as designed stays below them; a runaway does not.
    pub qd_max_rad_s: PerJoint,
    /// Share of `qd_max_rad_s` the daemon's own motion (moves, stops, jogging) plans to at
    /// most, in (0, 1]: `qd_max_rad_s` faults on the *measured* speed, so a planned motion
    /// keeps a margin below it for the tracking error (docs/daemon.md, "Motion limits").
    pub plan_speed_fraction: f64,
    /// Acceleration limits of the daemon's own motion, rad/s²: what half the torque limit
    /// gives at the worst pose within the soft limits, the joints accelerating together,
    /// rounded down (docs/daemon.md, "Motion limits").
    pub qdd_max_rad_s2: PerJoint,
    /// Jerk limits of the daemon's own motion, rad/s³: each joint's acceleration limit
    /// reached in 50 ms (docs/daemon.md, "Motion limits").
    pub qddd_max_rad_s3: PerJoint,
    /// Cartesian safe volume for Cartesian targets (a box in the base frame), lower corner, inches.
    pub safe_min_in: PerJoint,
    /// Cartesian safe volume, upper corner, inches.
    pub safe_max_in: PerJoint,
}

/// The shipped acceleration limits (`LimitsConfig::qdd_max_rad_s2`), rad/s².
const QDD_MAX: PerJoint = [85.0, 33.0, 98.0];

impl Default for LimitsConfig {
    fn default() -> Self {
        Self {
            q_min_rad: [-3.0, -1.0, -2.5],
            q_max_rad: [3.0, 4.0, 2.5],
            qd_max_rad_s: [14.0, 15.0, 19.0],
            plan_speed_fraction: 0.75,
            qdd_max_rad_s2: QDD_MAX,
            qddd_max_rad_s3: [QDD_MAX[0] * 20.0, QDD_MAX[1] * 20.0, QDD_MAX[2] * 20.0],
            safe_min_in: [0.0, -20.0, -5.0],
            safe_max_in: [20.0, 20.0, 20.0],
        }
    }
}

/// `[daemon]`: services, watchdogs and supervision of the running daemon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DaemonConfig {
    /// Prefix of every iceoryx2 service name.
    pub service_prefix: String,
    /// A setpoint stream older than this makes the daemon hold, ms.
    pub setpoint_timeout_ms: f64,
    /// Largest accepted step between consecutive setpoints (or from the held pose), rad.
    pub max_setpoint_jump_rad: f64,
    /// Slack beyond the soft joint limits before a measured angle faults, rad.
    pub joint_limit_margin_rad: f64,
    /// Rate of the diagnostics service, Hz.
    pub diagnostics_hz: f64,
    /// Time constant of the bumpless transfer after a controller or gain change, ms.
    pub bumpless_ms: f64,
    /// Longest move-to duration accepted, s.
    pub max_move_s: f64,
    /// Largest step input accepted by the `step` command, rad.
    pub max_step_rad: f64,
    /// A jog with no keep-alive (a new `jog` command) for this long stops (jerk-limited)
    /// and holds, ms; counted in whole cycles, as the setpoint timeout is.
    pub jog_timeout_ms: f64,
}

impl Default for DaemonConfig {
    fn default() -> Self {
        Self {
            service_prefix: "arm/".into(),
            setpoint_timeout_ms: 50.0,
            max_setpoint_jump_rad: 0.05,
            joint_limit_margin_rad: 0.05,
            diagnostics_hz: 10.0,
            bumpless_ms: 100.0,
            max_move_s: 60.0,
            max_step_rad: 0.6,
            jog_timeout_ms: 100.0,
        }
    }
}

/// `[rt]`: real-time scheduling of the control thread.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RtConfig {
    /// SCHED_FIFO priority 1..=99; 0 keeps the normal scheduler.
    pub priority: u8,
    /// CPU to pin the control thread to; -1 leaves it unpinned.
    pub cpu: i32,
    /// Lock all memory (mlockall) so the loop never page-faults.
    pub lock_memory: bool,
    /// Fail at start when priority, pinning or locking is not permitted (otherwise warn).
    pub required: bool,
    /// Hold the CPUs' wake-up latency at or below this many µs (`/dev/cpu_dma_latency`);
    /// -1 leaves the kernel's power management alone.
    pub cpu_dma_latency_us: i32,
}

impl Default for RtConfig {
    fn default() -> Self {
        Self {
            priority: 80,
            cpu: 1,
            lock_memory: true,
            required: false,
            cpu_dma_latency_us: 0,
        }
    }
}

/// `[serial]`: the link to the motor board when `plant.kind = "serial"`
/// (docs/serial-protocol.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SerialConfig {
    /// Device path, e.g. `/dev/ttyUSB0` (or the pseudo-terminal that `arm-vdev` prints).
    pub port: String,
    /// Line rate, baud (8N1).
    pub baud: u32,
    /// The handshake (Hello → Info, first sensor frame) must complete within this, ms.
    pub handshake_timeout_ms: f64,
    /// The link faults after this many consecutive cycles without a new measurement (a
    /// valid sensor frame with a later sample time), counted in cycles the loop ran.
    pub link_timeout_periods: u32,
    /// After the link is lost, reopen the port and handshake again (the daemon stays
    /// faulted until `reset`).
    pub reconnect: bool,
    /// Time between reconnection attempts, ms.
    pub reconnect_interval_ms: f64,
    /// The longest device command watchdog (Info `watchdog_ms`) armd accepts, ms: a device
    /// announcing a longer one is refused at connect (docs/serial-protocol.md §4), since it
    /// would keep applying the last torque that long after the host stopped.
    pub device_watchdog_max_ms: u32,
    /// Encoder counts per joint revolution; must equal what the device reports.
    pub encoder_counts_per_rev: [u32; 3],
    /// Joint angle at encoder count 0, rad (the device counts from the hanging pose).
    pub encoder_offset_rad: PerJoint,
    /// Torque per DAC count, N·m.
    pub torque_nm_per_count: PerJoint,
}

impl Default for SerialConfig {
    fn default() -> Self {
        Self {
            port: "/dev/ttyUSB0".into(),
            baud: 921_600,
            handshake_timeout_ms: 1000.0,
            link_timeout_periods: 20,
            reconnect: true,
            reconnect_interval_ms: 500.0,
            device_watchdog_max_ms: 100,
            encoder_counts_per_rev: [1 << 20; 3],
            encoder_offset_rad: [0.0, PI, FRAC_PI_2],
            torque_nm_per_count: [0.0002; 3],
        }
    }
}
