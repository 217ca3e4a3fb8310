//! Numeric codes carried in the payloads' `u32` fields. The numbers are the wire format:
//! never renumber, only append.

macro_rules! code_enum {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $variant:ident = $value:literal => $text:literal,)* }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name {
            $($(#[$vm])* #[doc = ""] #[doc = concat!("Its text (`text()`): `", $text, "`.")] $variant = $value,)*
        }

        impl $name {
            /// Every variant, in code order.
            pub const ALL: &'static [$name] = &[$($name::$variant,)*];
            /// How many variants there are.
            pub const COUNT: usize = Self::ALL.len();

            /// The variant with wire code `code`, if any.
            pub fn from_code(code: u32) -> Option<Self> {
                match code {
                    $($value => Some($name::$variant),)*
                    _ => None,
                }
            }

            /// The wire code.
            pub fn code(self) -> u32 {
                self as u32
            }

            /// A short lower-case name for logs and the command line.
            pub fn text(self) -> &'static str {
                match self {
                    $($name::$variant => $text,)*
                }
            }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.text())
            }
        }
    };
}

code_enum! {
    /// Operating mode of the daemon.
    Mode {
        /// Zero torque; the power-on mode.
        Disabled = 0 => "disabled",
        /// Holding a fixed pose.
        Hold = 1 => "hold",
        /// Following the client in control: its buffered trajectory, or its setpoint stream.
        Tracking = 2 => "tracking",
        /// Following a move-to interpolation computed by the daemon.
        Moving = 3 => "moving",
        /// Latched fault: zero torque until `reset`.
        Faulted = 4 => "faulted",
        /// Latched emergency stop: zero torque until `reset`.
        EStopped = 5 => "e-stopped",
    }
}

code_enum! {
    /// Control laws (the names match the configuration's `controller.kind`).
    ControllerCode {
        Off = 0 => "off",
        Pd = 1 => "pd",
        Pid = 2 => "pid",
        PidFf = 3 => "pid-ff",
        ModelFf = 4 => "model-ff",
        Ctc = 5 => "ctc",
    }
}

code_enum! {
    /// Requests of the command service.
    CommandCode {
        /// Disabled → hold at the current pose.
        Enable = 1 => "enable",
        /// Any non-latched mode → disabled (zero torque).
        Disable = 2 => "disable",
        /// Latched emergency stop.
        EStop = 3 => "estop",
        /// Faulted or e-stopped → disabled.
        Reset = 4 => "reset",
        /// Hold the current desired pose.
        Hold = 5 => "hold",
        /// values[0..3] = target q (rad), values[3] = duration (s, 0: time-optimal),
        /// values[4] = speed scale (0: 1).
        MoveJoint = 6 => "move-joint",
        /// values[0..3] = target x, y, z (in), values[3] = duration (s, 0: time-optimal),
        /// values[4] = speed scale (0: 1).
        MoveCartesian = 7 => "move-cartesian",
        /// arg = ControllerCode.
        SelectController = 8 => "select-controller",
        /// values[0..3] = Kp, values[3..6] = Kd, values[6..9] = Ki, per joint; for ctc the
        /// outer-loop gains (Ki must be 0).
        SetGains = 9 => "set-gains",
        /// name = client name, pid = client process id; the reply carries the control token.
        TakeControl = 10 => "take-control",
        /// token = the control token.
        ReleaseControl = 11 => "release-control",
        /// No change; the reply carries the status.
        GetStatus = 12 => "get-status",
        /// A step input for step-response tests: values[0] = joint (1..=3), values[1] =
        /// size (rad). Only in hold; the held pose jumps by the size, at most
        /// `daemon.max_step_rad`.
        Step = 13 => "step",
        /// Jog at a joint velocity: values[0..3] = q̇ (rad/s, each |q̇| at most the motion
        /// speed limit), values[3] = speed scale (0 = 1). Ramps jerk-limited; each `jog` is
        /// the keep-alive: none for `daemon.jog_timeout_ms` stops the arm (jerk-limited).
        Jog = 14 => "jog",
    }
}

code_enum! {
    /// Outcome of a command; anything but `Ok` is a refusal and the state is unchanged.
    ReplyStatus {
        Ok = 0 => "ok",
        UnknownCommand = 1 => "unknown command",
        ProtocolMismatch = 2 => "protocol version mismatch",
        BadValue = 3 => "bad value",
        WrongMode = 4 => "not allowed in this mode",
        ControlHeld = 5 => "control is held by another client",
        NotInControl = 6 => "not in control",
        Unreachable = 7 => "target unreachable",
        OutsideLimits = 8 => "outside the limits",
        Busy = 9 => "busy",
    }
}

code_enum! {
    /// Why a setpoint was rejected (indexes `Diagnostics::setpoints_rejected`).
    SetpointRejection {
        NonFinite = 0 => "non-finite value",
        OutsideJointLimits = 1 => "outside the joint limits",
        OverSpeed = 2 => "over the speed limit",
        Jump = 3 => "position jump",
        NotInControl = 4 => "sender does not hold control",
        WrongMode = 5 => "daemon is not enabled",
        OutOfOrder = 6 => "sequence number not newer",
    }
}

code_enum! {
    /// Kinds of event on the events service.
    EventKind {
        ModeChanged = 1 => "mode changed",
        Fault = 2 => "fault",
        ControlTaken = 3 => "control taken",
        ControlReleased = 4 => "control released",
        SetpointTimeout = 5 => "setpoint stream timed out",
        MoveDone = 6 => "move finished",
        ShuttingDown = 7 => "shutting down",
        /// A streamed setpoint was rejected (detail = its SetpointRejection code); at most
        /// once a second per reason, the counters count every one.
        SetpointRejected = 8 => "setpoint rejected",
        /// The trajectory buffer's last point was reached; the arm holds it.
        TrajectoryDone = 9 => "trajectory finished",
        /// The trajectory buffer ran dry before a last point: the arm is brought to rest
        /// along the path, then holds (detail = the low 32 bits of the last point's seq).
        TrajectoryUnderrun = 10 => "trajectory buffer ran dry",
        /// A trajectory point was refused (detail = its PointRejection code); at most once a
        /// second per reason, the counters count every one.
        PointRejected = 11 => "trajectory point rejected",
        /// A jog's keep-alive lapsed (no `jog` for `daemon.jog_timeout_ms`): the arm stops,
        /// jerk-limited, then holds.
        JogTimeout = 12 => "jog keep-alive lapsed",
    }
}

code_enum! {
    /// Why a trajectory point was refused (indexes `Diagnostics::points_rejected`). Codes
    /// 0..=6 mean what the same `SetpointRejection` codes mean.
    PointRejection {
        NonFinite = 0 => "non-finite value",
        OutsideJointLimits = 1 => "outside the joint limits",
        OverSpeed = 2 => "over the speed limit",
        Jump = 3 => "the path to it leaves the joint or speed limits",
        NotInControl = 4 => "sender does not hold control",
        WrongMode = 5 => "daemon is not in hold or following a trajectory",
        OutOfOrder = 6 => "sequence number not newer",
        Late = 7 => "its time has passed",
        TimeOrder = 8 => "its time is not after the previous point's",
        BufferFull = 9 => "the trajectory buffer is full",
        LastNotAtRest = 10 => "a last point must be at rest",
        OutsideSafeVolume = 11 => "the tip leaves the Cartesian safe volume",
    }
}

/// Bits of `TrajectoryPoint::flags`.
pub mod point_flag {
    /// The trajectory ends here: the arm stops at this point (which must be at rest) and
    /// holds it, and a `TrajectoryDone` event follows. Without it, reaching the last
    /// buffered point is an underrun.
    pub const LAST: u32 = 1 << 0;
    /// This point replaces every point not yet reached, as a new JointTrajectory replaces
    /// the running one in ros2_control's joint_trajectory_controller: the arm goes from
    /// the state it is commanded at the cycle that takes the point (position, speed and
    /// acceleration, so without a stop) to this point, and on to the points sent after it.
    pub const REPLACE: u32 = 1 << 1;
}

/// Bits of `State::faults` and `Event::faults`.
pub mod fault {
    /// The plant link failed (serial: no valid sensor frame in time).
    pub const LINK: u32 = 1 << 0;
    /// A measured joint angle left the soft limits while enabled.
    pub const JOINT_LIMIT: u32 = 1 << 1;
    /// A measured joint speed exceeded its limit while enabled.
    pub const OVER_SPEED: u32 = 1 << 2;
    /// Emergency stop (command or hardware input).
    pub const ESTOP: u32 = 1 << 3;
    /// The plant reported a device fault (amplifier).
    pub const DEVICE: u32 = 1 << 4;
    /// Non-finite sensor reading.
    pub const SENSOR: u32 = 1 << 5;

    /// Each bit with its name, in bit order (logs, the command line, error messages).
    pub const NAMES: [(u32, &str); 6] = [
        (LINK, "link"),
        (JOINT_LIMIT, "joint-limit"),
        (OVER_SPEED, "over-speed"),
        (ESTOP, "estop"),
        (DEVICE, "device"),
        (SENSOR, "sensor"),
    ];
}

/// Bits of `State::flags`.
pub mod flag {
    /// Bit `i` (0..3): joint i+1's torque was saturated this cycle.
    pub const SATURATED_SHIFT: u32 = 0;
    /// Bit `3 + i`: joint i+1 is beyond a soft joint limit.
    pub const AT_LIMIT_SHIFT: u32 = 3;
    /// A client holds control.
    pub const CONTROL_HELD: u32 = 1 << 8;
    /// The last cycle overran its deadline.
    pub const OVERRAN: u32 = 1 << 9;
    /// This cycle's measurement is not one new sample one period after the previous one:
    /// none came (`q` is the previous reading again), or the plant's clock puts it more
    /// than 0.1 period off (a late serial frame and the one after it, a skipped deadline).
    pub const SAMPLE_OFF_GRID: u32 = 1 << 10;
    /// The plant's link is down: timed out or lost, reconnecting (serial plant; never on
    /// the simulated plant). A device that reports a fault over a working link is up.
    pub const LINK_DOWN: u32 = 1 << 11;
}
