//! The supervisor: operating mode, limits, watchdogs and who holds control. It decides each
//! cycle what the controller should follow, or that torque must be zero.
//!
//! Pure logic on the loop's monotonic time in nanoseconds: no I/O, no allocation, so the
//! whole safety behaviour is unit-tested without a clock or a plant.

mod buffer;
mod events;
mod jog;
mod motion;
mod refusal;
mod setpoints;
mod trajectory;
mod volume;

pub use buffer::Point as TrajPoint;
pub use buffer::CAPACITY as TRAJ_CAPACITY;
pub use events::{EventQueue, PendingEvent};
pub use motion::Pace;
pub use refusal::Refusal;
pub use setpoints::SetpointIn;
pub use trajectory::{path_within_limits, TrajCounters, TrajStatus};
pub(crate) use volume::in_box;
pub use volume::{SafeVolumeWatch, TipInVolume};

use buffer::TrajBuffer;
use motion::MotionKind;

use crate::model::Kinematics;
use crate::traj::{Generator, Motion, MotionLimits, Setpoint};
use crate::{Cartesian, Joints};
use armd_config::Config;
use armd_ipc_types::{fault, EventKind, Mode, PointRejection, SetpointRejection};

/// Limits and timeouts, taken from the configuration once.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Lower soft joint limits, rad.
    pub q_min: Joints,
    /// Upper soft joint limits, rad.
    pub q_max: Joints,
    /// Joint speed limits (on |q̇|), rad/s.
    pub qd_max: Joints,
    /// The limits of the daemon's own motion (moves, stops, jogging): speed (a share of
    /// `qd_max`), acceleration and jerk.
    pub motion: MotionLimits,
    /// The control period, s.
    pub period_s: f64,
    /// Slack beyond the soft joint limits before a measured angle faults, rad.
    pub margin_rad: f64,
    /// Lower corner of the Cartesian safe volume of the tip, inches.
    pub safe_min_in: Cartesian,
    /// Upper corner of the Cartesian safe volume of the tip, inches.
    pub safe_max_in: Cartesian,
    /// Cycles without a new setpoint after which tracking falls back to hold.
    pub setpoint_timeout_cycles: u64,
    /// Largest accepted step of any joint between consecutive setpoints (or from the held
    /// pose), rad.
    pub max_jump_rad: f64,
    /// Longest move-to duration accepted, s.
    pub max_move_s: f64,
    /// Largest step input accepted by `step`, rad.
    pub max_step_rad: f64,
    /// Cycles without a `jog` after which a jog stops.
    pub jog_timeout_cycles: u64,
}

impl Limits {
    /// Reads them from `cfg`; the setpoint timeout is rounded up to whole cycles.
    pub fn from_config(cfg: &Config) -> Self {
        let l = &cfg.limits;
        Self {
            q_min: l.q_min_rad.into(),
            q_max: l.q_max_rad.into(),
            qd_max: l.qd_max_rad_s.into(),
            motion: MotionLimits {
                qd: Joints::from(l.qd_max_rad_s) * l.plan_speed_fraction,
                qdd: l.qdd_max_rad_s2.into(),
                qddd: l.qddd_max_rad_s3.into(),
            },
            period_s: cfg.period_s(),
            margin_rad: cfg.daemon.joint_limit_margin_rad,
            safe_min_in: l.safe_min_in.into(),
            safe_max_in: l.safe_max_in.into(),
            setpoint_timeout_cycles: (cfg.daemon.setpoint_timeout_ms
                * 1e-3
                * f64::from(cfg.loop_.rate_hz))
            .ceil() as u64,
            max_jump_rad: cfg.daemon.max_setpoint_jump_rad,
            max_move_s: cfg.daemon.max_move_s,
            max_step_rad: cfg.daemon.max_step_rad,
            jog_timeout_cycles: (cfg.daemon.jog_timeout_ms * 1e-3 * f64::from(cfg.loop_.rate_hz))
                .ceil() as u64,
        }
    }

    /// What the daemon publishes on its `limits` service: these limits as the supervisor
    /// applies them (the setpoint timeout as the whole cycles it counts), with the torque
    /// saturation and the rate of `cfg`.
    pub fn published(cfg: &Config) -> armd_ipc_types::Limits {
        let l = Self::from_config(cfg);
        let rate = cfg.loop_.rate_hz;
        armd_ipc_types::Limits {
            q_min_rad: l.q_min.into(),
            q_max_rad: l.q_max.into(),
            qd_max_rad_s: l.qd_max.into(),
            qdd_max_rad_s2: l.motion.qdd.into(),
            qddd_max_rad_s3: l.motion.qddd.into(),
            plan_speed_fraction: cfg.limits.plan_speed_fraction,
            tau_max_nm: cfg.controller.tau_max_nm,
            safe_min_in: l.safe_min_in.into(),
            safe_max_in: l.safe_max_in.into(),
            joint_limit_margin_rad: l.margin_rad,
            max_setpoint_jump_rad: l.max_jump_rad,
            max_step_rad: l.max_step_rad,
            max_move_s: l.max_move_s,
            setpoint_timeout_ms: l.setpoint_timeout_cycles as f64 * 1e3 / f64::from(rate),
            jog_timeout_ms: l.jog_timeout_cycles as f64 * 1e3 / f64::from(rate),
            rate_hz: rate,
            protocol_version: armd_ipc_types::PROTOCOL_VERSION,
        }
    }

    /// The limits a daemon published (`published`'s inverse), so that a client checks a
    /// plan by the running daemon's limits, whatever configuration it was given.
    pub fn from_published(l: &armd_ipc_types::Limits) -> Self {
        let rate = f64::from(l.rate_hz.max(1));
        Self {
            q_min: l.q_min_rad.into(),
            q_max: l.q_max_rad.into(),
            qd_max: l.qd_max_rad_s.into(),
            motion: MotionLimits {
                qd: Joints::from(l.qd_max_rad_s) * l.plan_speed_fraction,
                qdd: l.qdd_max_rad_s2.into(),
                qddd: l.qddd_max_rad_s3.into(),
            },
            period_s: 1.0 / rate,
            margin_rad: l.joint_limit_margin_rad,
            safe_min_in: l.safe_min_in.into(),
            safe_max_in: l.safe_max_in.into(),
            setpoint_timeout_cycles: (l.setpoint_timeout_ms * 1e-3 * rate).round() as u64,
            max_jump_rad: l.max_setpoint_jump_rad,
            max_move_s: l.max_move_s,
            max_step_rad: l.max_step_rad,
            jog_timeout_cycles: (l.jog_timeout_ms * 1e-3 * rate).round() as u64,
        }
    }

    /// The first limit a desired state breaks, in the order the daemon checks them
    /// (finite, soft joint limits, speed limits; joint by joint within each): the one home
    /// of these checks, for streamed setpoints, buffered points and clients that check a
    /// plan before sending it (arm-traj).
    pub fn check_state(&self, s: &Setpoint) -> Result<(), Violation> {
        Self::check_finite(s)?;
        self.check_within(s)
    }

    /// Whether every value of `s` is finite.
    pub fn check_finite(s: &Setpoint) -> Result<(), Violation> {
        match (0..3).find(|&j| ![s.q[j], s.qd[j], s.qdd[j]].iter().all(|v| v.is_finite())) {
            Some(joint) => Err(Violation::NonFinite { joint }),
            None => Ok(()),
        }
    }

    /// Whether `s` is within the soft joint limits and the speed limits.
    pub fn check_within(&self, s: &Setpoint) -> Result<(), Violation> {
        if let Some(joint) = (0..3).find(|&j| !(self.q_min[j]..=self.q_max[j]).contains(&s.q[j])) {
            return Err(Violation::OutsideJointLimits {
                joint,
                q: s.q[joint],
            });
        }
        if let Some(joint) = (0..3).find(|&j| s.qd[j].abs() > self.qd_max[j]) {
            return Err(Violation::OverSpeed {
                joint,
                qd: s.qd[joint],
            });
        }
        Ok(())
    }

    /// Whether `q` is within the soft joint limits.
    pub fn within_joint_limits(&self, q: &Joints) -> bool {
        (0..3).all(|i| q[i] >= self.q_min[i] && q[i] <= self.q_max[i])
    }

    /// Whether `p` is inside the Cartesian safe volume (its boundary included). A path's
    /// tips go through [`Limits::safe_volume_watch`], the rule's one home.
    pub fn within_safe_volume(&self, p: &Cartesian) -> bool {
        volume::in_box(&self.safe_min_in, &self.safe_max_in, p)
    }
}

/// A limit a desired state breaks ([`Limits::check_state`]); `joint` is 0-based.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Violation {
    /// A position, speed or acceleration of the joint is NaN or infinite.
    NonFinite {
        /// The joint, 0-based.
        joint: usize,
    },
    /// The joint's angle is outside its soft limits.
    OutsideJointLimits {
        /// The joint, 0-based.
        joint: usize,
        /// Its angle, rad.
        q: f64,
    },
    /// The joint's speed is over its limit.
    OverSpeed {
        /// The joint, 0-based.
        joint: usize,
        /// Its speed, rad/s.
        qd: f64,
    },
}

/// The client that holds control.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Holder {
    /// Token granted by `take_control`; the holder's commands, setpoints and points carry it.
    pub token: u64,
    /// The client's process id, checked to release the control of a client that died.
    pub pid: u32,
    /// The client's name, NUL-padded UTF-8.
    pub name: [u8; 32],
}

/// Counters published in diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Streamed setpoints accepted.
    pub setpoints_accepted: u64,
    /// Streamed setpoints rejected, element `i` for `SetpointRejection` code `i`.
    pub setpoints_rejected: [u64; SetpointRejection::COUNT],
    /// Setpoint streams that went stale (tracking fell back to hold).
    pub setpoint_timeouts: u64,
}

impl Counters {
    /// Setpoints rejected, all reasons.
    pub fn setpoints_rejected_total(&self) -> u64 {
        self.setpoints_rejected.iter().sum()
    }
}

/// Mode, targets, control ownership and the safety checks.
#[derive(Debug, Clone)]
pub struct Supervisor {
    limits: Limits,
    kinematics: Kinematics,
    mode: Mode,
    faults: u32,
    /// Pose held in `Hold` (and the fallback of `Tracking` and `Moving`).
    hold: Joints,
    /// The daemon's own motion (Moving), when one is under way, and its plan.
    motion_kind: Option<MotionKind>,
    motion: Motion,
    /// The generator, and where it plans before a plan is accepted (so a refused plan
    /// never changes the motion under way); storage made once, reused by every plan.
    gen: Generator,
    scratch: Motion,
    /// Where a jog's look-ahead plans its stop each cycle (jog.rs).
    probe: Motion,
    /// Cycles since the last `jog`, and whether the jog's tip has entered the safe volume.
    jog_age: u64,
    jog_entered: bool,
    /// The optimum of the last move refused as shorter than it, s.
    optimum_s: f64,
    /// The newest accepted setpoint and how many cycles ago it arrived.
    last_setpoint: Option<(SetpointIn, u64)>,
    holder: Option<Holder>,
    next_token: u64,
    /// When each setpoint rejection reason was last reported as an event.
    rejection_reported_ns: [Option<u64>; SetpointRejection::COUNT],
    /// The buffered trajectory of the holder, and the stop when it ran dry.
    buffer: TrajBuffer,
    stopping: bool,
    stop: Motion,
    /// Seq of the newest trajectory point from the holder, and of the newest accepted.
    point_seq_seen: u64,
    point_seq_accepted: u64,
    point_rejection_reported_ns: [Option<u64>; PointRejection::COUNT],
    /// What `desired` returned last (where a takeover's stop starts), and for which cycle.
    last_des: Setpoint,
    last_des_ns: u64,
    traj: TrajCounters,
    /// Setpoint counters since start, published in diagnostics.
    pub counters: Counters,
    /// Events raised and not yet published; the loop drains it every cycle.
    pub events: EventQueue,
}

impl Supervisor {
    /// A supervisor in `Disabled`, with `hold` as the initial pose.
    pub fn new(limits: Limits, kinematics: Kinematics, hold: Joints, token_seed: u64) -> Self {
        Self {
            limits,
            kinematics,
            mode: Mode::Disabled,
            faults: 0,
            hold,
            motion_kind: None,
            motion: Motion::default(),
            gen: Generator::new(limits.period_s),
            scratch: Motion::default(),
            probe: Motion::default(),
            jog_age: 0,
            jog_entered: false,
            optimum_s: 0.0,
            last_setpoint: None,
            holder: None,
            // Tokens differ between daemon runs so a stale client cannot reuse an old one.
            next_token: token_seed | 1,
            rejection_reported_ns: [None; SetpointRejection::COUNT],
            buffer: TrajBuffer::default(),
            stopping: false,
            stop: Motion::default(),
            point_seq_seen: 0,
            point_seq_accepted: 0,
            point_rejection_reported_ns: [None; PointRejection::COUNT],
            last_des: Setpoint::rest(hold),
            last_des_ns: 0,
            traj: TrajCounters::default(),
            counters: Counters::default(),
            events: EventQueue::default(),
        }
    }

    /// The operating mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The latched fault bits (`armd_ipc_types::fault`), 0 when none.
    pub fn faults(&self) -> u32 {
        self.faults
    }

    /// The client holding control, if any.
    pub fn holder(&self) -> Option<&Holder> {
        self.holder.as_ref()
    }

    /// The limits and timeouts enforced.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Whether the current mode commands torque.
    pub fn enabled(&self) -> bool {
        matches!(self.mode, Mode::Hold | Mode::Tracking | Mode::Moving)
    }

    /// Refuses while a fault or e-stop is latched: until `reset`, nothing but status and
    /// control ownership changes, so the state at the fault stays as it was for inspection.
    pub fn refuse_if_latched(&self) -> Result<(), Refusal> {
        match self.mode {
            Mode::Faulted | Mode::EStopped => Err(Refusal::Latched),
            _ => Ok(()),
        }
    }

    fn set_mode(&mut self, now_ns: u64, mode: Mode) {
        if mode != Mode::Tracking {
            // Whatever ends tracking ends the buffered trajectory with it.
            self.buffer.clear();
            self.stopping = false;
        }
        if mode != self.mode {
            self.mode = mode;
            self.events
                .push(now_ns, EventKind::ModeChanged, mode, self.faults, 0);
        }
    }

    /// Latches `bits` and drops to `Faulted` (unless e-stopped, which stays). Real-time safe.
    pub fn fault(&mut self, now_ns: u64, bits: u32) {
        if self.faults & bits == bits && matches!(self.mode, Mode::Faulted | Mode::EStopped) {
            return;
        }
        self.faults |= bits;
        self.motion_kind = None;
        // Before the mode change, carrying the mode the fault was raised in: a client learns
        // what the arm was doing, then (`mode changed`) what it does now.
        self.events
            .push(now_ns, EventKind::Fault, self.mode, self.faults, bits);
        if self.mode != Mode::EStopped {
            self.set_mode(now_ns, Mode::Faulted);
        }
    }

    /// Real-time: checks the measured state against the limits (only while enabled, so the
    /// arm may be moved by hand when disabled) and returns the per-joint at-limit bits.
    pub fn check_state(&mut self, now_ns: u64, q: &Joints, qd: &Joints) -> u32 {
        if !(q.iter().chain(qd.iter()).all(|v| v.is_finite())) {
            self.fault(now_ns, fault::SENSOR);
            return 0;
        }
        let l = &self.limits;
        let mut at_limit = 0;
        let mut beyond = false;
        let mut fast = false;
        for i in 0..3 {
            if q[i] <= l.q_min[i] || q[i] >= l.q_max[i] {
                at_limit |= 1 << i;
            }
            beyond |= q[i] < l.q_min[i] - l.margin_rad || q[i] > l.q_max[i] + l.margin_rad;
            fast |= qd[i].abs() > l.qd_max[i];
        }
        if self.enabled() {
            if beyond {
                self.fault(now_ns, fault::JOINT_LIMIT);
            }
            if fast {
                self.fault(now_ns, fault::OVER_SPEED);
            }
        }
        at_limit
    }

    /// Real-time: what the controller follows this cycle; `None` means zero torque.
    pub fn desired(&mut self, now_ns: u64) -> Option<Setpoint> {
        let des = match self.mode {
            Mode::Disabled | Mode::Faulted | Mode::EStopped => None,
            Mode::Hold => Some(Setpoint::rest(self.hold)),
            Mode::Moving => Some(self.motion_setpoint(now_ns)),
            Mode::Tracking => Some(match self.buffered_setpoint(now_ns) {
                Some(s) => s,
                None => self.tracking_setpoint(now_ns),
            }),
        };
        if let Some(d) = des {
            self.last_des = d;
            self.last_des_ns = now_ns;
        }
        des
    }

    /// When a motion from `from` starts: a state moving as commanded last continues from
    /// the cycle that commanded it (planned from it at this cycle's time instead, the arm
    /// would stand still on it for one cycle and fall behind by q̇·period); any other state
    /// starts now.
    fn start_ns(&self, now_ns: u64, from: &Setpoint) -> u64 {
        let moving = from.qd.amax() > 0.0 || from.qdd.amax() > 0.0;
        if moving && *from == self.last_des && self.last_des_ns <= now_ns {
            self.last_des_ns
        } else {
            now_ns
        }
    }

    /// Control changes hands while tracking: a buffered trajectory comes to rest along its
    /// path, a servo stream holds the pose it was commanding.
    fn end_tracking(&mut self, now_ns: u64) {
        if self.mode != Mode::Tracking {
            return;
        }
        if self.buffer.active() {
            let from = self.last_des;
            self.begin_stop(now_ns, &from);
        } else if !self.stopping {
            self.hold = self.last_des.q;
            self.set_mode(now_ns, Mode::Hold);
        }
    }

    /// Staleness is counted in cycles the daemon actually ran, so a stall of the daemon
    /// itself (skipped deadlines) is not blamed on the client, which had no state to answer.
    fn tracking_setpoint(&mut self, now_ns: u64) -> Setpoint {
        let timeout = self.limits.setpoint_timeout_cycles;
        match &mut self.last_setpoint {
            Some((sp, age)) => {
                // `age` is 0 in the cycle that accepted the setpoint.
                let stale = *age > timeout;
                *age += 1;
                if !stale {
                    return sp.setpoint;
                }
                // Stale stream: hold the last accepted (validated, so safe) position.
                self.hold = sp.setpoint.q;
                self.counters.setpoint_timeouts += 1;
                self.events.push(
                    now_ns,
                    EventKind::SetpointTimeout,
                    Mode::Hold,
                    self.faults,
                    0,
                );
                self.set_mode(now_ns, Mode::Hold);
                Setpoint::rest(self.hold)
            }
            None => Setpoint::rest(self.hold),
        }
    }

    /// Disabled → Hold at `q_now`.
    pub fn enable(&mut self, now_ns: u64, q_now: &Joints) -> Result<(), Refusal> {
        match self.mode {
            Mode::Faulted | Mode::EStopped => Err(Refusal::Latched),
            Mode::Disabled => {
                if !self.limits.within_joint_limits(q_now) {
                    return Err(Refusal::ArmOutsideLimits);
                }
                self.hold = *q_now;
                self.set_mode(now_ns, Mode::Hold);
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// Any unlatched mode → Disabled (zero torque).
    pub fn disable(&mut self, now_ns: u64) -> Result<(), Refusal> {
        match self.mode {
            Mode::Faulted | Mode::EStopped => Err(Refusal::Latched),
            _ => {
                self.motion_kind = None;
                self.set_mode(now_ns, Mode::Disabled);
                Ok(())
            }
        }
    }

    /// Latched emergency stop: zero torque from this cycle on. Always accepted.
    pub fn estop(&mut self, now_ns: u64) {
        self.motion_kind = None;
        self.faults |= fault::ESTOP;
        // As for a fault: the event carries the mode it was raised in, `mode changed` follows.
        self.events.push(
            now_ns,
            EventKind::Fault,
            self.mode,
            self.faults,
            fault::ESTOP,
        );
        self.set_mode(now_ns, Mode::EStopped);
    }

    /// Faulted / e-stopped → Disabled, clearing the latched faults.
    pub fn reset(&mut self, now_ns: u64) -> Result<(), Refusal> {
        match self.mode {
            Mode::Faulted | Mode::EStopped => {
                self.faults = 0;
                self.set_mode(now_ns, Mode::Disabled);
                Ok(())
            }
            _ => Err(Refusal::NothingToReset),
        }
    }

    /// Hold where the commanded state `from` comes to rest: at once when it is at rest,
    /// else after a jerk-limited stop along its motion (a move, a buffered trajectory or a
    /// servo stream cancelled), so holding causes no torque jump.
    pub fn hold(&mut self, now_ns: u64, from: &Setpoint) -> Result<(), Refusal> {
        self.refuse_if_latched()?;
        if !self.enabled() {
            return Err(Refusal::NotEnabled);
        }
        self.motion_kind = None;
        if !self.stop_motion(now_ns, from) {
            self.hold = from.q;
            self.set_mode(now_ns, Mode::Hold);
        }
        Ok(())
    }

    /// The kinematics of the Cartesian checks: move-to targets and the safe volume.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }
}

#[cfg(test)]
mod tests;
