//! The harness of armd's fuzz targets: the daemon's own cycle ([`ControlLoop::cycle_observed`])
//! on the simulated plant over the in-memory bus (no iceoryx2), fed client payloads built
//! from raw bytes and checked between its steps.
//!
//! `Setpoint` and `Command` are `#[repr(C)]` structs of `u64`, `f64`, `u32` and `u8` fields
//! with no padding (ipc-types pins the layout): every bit pattern is a valid value, and the
//! daemon reads exactly such a pattern from shared memory. Codes are plain `u32`s that the
//! daemon decodes with `from_code`, so no enum or bool is ever read from client bytes.

#![deny(missing_docs)]

mod invariants;

use armd_core::model::ArmModel;
use armd_core::plant::SimPlant;
use armd_core::cycle::{ControlLoop, FixedHost, MemoryBus, Observer, Tick};
use armd_core::Joints;
use armd_config::Config;
use armd_ipc_types::{text, Command, CommandCode, Mode, Reply, Setpoint};
use invariants::Checker;

/// The bytes of one `Setpoint` as a client writes it into shared memory.
pub const SETPOINT_BYTES: usize = core::mem::size_of::<Setpoint>();
/// The bytes of one `Command` as a client writes it into shared memory.
pub const COMMAND_BYTES: usize = core::mem::size_of::<Command>();
const _: () = assert!(SETPOINT_BYTES == 88 && COMMAND_BYTES == 128);

/// Cycles one input may run at most (4 s of the daemon's time at 1 kHz), so one input takes
/// milliseconds.
const CYCLE_BUDGET: u64 = 4_000;
/// The daemon's first control token with the token seed the harness uses.
pub const TOKEN_SEED: u64 = 1;

/// The setpoint a client wrote into shared memory as these bytes.
pub fn setpoint_from(bytes: &[u8; SETPOINT_BYTES]) -> Setpoint {
    // SAFETY: 88 bytes in, an 88-byte repr(C) struct of u64/f64 out: no padding and no
    // invalid bit patterns; read_unaligned needs no alignment of the source.
    unsafe { core::ptr::read_unaligned(bytes.as_ptr().cast()) }
}

/// The command a client wrote into shared memory as these bytes.
pub fn command_from(bytes: &[u8; COMMAND_BYTES]) -> Command {
    // SAFETY: as `setpoint_from`: 128 bytes of u64/f64/u32/u8 fields, no padding.
    unsafe { core::ptr::read_unaligned(bytes.as_ptr().cast()) }
}

/// How many cycles a count byte stands for: mostly 0..=31 (one record per cycle, a flood, a
/// short gap), and for one byte value in eight 100..=3200 (a stream timing out, a move
/// finishing). Inputs stay short, so the fuzzer runs many of them.
pub fn cycles_of(b: u8) -> u64 {
    if b < 224 {
        u64::from(b % 32)
    } else {
        u64::from(b - 223) * 100
    }
}

/// Whether `ARMD_FUZZ_TRACE` is set: print every cycle and reply (to debug a finding).
fn trace() -> bool {
    static TRACE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *TRACE.get_or_init(|| std::env::var_os("ARMD_FUZZ_TRACE").is_some())
}

/// The daemon under test with what it has received but not yet handled.
pub struct Harness {
    daemon: ControlLoop<SimPlant>,
    check: Checker,
    k: u64,
    /// What arrived for the next cycle (its setpoint queue keeps the newest 16, as the
    /// daemon's does), and what the cycles published.
    bus: MemoryBus,
    pending: usize,
}

/// The checks, called by the cycle between its steps.
struct Steps<'a> {
    check: &'a mut Checker,
    before_command: String,
}

impl Observer<SimPlant> for Steps<'_> {
    fn after_sense(&mut self, d: &ControlLoop<SimPlant>) {
        self.check.after_sense(d);
    }
    fn before_setpoint(&mut self, d: &ControlLoop<SimPlant>) {
        self.check.before_step(d);
    }
    fn after_setpoint(&mut self, d: &ControlLoop<SimPlant>, sp: &Setpoint) {
        self.check.after_setpoint(d, sp);
    }
    fn before_command(&mut self, d: &ControlLoop<SimPlant>) {
        self.before_command = self.check.before_command(d);
    }
    fn after_command(&mut self, d: &ControlLoop<SimPlant>, cmd: &Command, reply: &Reply) {
        if trace() {
            let why = armd_ipc_types::text_str(&reply.message);
            eprintln!("command {} -> status {} {why}", cmd.code, reply.status);
        }
        let before = std::mem::take(&mut self.before_command);
        self.check.after_command(d, cmd, reply, before);
    }
    fn before_actuate(&mut self, d: &ControlLoop<SimPlant>) {
        self.check.before_step(d);
    }
}

impl Default for Harness {
    fn default() -> Self {
        Self::new()
    }
}

impl Harness {
    /// A daemon as `armd` starts it with the default configuration: simulated plant at the
    /// configured initial pose, disabled.
    pub fn new() -> Self {
        let cfg = Config::default();
        let q0 = Joints::from(cfg.plant.initial_q_rad);
        let plant = SimPlant::new(
            ArmModel::from_config(&cfg.model),
            &cfg.plant,
            cfg.period_s(),
            q0,
        );
        let daemon = ControlLoop::new(&cfg, plant, q0, TOKEN_SEED);
        Self {
            check: Checker::new(&cfg, &daemon),
            daemon,
            k: 0,
            bus: MemoryBus::new(),
            pending: 0,
        }
    }

    /// A daemon enabled, with control held by this process (token [`TOKEN_SEED`]) and law
    /// `controller` selected: the state in which setpoints are accepted.
    pub fn in_control(controller: u32) -> Self {
        let mut h = Self::new();
        let me = std::process::id();
        let mut select = command(CommandCode::SelectController, me);
        select.arg = controller;
        for cmd in [
            command(CommandCode::Enable, me),
            command(CommandCode::TakeControl, me),
            select,
        ] {
            h.command(cmd);
        }
        h.cycles(1);
        assert_eq!(h.daemon.supervisor().mode(), Mode::Hold);
        h
    }

    /// A setpoint arrives (handled in the next cycle, newest 16 kept).
    pub fn setpoint(&mut self, sp: Setpoint) {
        self.bus.send_setpoint(sp);
        self.pending += 1;
    }

    /// A command arrives (handled in the next cycle).
    pub fn command(&mut self, cmd: Command) {
        self.bus.send_command(cmd);
        self.pending += 1;
    }

    /// Whether the input has used up its cycles.
    pub fn exhausted(&self) -> bool {
        self.k >= CYCLE_BUDGET
    }

    /// Runs `n` cycles (the first handles what has arrived), checking every step.
    pub fn cycles(&mut self, n: u64) {
        for _ in 0..n {
            if self.exhausted() {
                return;
            }
            self.cycle();
        }
    }

    fn cycle(&mut self) {
        self.k += 1;
        // Some time after boot, as CLOCK_MONOTONIC would be; 1 kHz.
        let t_ns = 1_000_000_000 + self.k * 1_000_000;
        let tick = Tick {
            deadline_ns: t_ns,
            woke_ns: t_ns,
            latency_ns: 0,
            missed: 0,
        };
        let d = &mut self.daemon;
        self.check.begin_cycle(d);
        let mut steps = Steps {
            check: &mut self.check,
            before_command: String::new(),
        };
        d.cycle_observed(&mut self.bus, &FixedHost::default(), &tick, &mut steps);
        self.pending = 0;
        let mut events = invariants::EventTally::default();
        for e in self.bus.events.drain(..) {
            events.count(&e);
        }
        self.bus.replies.clear();
        self.bus.diagnostics.clear();
        let state = self.bus.states.pop().expect("every cycle publishes a state");
        self.bus.states.clear();
        self.check.after_cycle(d, &state, &events);
        if trace() {
            eprintln!(
                "cycle {}: {} faults {:#x} tau {:?} q {:?} q_des {:?} qd_des {:?}",
                self.k,
                d.supervisor().mode(),
                state.faults,
                state.tau,
                state.q,
                state.q_des,
                state.qd_des
            );
        }
    }

    /// Handles what is still pending, then checks the run's totals.
    pub fn finish(mut self) {
        if self.pending > 0 {
            self.k = self.k.min(CYCLE_BUDGET - 1);
            self.cycle();
        }
        self.check.finish(&self.daemon);
    }
}

/// A well-formed command from process `pid`.
pub fn command(code: CommandCode, pid: u32) -> Command {
    Command {
        code: code.code(),
        pid,
        name: text("fuzz"),
        ..Command::default()
    }
}

/// The `setpoint` target: the first byte picks the control law, then records of [cycles to
/// run after it][88 bytes of `Setpoint`], from the client in control. Setpoints with no
/// cycle between them arrive in one cycle, as a flood does.
pub fn run_setpoint(data: &[u8]) {
    let Some((&law, rest)) = data.split_first() else {
        return;
    };
    let mut h = Harness::in_control(u32::from(law % 6));
    for rec in rest.chunks_exact(1 + SETPOINT_BYTES) {
        h.setpoint(setpoint_from(rec[1..].try_into().unwrap()));
        h.cycles(cycles_of(rec[0]));
        if h.exhausted() {
            break;
        }
    }
    h.finish();
}

/// The `command` target: records of [cycles to run after it][128 bytes of `Command`] to a
/// freshly started daemon. Commands with no cycle between them are handled in one cycle.
pub fn run_command(data: &[u8]) {
    let mut h = Harness::new();
    for rec in data.chunks_exact(1 + COMMAND_BYTES) {
        h.command(command_from(rec[1..].try_into().unwrap()));
        h.cycles(cycles_of(rec[0]));
        if h.exhausted() {
            break;
        }
    }
    h.finish();
}

/// The `session` target: setpoints and commands interleaved, to a freshly started daemon:
/// records of [kind: even = setpoint, odd = command][cycles to run after it][payload].
pub fn run_session(data: &[u8]) {
    let mut h = Harness::new();
    let mut rest = data;
    while let [kind, cycles, tail @ ..] = rest {
        let size = if kind % 2 == 0 {
            SETPOINT_BYTES
        } else {
            COMMAND_BYTES
        };
        let Some(payload) = tail.get(..size) else {
            break;
        };
        if size == SETPOINT_BYTES {
            h.setpoint(setpoint_from(payload.try_into().unwrap()));
        } else {
            h.command(command_from(payload.try_into().unwrap()));
        }
        h.cycles(cycles_of(*cycles));
        if h.exhausted() {
            break;
        }
        rest = &tail[size..];
    }
    h.finish();
}
