//! Why a command was refused: one variant per reason, each with its reply status and the
//! sentence the reply carries, written once here. Clients print the status's text, then
//! the sentence ("control is held by another client: wait for …"), so the sentence adds
//! to the status rather than saying it again.

use armd_ipc_types::ReplyStatus;

macro_rules! refusals {
    ($($name:ident => $status:ident, $text:literal;)*) => {
        /// Why the supervisor (or the command dispatch) refused a command.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum Refusal {
            $(
                #[doc = $text]
                $name,
            )*
        }

        impl Refusal {
            /// Every refusal, in declaration order.
            pub const ALL: &'static [Refusal] = &[$(Refusal::$name,)*];

            /// The reply status a client sees.
            pub fn status(self) -> ReplyStatus {
                match self {
                    $(Refusal::$name => ReplyStatus::$status,)*
                }
            }

            /// The sentence naming the reason, as the reply carries it (static: the cycle
            /// copies it into the reply without allocating).
            pub fn reason(self) -> &'static str {
                match self {
                    $(Refusal::$name => $text,)*
                }
            }
        }
    };
}

refusals! {
    ProtocolMismatch => ProtocolMismatch, "the client speaks another armd protocol version";
    UnknownCommand => UnknownCommand, "unknown command code";
    UnknownController => BadValue, "unknown controller code";
    GainsNotFinite => BadValue, "gains must be finite and >= 0";
    GainOutOfRange => BadValue, "gain out of range (kp, kd, ki at most 1e4, 1e3, 1e4; ctc 1e6, 1e4)";
    CtcHasNoIntegral => BadValue, "the ctc controller has no integral term: ki must be 0";
    Latched => WrongMode, "latched fault or e-stop: reset first";
    NotEnabled => WrongMode, "not enabled";
    NothingToReset => WrongMode, "nothing to reset: not faulted or e-stopped";
    ArmOutsideLimits => OutsideLimits, "the arm is outside its soft joint limits";
    ControlHeld => ControlHeld, "wait for the holder to release it, or stop that client";
    HolderOnly => ControlHeld, "only the holder's commands are accepted (e-stop always is)";
    NotInControl => NotInControl, "this token does not hold control";
    TokenMissing => NotInControl, "control is held and this command carries no token: send the token take-control returned (e-stop needs none)";
    PidMissing => BadValue, "take-control needs the caller's process id in `pid` (0 is no process)";
    PidNotRunning => BadValue, "take-control's `pid` is not a running process: give the caller's own";
    TargetNotFinite => BadValue, "target is not finite";
    Unreachable => Unreachable, "target is out of the arm's reach";
    TargetOutsideSafeVolume => OutsideLimits, "target is outside the Cartesian safe volume";
    PathLeavesSafeVolume => OutsideLimits, "the move's path leaves the Cartesian safe volume";
    BadDuration => BadValue, "duration must be > 0 s and at most daemon.max_move_s (0 or none: time-optimal)";
    BadSpeedScale => BadValue, "speed scale must be in (0, 1]";
    ShorterThanOptimum => OutsideLimits, "duration shorter than the time-optimal move within the motion limits";
    MoveTooLong => BadValue, "at this speed scale the move takes longer than daemon.max_move_s";
    CannotPlan => BadValue, "the trajectory generator found no motion from this state";
    TargetOutsideJointLimits => OutsideLimits, "target is outside the soft joint limits";
    WouldOvershoot => OutsideLimits, "started in motion, the move would overshoot the soft joint limits";
    StepNeedsHold => WrongMode, "a step needs the daemon in hold";
    BadJoint => BadValue, "joint must be 1, 2 or 3";
    StepNotFinite => BadValue, "step size is not finite";
    StepTooLarge => OutsideLimits, "step size beyond daemon.max_step_rad";
    StepLeavesLimits => OutsideLimits, "the step leaves the soft joint limits";
    JogNeedsHoldOrMoving => WrongMode, "a jog needs the daemon in hold or moving: end the trajectory or stream first";
    JogNotFinite => BadValue, "jog velocity is not finite";
    JogTooFast => OutsideLimits, "jog velocity over qd_max_rad_s x plan_speed_fraction x speed scale";
    JogAtLimit => OutsideLimits, "the jog would carry a joint past its soft limit";
    JogLeavesSafeVolume => OutsideLimits, "the jog would carry the tip out of the Cartesian safe volume";
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.reason())
    }
}

impl std::error::Error for Refusal {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reason_adds_to_its_status_rather_than_repeating_it() {
        for r in Refusal::ALL {
            let (status, reason) = (r.status().text(), r.reason());
            // "unknown command code" names what is unknown; clients and tests match it.
            if *r != Refusal::UnknownCommand {
                assert!(!reason.starts_with(status), "{r:?}: {reason}");
            }
            assert_ne!(reason, status, "{r:?}");
        }
    }
}
