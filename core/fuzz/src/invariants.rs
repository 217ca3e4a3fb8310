//! What must hold after every step of the daemon's cycle, whatever the clients sent.
//! Each check panics with what broke, which libFuzzer reports as a finding.

use armd_core::plant::Plant;
use armd_core::cycle::ControlLoop;
use armd_core::supervisor::Limits;
use armd_core::Joints;
use armd_config::Config;
use armd_ipc_types::{
    fault, flag, Command, CommandCode, ControllerCode, Event, EventKind, Mode, Reply, ReplyStatus,
    Setpoint, State, PROTOCOL_VERSION,
};

/// Events seen leaving one cycle.
#[derive(Default)]
pub struct EventTally {
    mode_changes: u64,
}

impl EventTally {
    pub fn count(&mut self, e: &Event) {
        if e.kind == EventKind::ModeChanged.code() {
            self.mode_changes += 1;
            assert!(Mode::from_code(e.mode).is_some(), "event with a mode: {e:?}");
        }
    }
}

/// The state of the checks between steps.
pub struct Checker {
    limits: Limits,
    tau_max: Joints,
    /// Mode before the step being checked.
    mode: Mode,
    /// Mode changes seen in this cycle, and the queue's drop count when it began.
    changes: u64,
    dropped: u64,
    accepted: u64,
    rejected: u64,
    offered: u64,
}

fn enabled(m: Mode) -> bool {
    matches!(m, Mode::Hold | Mode::Tracking | Mode::Moving)
}

fn latched(m: Mode) -> bool {
    matches!(m, Mode::Faulted | Mode::EStopped)
}

/// The modes an accepted command may lead to from `from`.
fn legal_after(code: CommandCode, from: Mode, to: Mode) -> bool {
    use CommandCode as C;
    match code {
        C::GetStatus | C::SelectController | C::SetGains | C::Step => to == from,
        C::Enable => (from == Mode::Disabled && to == Mode::Hold) || (enabled(from) && to == from),
        C::Disable => !latched(from) && to == Mode::Disabled,
        C::EStop => to == Mode::EStopped,
        C::Reset => latched(from) && to == Mode::Disabled,
        // Hold while the commanded state moves is a jerk-limited stop (Moving) first.
        C::Hold => enabled(from) && matches!(to, Mode::Hold | Mode::Moving),
        C::MoveJoint | C::MoveCartesian => enabled(from) && to == Mode::Moving,
        // A jog moves (Moving); a zero jog at rest holds.
        C::Jog => enabled(from) && matches!(to, Mode::Hold | Mode::Moving),
        C::TakeControl | C::ReleaseControl => {
            to == from || (from == Mode::Tracking && to == Mode::Hold)
        }
    }
}

fn within(q: &[f64; 3], lo: &Joints, hi: &Joints) -> bool {
    (0..3).all(|i| q[i] >= lo[i] && q[i] <= hi[i])
}

impl Checker {
    pub fn new<P: Plant>(cfg: &Config, d: &ControlLoop<P>) -> Self {
        let sup = d.supervisor();
        Self {
            limits: *sup.limits(),
            tau_max: Joints::from(cfg.controller.tau_max_nm),
            mode: sup.mode(),
            changes: 0,
            dropped: sup.events.dropped,
            accepted: 0,
            rejected: 0,
            offered: 0,
        }
    }

    /// Counts a mode change between the last step and now; returns (before, after).
    fn step_modes<P: Plant>(&mut self, d: &ControlLoop<P>) -> (Mode, Mode) {
        let (before, after) = (self.mode, d.supervisor().mode());
        if before != after {
            self.changes += 1;
        }
        self.mode = after;
        (before, after)
    }

    pub fn begin_cycle<P: Plant>(&mut self, d: &ControlLoop<P>) {
        self.changes = 0;
        self.dropped = d.supervisor().events.dropped;
        self.mode = d.supervisor().mode();
    }

    pub fn before_step<P: Plant>(&mut self, d: &ControlLoop<P>) {
        self.mode = d.supervisor().mode();
        let c = &d.supervisor().counters;
        (self.accepted, self.rejected) = (c.setpoints_accepted, c.setpoints_rejected_total());
    }

    /// Sensing may only fault (an e-stop stays an e-stop).
    pub fn after_sense<P: Plant>(&mut self, d: &ControlLoop<P>) {
        let (from, to) = self.step_modes(d);
        assert!(
            to == from || (to == Mode::Faulted && from != Mode::EStopped),
            "sensing changed the mode {from} -> {to}"
        );
    }

    /// A setpoint is counted once, accepted or rejected; only an accepted one changes the
    /// mode (hold -> tracking), and only a valid one from the holder is accepted.
    pub fn after_setpoint<P: Plant>(&mut self, d: &ControlLoop<P>, sp: &Setpoint) {
        self.offered += 1;
        let sup = d.supervisor();
        let c = &sup.counters;
        let accepted = c.setpoints_accepted - self.accepted;
        let rejected = c.setpoints_rejected_total() - self.rejected;
        assert_eq!(accepted + rejected, 1, "a setpoint counted once");
        let (from, to) = self.step_modes(d);
        if accepted == 1 {
            assert!(
                matches!(from, Mode::Hold | Mode::Tracking),
                "accepted in {from}"
            );
            assert_eq!(to, Mode::Tracking, "an accepted setpoint means tracking");
            assert_eq!(
                sup.holder().map(|h| h.token),
                Some(sp.token),
                "from the holder"
            );
            let l = &self.limits;
            assert!(
                within(&sp.q, &l.q_min, &l.q_max),
                "accepted beyond the limits: {sp:?}"
            );
            assert!(
                sp.qd
                    .iter()
                    .zip(l.qd_max.iter())
                    .all(|(v, m)| v.abs() <= *m),
                "accepted over speed: {sp:?}"
            );
            let all = sp.q.iter().chain(&sp.qd).chain(&sp.qdd);
            assert!(
                all.clone().all(|v| v.is_finite()),
                "accepted non-finite: {sp:?}"
            );
        } else {
            assert_eq!(to, from, "a rejected setpoint changed the mode");
        }
        self.before_step(d);
    }

    /// The decision state before a command, to compare with after it when refused.
    pub fn before_command<P: Plant>(&mut self, d: &ControlLoop<P>) -> String {
        self.before_step(d);
        d.decision_state()
    }

    /// Every command gets a well-formed reply; a refusal names its reason and changes
    /// nothing; an accepted command makes only a legal mode transition.
    pub fn after_command<P: Plant>(
        &mut self,
        d: &ControlLoop<P>,
        cmd: &Command,
        r: &Reply,
        before: String,
    ) {
        let (from, to) = self.step_modes(d);
        let sup = d.supervisor();
        assert_eq!(r.code, cmd.code, "reply echoes the code");
        assert_eq!(r.protocol_version, PROTOCOL_VERSION);
        assert_eq!(
            r.mode,
            to.code(),
            "reply carries the mode after the command"
        );
        assert_eq!(r.faults, sup.faults(), "reply carries the faults");
        assert!(
            ControllerCode::from_code(r.controller).is_some(),
            "reply controller"
        );
        assert!(
            r.gains.iter().all(|g| g.is_finite() && *g >= 0.0),
            "gains: {:?}",
            r.gains
        );
        let status = ReplyStatus::from_code(r.status).expect("a defined reply status");
        let code = CommandCode::from_code(cmd.code);
        if cmd.protocol_version != PROTOCOL_VERSION {
            assert_eq!(status, ReplyStatus::ProtocolMismatch);
        } else if code.is_none() {
            assert_eq!(status, ReplyStatus::UnknownCommand);
        }
        let message = armd_ipc_types::text_str(&r.message);
        if status == ReplyStatus::Ok {
            let code = code.expect("ok only for a known command");
            assert!(message.is_empty(), "ok with a message: {message}");
            assert!(
                legal_after(code, from, to),
                "{code}: illegal {from} -> {to}"
            );
            if code == CommandCode::TakeControl {
                assert_ne!(r.token, 0, "take-control returns a token");
                assert_eq!(sup.holder().map(|h| h.token), Some(r.token));
            } else {
                assert_eq!(r.token, 0, "only take-control returns a token");
            }
        } else {
            assert!(!message.is_empty(), "refused ({status}) without a reason");
            assert_eq!(r.token, 0, "a refusal carries no token");
            assert_eq!(
                to, from,
                "refused ({status}: {message}) yet the mode changed"
            );
            assert_eq!(
                d.decision_state(),
                before,
                "refused ({status}: {message}) yet the state changed"
            );
        }
        self.before_step(d);
    }

    /// After control and write: torque bounded and zero unless enabled, the reference inside
    /// the soft limits, faults latched exactly in the latched modes, every mode change
    /// reported.
    pub fn after_cycle<P: Plant>(&mut self, d: &ControlLoop<P>, s: &State, events: &EventTally) {
        let (from, to) = self.step_modes(d);
        assert!(
            to == from || (to == Mode::Hold && matches!(from, Mode::Tracking | Mode::Moving)),
            "control changed the mode {from} -> {to}"
        );
        let sup = d.supervisor();
        assert_eq!(s.mode, to.code());
        for i in 0..3 {
            assert!(
                s.tau[i].is_finite() && s.tau[i].abs() <= self.tau_max[i],
                "torque {:?} beyond ±{:?} in {to}",
                s.tau,
                self.tau_max
            );
        }
        let l = &self.limits;
        if enabled(to) {
            let des = s.q_des.iter().chain(&s.qd_des).chain(&s.qdd_des);
            assert!(
                des.clone().all(|v| v.is_finite()),
                "non-finite reference {s:?}"
            );
            assert!(
                within(&s.q_des, &l.q_min, &l.q_max),
                "reference {:?} outside the soft limits in {to}",
                s.q_des
            );
            // A hair of slack for rounding in the move's polynomial.
            assert!(
                (0..3).all(|i| s.qd_des[i].abs() <= l.qd_max[i] * (1.0 + 1e-9)),
                "reference speed {:?} over the limit in {to}",
                s.qd_des
            );
        } else {
            assert_eq!(s.tau, [0.0; 3], "torque while {to}");
        }
        assert_eq!(s.faults != 0, latched(to), "faults {:#x} in {to}", s.faults);
        if to == Mode::EStopped {
            assert_ne!(
                s.faults & fault::ESTOP,
                0,
                "e-stopped without the e-stop bit"
            );
        }
        assert_eq!(s.flags & flag::CONTROL_HELD != 0, sup.holder().is_some());
        assert_eq!(
            s.setpoints_rejected,
            sup.counters.setpoints_rejected_total()
        );
        let dropped = sup.events.dropped - self.dropped;
        assert!(
            events.mode_changes + dropped >= self.changes,
            "{} mode changes, {} events, {dropped} dropped",
            self.changes,
            events.mode_changes
        );
    }

    /// Totals: every setpoint offered was counted exactly once.
    pub fn finish<P: Plant>(&self, d: &ControlLoop<P>) {
        let c = &d.supervisor().counters;
        assert_eq!(
            c.setpoints_accepted + c.setpoints_rejected_total(),
            self.offered,
            "setpoint counters add up"
        );
    }
}
