//! The real-time thread: creates the services, applies the real-time settings, then runs
//! the loop until shutdown is requested.

use super::Failure;
use crate::plant::SerialPlant;
use crate::rt::{ShutdownFlag, SystemHost};
use crate::services::{ServiceError, Services};
use armd_config::{Config, PlantKind};
use armd_core::cycle::ControlLoop;
use armd_core::model::ArmModel;
use armd_core::plant::{Plant, SimPlant};
use armd_core::Joints;
use armd_rt::{self as rt, Ticker};
use std::sync::atomic::AtomicU64;
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;

/// The running control thread.
pub struct ControlThread {
    handle: JoinHandle<Result<(), Failure>>,
    pub heartbeat: Arc<AtomicU64>,
}

impl ControlThread {
    pub fn is_finished(&self) -> bool {
        self.handle.is_finished()
    }

    pub fn join(self) -> Result<(), Failure> {
        self.handle
            .join()
            .unwrap_or_else(|_| Err(Failure::Runtime("the control thread panicked".into())))
    }
}

fn rt_settings(cfg: &Config) -> rt::RtSettings {
    rt::RtSettings {
        priority: cfg.rt.priority,
        cpu: usize::try_from(cfg.rt.cpu).ok(),
        lock_memory: cfg.rt.lock_memory,
        required: cfg.rt.required,
    }
}

/// The command relay's SCHED_FIFO priority: below the loop's (which preempts it), above the
/// machine's other programs, so that a command (an e-stop) reaches the loop within the
/// relay's poll however busy the machine; none when the loop itself runs unprivileged.
fn relay_priority(cfg: &Config) -> Option<u8> {
    (cfg.rt.priority > 0).then(|| cfg.rt.priority.saturating_sub(10).max(1))
}

/// Starts the thread and waits until its loop runs (or setup fails).
pub fn spawn(cfg: Config, shutdown: ShutdownFlag) -> Result<ControlThread, Failure> {
    let (ready_tx, ready_rx) = mpsc::channel::<Result<Arc<AtomicU64>, Failure>>();
    let handle = std::thread::Builder::new()
        .name("armd-rt".into())
        .spawn(move || body(&cfg, &shutdown, ready_tx))
        .map_err(|e| Failure::Runtime(format!("cannot start the control thread: {e}")))?;
    match ready_rx.recv_timeout(Duration::from_secs(10)) {
        Ok(Ok(heartbeat)) => Ok(ControlThread { handle, heartbeat }),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(Failure::Runtime(
            "the control thread did not start within 10 s".into(),
        )),
    }
}

type Ready = mpsc::Sender<Result<Arc<AtomicU64>, Failure>>;

fn body(cfg: &Config, shutdown: &ShutdownFlag, ready: Ready) -> Result<(), Failure> {
    // A setup failure goes to the waiting `spawn` (which exits with its code), not out of
    // this thread.
    let (mut services, plant, _latency) = match prepare(cfg) {
        Ok(ready_to_run) => ready_to_run,
        Err(failure) => {
            let _ = ready.send(Err(failure));
            return Ok(());
        }
    };
    match plant {
        AnyPlant::Sim(p, q0) => run(cfg, &mut services, shutdown, ready, *p, q0),
        AnyPlant::Serial(p, q0) => run(cfg, &mut services, shutdown, ready, *p, q0),
    }
}

/// Everything the loop needs, in order: the services, the plant, the real-time settings,
/// the stack prefaulted, the CPU latency held.
fn prepare(cfg: &Config) -> Result<(Services, AnyPlant, Option<rt::CpuLatencyGuard>), Failure> {
    let mut services = Services::create_with(&cfg.daemon.service_prefix, relay_priority(cfg))
        .map_err(|e| match e {
            ServiceError::AlreadyRunning { .. } => Failure::AlreadyRunning(e.to_string()),
            other => Failure::Runtime(other.to_string()),
        })?;
    services
        .publish_limits(&armd_core::supervisor::Limits::published(cfg))
        .map_err(|e| Failure::Runtime(e.to_string()))?;
    // The plant before the real-time settings: the serial helper thread must not inherit
    // SCHED_FIFO and the CPU pinning.
    let plant = open_plant(cfg)?;
    // Exit 2 like a bad configuration: a missing capability or CPU is not cured by a
    // restart, so the unit must not loop on it (docs/faults.md).
    let report = rt::setup::apply(&rt_settings(cfg)).map_err(|e| {
        Failure::Config(format!("real-time setup failed (rt.required = true): {e}"))
    })?;
    for w in report.warnings() {
        tracing::warn!("{w}");
    }
    rt::prefault_stack();
    let latency = hold_latency(cfg)?;
    Ok((services, plant, latency))
}

enum AnyPlant {
    Sim(Box<SimPlant>, Joints),
    Serial(Box<SerialPlant>, Joints),
}

/// The configured plant and the pose the loop starts from (the device's first reading on
/// the serial link).
fn open_plant(cfg: &Config) -> Result<AnyPlant, Failure> {
    match cfg.plant.kind {
        PlantKind::Sim => {
            let q0 = Joints::from(cfg.plant.initial_q_rad);
            let model = ArmModel::from_config(&cfg.model);
            let plant = SimPlant::new(model, &cfg.plant, cfg.period_s(), q0);
            Ok(AnyPlant::Sim(Box::new(plant), q0))
        }
        PlantKind::Serial => {
            let plant = SerialPlant::open(&cfg.serial, cfg.period_s()).map_err(|e| match e {
                // Retrying cannot fix these: exit 2, which systemd does not restart.
                e if e.is_refusal() => Failure::Config(e.to_string()),
                _ => Failure::Runtime(e.to_string()),
            })?;
            let i = plant.info();
            tracing::info!(
                "serial device on {}: protocol v{}, device id {}, firmware {:#06x}, {} Hz, \
                 device watchdog {} ms, encoder counts/rev {:?}",
                cfg.serial.port,
                armd_serial_proto::Version(i.protocol_version),
                i.device_id,
                i.firmware_version,
                i.rate_hz,
                i.watchdog_ms,
                i.counts_per_rev
            );
            let q0 = plant.q();
            Ok(AnyPlant::Serial(Box::new(plant), q0))
        }
    }
}

/// Runs the loop on `plant` until shutdown is requested.
fn run<P: Plant>(
    cfg: &Config,
    services: &mut Services,
    shutdown: &ShutdownFlag,
    ready: Ready,
    plant: P,
    q0: Joints,
) -> Result<(), Failure> {
    let mut daemon = ControlLoop::new(cfg, plant, q0, rt::now_ns());
    let _ = ready.send(Ok(daemon.heartbeat()));
    let mut ticker = Ticker::new(cfg.period_ns(), rt::now_ns());
    while !shutdown.requested() {
        let tick = ticker.wait();
        daemon.cycle(services, &SystemHost, &tick);
    }
    // On the grid like every cycle: torque drops to zero where the next cycle would have
    // written it.
    let tick = ticker.wait();
    daemon.shut_down(services, &tick);
    Ok(())
}

/// Holds `rt.cpu_dma_latency_us` for the loop's lifetime; where not permitted, warns once
/// (or fails with `rt.required`).
fn hold_latency(cfg: &Config) -> Result<Option<rt::CpuLatencyGuard>, Failure> {
    let Ok(us) = u32::try_from(cfg.rt.cpu_dma_latency_us) else {
        return Ok(None);
    };
    match rt::hold_cpu_latency(us) {
        Ok(guard) => Ok(Some(guard)),
        Err(e) if cfg.rt.required => Err(Failure::Config(format!(
            "cannot hold /dev/cpu_dma_latency at {us} µs (rt.required = true): {e}"
        ))),
        Err(e) => {
            tracing::warn!("cannot hold /dev/cpu_dma_latency at {us} µs ({e}); wake-ups from idle will be slower");
            Ok(None)
        }
    }
}
