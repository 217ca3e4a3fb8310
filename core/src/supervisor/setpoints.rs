//! Validation of streamed setpoints and control ownership.

use super::{Holder, Limits, Refusal, Supervisor, Violation};
use crate::traj::Setpoint;
use armd_ipc_types::{EventKind, Mode, SetpointRejection};

/// Shortest interval between two `SetpointRejected` events of the same reason.
const REJECTION_REPORT_NS: u64 = 1_000_000_000;

/// A setpoint as received from the client in control.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetpointIn {
    /// The control token the client got from `take_control`.
    pub token: u64,
    /// The client's sequence number: must exceed every one accepted since it took control.
    pub seq: u64,
    /// The desired state to follow.
    pub setpoint: Setpoint,
}

impl Supervisor {
    /// Real-time: validates a streamed setpoint and, if valid, makes it the newest. The first
    /// valid setpoint in `Hold` starts `Tracking`.
    pub fn offer_setpoint(
        &mut self,
        now_ns: u64,
        sp: &SetpointIn,
    ) -> Result<(), SetpointRejection> {
        let r = self.validate_setpoint(sp);
        match r {
            Ok(()) => {
                self.counters.setpoints_accepted += 1;
                self.last_setpoint = Some((*sp, 0));
                if self.mode == Mode::Hold {
                    self.set_mode(now_ns, Mode::Tracking);
                }
            }
            Err(why) => {
                self.counters.setpoints_rejected[why as usize] += 1;
                self.report_rejection(now_ns, why);
            }
        }
        r
    }

    /// An event per rejection reason at most once a second: the counters count every
    /// rejection, the event tells the operator (and the log) why a stream is ignored
    /// without letting a flood of bad setpoints flood the events.
    fn report_rejection(&mut self, now_ns: u64, why: SetpointRejection) {
        let last = &mut self.rejection_reported_ns[why as usize];
        if last.is_some_and(|t| now_ns.saturating_sub(t) < REJECTION_REPORT_NS) {
            return;
        }
        *last = Some(now_ns);
        self.events.push(
            now_ns,
            EventKind::SetpointRejected,
            self.mode,
            self.faults,
            why.code(),
        );
    }

    fn validate_setpoint(&self, sp: &SetpointIn) -> Result<(), SetpointRejection> {
        // A buffered trajectory (or its stop) is not interrupted by a servo stream.
        let buffered = self.buffer.active() || self.stopping;
        if !matches!(self.mode, Mode::Hold | Mode::Tracking) || buffered {
            return Err(SetpointRejection::WrongMode);
        }
        if self.holder.map(|h| h.token) != Some(sp.token) {
            return Err(SetpointRejection::NotInControl);
        }
        let s = &sp.setpoint;
        if Limits::check_finite(s).is_err() {
            return Err(SetpointRejection::NonFinite);
        }
        // Newer than every setpoint accepted since this client took control, also after the
        // stream timed out into hold or a move: a replayed or late sample is never followed.
        if let Some((last, _)) = self.last_setpoint {
            if sp.seq <= last.seq {
                return Err(SetpointRejection::OutOfOrder);
            }
        }
        let previous = match (self.mode, self.last_setpoint) {
            (Mode::Tracking, Some((last, _))) => last.setpoint.q,
            _ => self.hold,
        };
        match self.limits.check_within(s) {
            Err(Violation::OutsideJointLimits { .. }) => {
                return Err(SetpointRejection::OutsideJointLimits)
            }
            Err(Violation::OverSpeed { .. }) => return Err(SetpointRejection::OverSpeed),
            Err(Violation::NonFinite { .. }) => return Err(SetpointRejection::NonFinite),
            Ok(()) => {}
        }
        if (s.q - previous).amax() > self.limits.max_jump_rad {
            return Err(SetpointRejection::Jump);
        }
        Ok(())
    }

    /// Grants control to a client unless a live one holds it. `alive(pid)` tells whether
    /// a process still exists, so a killed client never blocks the next. The caller's
    /// `pid` must be a live process: control held under pid 0 or a dead pid would be
    /// shown as held by nobody, yet refuse everyone until the next command noticed.
    pub fn take_control(
        &mut self,
        now_ns: u64,
        name: [u8; 32],
        pid: u32,
        alive: impl Fn(u32) -> bool,
    ) -> Result<u64, Refusal> {
        if pid == 0 {
            return Err(Refusal::PidMissing);
        }
        if !alive(pid) {
            return Err(Refusal::PidNotRunning);
        }
        if let Some(h) = self.holder {
            if h.pid != pid && alive(h.pid) {
                return Err(Refusal::ControlHeld);
            }
        }
        let token = self.next_token;
        self.next_token = self.next_token.wrapping_add(2);
        self.holder = Some(Holder { token, pid, name });
        // The new holder starts from the pose the old one left.
        self.end_tracking(now_ns);
        self.end_jog(now_ns);
        self.last_setpoint = None;
        self.point_seq_seen = 0;
        self.point_seq_accepted = 0;
        self.events
            .push(now_ns, EventKind::ControlTaken, self.mode, self.faults, pid);
        Ok(token)
    }

    /// Whether a command that changes the motion, the controller, the gains or the mode may
    /// run: always when nobody holds control or when it carries the holder's token. A
    /// holder whose process is gone is released first (as `take_control` does), so a killed
    /// client never locks the arm. E-stop and status do not come through here. The
    /// holder's own process (`pid`) sending no token is told that the token is missing:
    /// control is not "held by another client" for it.
    pub fn authorize(
        &mut self,
        now_ns: u64,
        token: u64,
        pid: u32,
        alive: impl Fn(u32) -> bool,
    ) -> Result<(), Refusal> {
        let Some(h) = self.holder else {
            return Ok(());
        };
        if h.token == token {
            return Ok(());
        }
        if alive(h.pid) {
            return Err(if token == 0 && pid == h.pid {
                Refusal::TokenMissing
            } else {
                Refusal::HolderOnly
            });
        }
        self.release_control(now_ns, h.token)
    }

    /// Releases control; the arm holds the last setpoint's pose.
    pub fn release_control(&mut self, now_ns: u64, token: u64) -> Result<(), Refusal> {
        match self.holder {
            Some(h) if h.token == token => {
                self.holder = None;
                self.end_tracking(now_ns);
                self.end_jog(now_ns);
                self.last_setpoint = None;
                self.events.push(
                    now_ns,
                    EventKind::ControlReleased,
                    self.mode,
                    self.faults,
                    h.pid,
                );
                Ok(())
            }
            _ => Err(Refusal::NotInControl),
        }
    }
}
