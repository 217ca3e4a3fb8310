//! The real-time cycle: read plant → estimate velocity → newest valid setpoint and
//! commands → supervisor → controller → saturate → write plant → publish.
//!
//! [`ControlLoop::cycle`] is the whole per-tick work and allocates nothing in steady state (the
//! `runloop_allocates_nothing` test proves it), command cycles included: the daemon's
//! bus takes commands from a queue filled by its command relay thread.

pub mod bus;
mod commands;
pub mod memory;
pub mod observe;
mod publish;

pub use bus::{Bus, FixedHost, Host, Tick};
pub use memory::MemoryBus;
pub use observe::{Observer, Unobserved};

use crate::control::{ControlCore, ControlOutput};
use crate::model::{ArmModel, Kinematics};
use crate::plant::{Plant, PlantError};
use crate::supervisor::{Limits, SetpointIn, Supervisor};
use crate::timing::Histogram;
use crate::traj::Setpoint;
use crate::Joints;
use armd_config::Config;
use armd_ipc_types::Mode;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// How far (in periods) a measurement's interval may be from one period and still be on
/// the grid: a device's clock jitters by microseconds; a late frame is a whole period off.
const OFF_GRID_TOLERANCE: f64 = 0.1;

/// Counters of the command service.
#[derive(Debug, Clone, Copy, Default)]
pub struct CommandCounters {
    /// Commands executed.
    pub ok: u64,
    /// Commands refused (any reply status but ok).
    pub refused: u64,
}

/// What the cycle could not pass on over shared memory, counted rather than fatal.
#[derive(Debug, Clone, Copy, Default)]
pub struct IpcCounters {
    /// Cycles that found the setpoint queue full (older setpoints may have been dropped).
    pub setpoint_queue_full: u64,
    /// State, event and diagnostics samples that could not be published.
    pub publish_failed: u64,
}

/// The control loop: the plant, the control core and the supervisor, and what the cycle
/// keeps between ticks. [`ControlLoop::cycle`] is one tick.
pub struct ControlLoop<P> {
    plant: P,
    core: ControlCore,
    sup: Supervisor,
    kin: Kinematics,
    /// The last measured angles (reused when a read fails).
    q: Joints,
    qd: Joints,
    /// What the controller followed last cycle (move-to and hold start from it).
    des: Setpoint,
    out: ControlOutput,
    was_enabled: bool,
    at_limit: u32,
    /// This cycle's measurement is not one new sample one period after the previous one
    /// (`flag::SAMPLE_OFF_GRID`).
    off_grid: bool,
    seq: u64,
    overruns: u64,
    last_cycle_ns: u64,
    last_cycle_cpu_ns: u64,
    latency: Histogram,
    cycle_time: Histogram,
    cycle_cpu: Histogram,
    commands: CommandCounters,
    ipc: IpcCounters,
    event_seq: u64,
    diag_every: u64,
    heartbeat: Arc<AtomicU64>,
}

impl<P: Plant> ControlLoop<P> {
    /// A daemon in `Disabled` driving `plant`, which starts at `q0`.
    pub fn new(cfg: &Config, plant: P, q0: Joints, token_seed: u64) -> Self {
        let model = ArmModel::from_config(&cfg.model);
        let kin = Kinematics::new(cfg.model.link_length_in);
        let dt = cfg.period_s();
        let core = ControlCore::new(cfg.controller.kind, &cfg.controller, model, dt, q0)
            .with_bumpless(cfg.daemon.bumpless_ms * 1e-3);
        let rate = f64::from(cfg.loop_.rate_hz);
        Self {
            plant,
            core,
            sup: Supervisor::new(Limits::from_config(cfg), kin, q0, token_seed),
            kin,
            q: q0,
            qd: Joints::zeros(),
            des: Setpoint::rest(q0),
            out: ControlOutput {
                qd_est: Joints::zeros(),
                tau: Joints::zeros(),
                saturated: [false; 3],
            },
            was_enabled: false,
            at_limit: 0,
            off_grid: false,
            seq: 0,
            overruns: 0,
            last_cycle_ns: 0,
            last_cycle_cpu_ns: 0,
            latency: Histogram::default(),
            cycle_time: Histogram::default(),
            cycle_cpu: Histogram::default(),
            commands: CommandCounters::default(),
            ipc: IpcCounters::default(),
            event_seq: 0,
            diag_every: ((rate / cfg.daemon.diagnostics_hz).round() as u64).max(1),
            heartbeat: Arc::new(AtomicU64::new(0)),
        }
    }

    /// Cycles completed so far, shared with the housekeeping thread (watchdog pings).
    pub fn heartbeat(&self) -> Arc<AtomicU64> {
        Arc::clone(&self.heartbeat)
    }

    /// Everything a command may change (mode, targets, holder, events, controller and
    /// gains), as text: equal before and after a refused command. Allocates: for checks,
    /// not for the cycle.
    pub fn decision_state(&self) -> String {
        format!("{:?} {:?}", self.sup, self.core)
    }

    /// The supervisor: mode, faults, holder, limits, counters.
    pub fn supervisor(&self) -> &Supervisor {
        &self.sup
    }

    /// The plant the loop drives.
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// The last cycle's control output: velocity estimate, torque, saturation.
    pub fn output(&self) -> &ControlOutput {
        &self.out
    }

    /// What the controller followed in the last cycle.
    pub fn desired(&self) -> &Setpoint {
        &self.des
    }

    /// Real-time: one control cycle for `tick` over `bus`, timed on `host`'s clocks.
    /// Returns the commanded torque.
    pub fn cycle(&mut self, bus: &mut impl Bus, host: &impl Host, tick: &Tick) -> Joints {
        self.cycle_observed(bus, host, tick, &mut Unobserved)
    }

    /// [`ControlLoop::cycle`] with `obs`'s hooks called between the steps.
    pub fn cycle_observed(
        &mut self,
        bus: &mut impl Bus,
        host: &impl Host,
        tick: &Tick,
        obs: &mut impl Observer<P>,
    ) -> Joints {
        let start = host.now_ns();
        let cpu_start = host.thread_cpu_ns();
        let t = self.sense(tick);
        obs.after_sense(self);
        let full = bus.drain_setpoints(|sp| {
            obs.before_setpoint(self);
            self.offer(t, sp);
            obs.after_setpoint(self, sp);
        });
        if full {
            self.ipc.setpoint_queue_full += 1;
        }
        // Rejections are counted by the supervisor and published in diagnostics.
        bus.drain_points(|p| {
            let _ = self.sup.offer_point(t, p);
        });
        bus.handle_commands(|cmd| {
            obs.before_command(self);
            let reply = self.dispatch(cmd, t, host);
            obs.after_command(self, cmd, &reply);
            reply
        });
        obs.before_actuate(self);
        self.actuate(t);
        self.publish(bus, tick);
        self.seq += 1;
        self.heartbeat.store(self.seq, Ordering::Release);
        self.last_cycle_ns = host.now_ns().saturating_sub(start);
        self.last_cycle_cpu_ns = host.thread_cpu_ns().saturating_sub(cpu_start);
        self.cycle_time.record(self.last_cycle_ns);
        self.cycle_cpu.record(self.last_cycle_cpu_ns);
        self.out.tau
    }

    /// The cycle's first part: read the plant, estimate velocity, check the limits.
    /// Returns the cycle's time, ns.
    fn sense(&mut self, tick: &Tick) -> u64 {
        let t = tick.deadline_ns;
        self.overruns += tick.missed;
        self.latency.record(tick.latency_ns);
        self.plant.elapse(tick.missed);
        let mut periods = (1 + tick.missed) as f64;
        match self.plant.read() {
            Ok(r) => {
                self.q = r.q;
                periods = r.periods.unwrap_or(periods);
            }
            Err(e) => self.plant_failed(t, e),
        }
        // A serial frame that arrives late repeats the previous reading, and the next one
        // then carries two periods of motion (or more after a stalled pty): dividing that
        // by one period faked over-speed faults. The estimate moves only with a new
        // measurement, over the time that really separates the two (on the serial link the
        // device's own clock says how long).
        if periods > 0.0 {
            self.qd = self.core.estimate_over(&self.q, periods);
        }
        // Said in the state, so that a consumer differentiating the logged q (armctl
        // identify) can leave out the rows that are not on the period grid.
        self.off_grid = (periods - 1.0).abs() > OFF_GRID_TOLERANCE;
        self.at_limit = self.sup.check_state(t, &self.q, &self.qd);
        t
    }

    /// One received setpoint, as the client wrote it into shared memory.
    fn offer(&mut self, t: u64, sp: &armd_ipc_types::Setpoint) {
        let sp = SetpointIn {
            token: sp.token,
            seq: sp.seq,
            setpoint: Setpoint {
                q: sp.q.into(),
                qd: sp.qd.into(),
                qdd: sp.qdd.into(),
            },
        };
        // Rejections are counted by the supervisor and published in diagnostics.
        let _ = self.sup.offer_setpoint(t, &sp);
    }

    /// After setpoints and commands: control law, saturation, write to the plant.
    fn actuate(&mut self, t: u64) {
        self.control(t);
        if let Err(e) = self.plant.write(&self.out.tau, self.sup.enabled()) {
            self.plant_failed(t, e);
        }
    }

    /// A plant error faults the daemon (zero torque from the next step on); a hardware
    /// e-stop latches the e-stop, as the command does.
    fn plant_failed(&mut self, t: u64, e: PlantError) {
        if e == PlantError::HardwareEStop {
            if self.sup.mode() != Mode::EStopped {
                self.sup.estop(t);
            }
        } else {
            self.sup.fault(t, e.fault_bits());
        }
    }

    fn control(&mut self, t: u64) {
        match self.sup.desired(t) {
            Some(des) => {
                if !self.was_enabled {
                    // From zero torque: integrators and transfer offsets start afresh.
                    self.core.reset();
                }
                self.was_enabled = true;
                self.des = des;
                self.out = self.core.control(&self.q, &self.qd, &des);
            }
            None => self.let_go(),
        }
    }

    /// Zero torque, the desired state at rest where the arm is: not controlling.
    fn let_go(&mut self) {
        self.was_enabled = false;
        self.des = Setpoint::rest(self.q);
        self.out = ControlOutput {
            qd_est: self.qd,
            tau: Joints::zeros(),
            saturated: [false; 3],
        };
    }

    /// The last cycle before exit, on the grid deadline `tick`: zero torque, `Disabled`
    /// (latched modes stay as they are, already at zero torque), and a last state that
    /// shows it, so a subscriber sees the arm let go before the publisher disappears.
    /// Setpoints and commands are left unread: nothing may re-enable the arm now.
    pub fn shut_down(&mut self, bus: &mut impl Bus, tick: &Tick) {
        let t = tick.deadline_ns;
        // Zero torque first; a failing link can do no more than that anyway.
        let _ = self.plant.write(&Joints::zeros(), false);
        self.overruns += tick.missed;
        let _ = self.sup.disable(t);
        self.let_go();
        self.sup.events.push(
            t,
            armd_ipc_types::EventKind::ShuttingDown,
            self.sup.mode(),
            self.sup.faults(),
            0,
        );
        self.publish(bus, tick);
        self.seq += 1;
        self.heartbeat.store(self.seq, Ordering::Release);
    }
}

#[cfg(test)]
mod enable_tests;
#[cfg(test)]
mod tests;
