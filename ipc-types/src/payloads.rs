//! The shared-memory payloads. Every struct is `#[repr(C)]` with 8-byte fields first and no
//! implicit padding, so its layout is the same in C, C++ and Python `ctypes`; the README
//! lists every field's offset, and `tests::layouts_match_the_readme` pins them.
//! Angles are rad, speeds rad/s, torques N·m, Cartesian positions inches, times ns on the
//! daemon's CLOCK_MONOTONIC.

#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// Fixed-size text, NUL-padded UTF-8.
pub type Text<const N: usize> = [u8; N];

/// Writes `s` into a NUL-padded buffer, truncated on a character boundary.
pub fn text<const N: usize>(s: &str) -> Text<N> {
    let mut out = [0u8; N];
    let mut end = s.len().min(N);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    out[..end].copy_from_slice(&s.as_bytes()[..end]);
    out
}

/// Reads a NUL-padded buffer back as text (invalid UTF-8 is replaced).
pub fn text_str(t: &[u8]) -> std::borrow::Cow<'_, str> {
    let end = t.iter().position(|&b| b == 0).unwrap_or(t.len());
    String::from_utf8_lossy(&t[..end])
}

/// Daemon → clients, every cycle, on `<prefix>state`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend), type_name("armd::State"))]
#[cfg_attr(feature = "bytes", derive(bytemuck::Pod, bytemuck::Zeroable))]
#[repr(C)]
pub struct State {
    /// Cycle counter, +1 per cycle; a gap means the subscriber lost samples.
    pub seq: u64,
    /// The cycle's deadline, ns.
    pub t_ns: u64,
    /// Measured joint angles, rad.
    pub q: [f64; 3],
    /// Estimated joint speeds (the velocity filter's output).
    pub qd: [f64; 3],
    /// Desired joint angles, rad.
    pub q_des: [f64; 3],
    /// Desired joint speeds, rad/s.
    pub qd_des: [f64; 3],
    /// Desired joint accelerations, rad/s².
    pub qdd_des: [f64; 3],
    /// Commanded torque after saturation.
    pub tau: [f64; 3],
    /// Tip position FK(q), inches.
    pub tip_in: [f64; 3],
    /// Desired tip position FK(q_des), inches.
    pub tip_des_in: [f64; 3],
    /// How late this cycle woke after its deadline, ns.
    pub wake_latency_ns: u64,
    /// Compute time of the previous cycle (read → publish), ns.
    pub cycle_ns: u64,
    /// Deadlines missed since start.
    pub overruns: u64,
    /// Setpoints rejected since start.
    pub setpoints_rejected: u64,
    /// [`crate::PROTOCOL_VERSION`] of the daemon.
    pub protocol_version: u32,
    /// [`crate::Mode`] code.
    pub mode: u32,
    /// [`crate::ControllerCode`].
    pub controller: u32,
    /// [`crate::fault`] bits.
    pub faults: u32,
    /// [`crate::flag`] bits.
    pub flags: u32,
    /// CPU time the control thread spent in the previous cycle (CLOCK_THREAD_CPUTIME_ID), ns:
    /// the daemon's own work, apart from preemption (which `cycle_ns` includes).
    pub cycle_cpu_ns: u32,
    /// Seq of the newest trajectory point the daemon took from the holder (accepted or
    /// refused), 0 before the first since control was taken: a client's flow control.
    pub traj_seq: u64,
    /// Trajectory points refused since start, all reasons (per reason:
    /// `Diagnostics.points_rejected`).
    pub traj_rejected: u64,
    /// Points waiting in the trajectory buffer (not yet passed).
    pub traj_buffered: u32,
    /// Capacity of the trajectory buffer, points.
    pub traj_capacity: u32,
}

/// Client in control → daemon, on `<prefix>setpoint`. The newest valid sample wins each cycle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("armd::Setpoint")
)]
#[cfg_attr(feature = "bytes", derive(bytemuck::Pod, bytemuck::Zeroable))]
#[repr(C)]
pub struct Setpoint {
    /// The control token from `take-control`.
    pub token: u64,
    /// Strictly increasing per stream.
    pub seq: u64,
    /// Joint angles, rad.
    pub q: [f64; 3],
    /// Joint speeds, rad/s.
    pub qd: [f64; 3],
    /// Joint accelerations, rad/s².
    pub qdd: [f64; 3],
}

/// Client in control → daemon, on `<prefix>trajectory`: one point of a trajectory, stamped
/// with the daemon-clock time it applies at and sent ahead of time. The daemon buffers the
/// points and interpolates between them in the loop (quintic in q, q̇, q̈), so a client that
/// is late by less than its look-ahead changes nothing.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("armd::TrajectoryPoint")
)]
#[cfg_attr(feature = "bytes", derive(bytemuck::Pod, bytemuck::Zeroable))]
#[repr(C)]
pub struct TrajectoryPoint {
    /// The control token from `take-control`.
    pub token: u64,
    /// Strictly increasing per client; a gap is counted as lost points.
    pub seq: u64,
    /// When the arm is to be at this point, ns on the daemon's CLOCK_MONOTONIC (`State.t_ns`'s
    /// clock); strictly increasing and in the future when the daemon receives it.
    pub t_ns: u64,
    /// Joint angles, rad.
    pub q: [f64; 3],
    /// Joint speeds, rad/s.
    pub qd: [f64; 3],
    /// Joint accelerations, rad/s².
    pub qdd: [f64; 3],
    /// [`crate::point_flag`] bits.
    pub flags: u32,
    /// Zero (padding to 8 bytes).
    pub reserved: u32,
}

/// Client → daemon request on `<prefix>command`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend), type_name("armd::Command"))]
#[cfg_attr(feature = "bytes", derive(bytemuck::Pod, bytemuck::Zeroable))]
#[repr(C)]
pub struct Command {
    /// Control token, where the command needs one.
    pub token: u64,
    /// Arguments; their meaning depends on `code` (see [`crate::CommandCode`]).
    pub values: [f64; 9],
    /// [`crate::CommandCode`].
    pub code: u32,
    /// Integer argument (a controller code).
    pub arg: u32,
    /// The client's process id.
    pub pid: u32,
    /// [`crate::PROTOCOL_VERSION`] of the client; another version is refused.
    pub protocol_version: u32,
    /// The client's name, for `take-control` and for logs.
    pub name: Text<32>,
}

impl Default for Command {
    fn default() -> Self {
        Self {
            token: 0,
            values: [0.0; 9],
            code: 0,
            arg: 0,
            pid: 0,
            protocol_version: crate::PROTOCOL_VERSION,
            name: [0; 32],
        }
    }
}

/// Daemon → client response to a [`Command`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend), type_name("armd::Reply"))]
#[cfg_attr(feature = "bytes", derive(bytemuck::Pod, bytemuck::Zeroable))]
#[repr(C)]
pub struct Reply {
    /// The control token (take-control), else 0.
    pub token: u64,
    /// State sequence number when the command was handled.
    pub seq: u64,
    /// Active gains Kp[3], Kd[3], Ki[3] (ctc: its outer-loop gains, Ki = 0).
    pub gains: [f64; 9],
    /// [`crate::ReplyStatus`].
    pub status: u32,
    /// The command's code, echoed.
    pub code: u32,
    /// [`crate::Mode`] code after the command.
    pub mode: u32,
    /// [`crate::ControllerCode`] of the active controller.
    pub controller: u32,
    /// [`crate::fault`] bits, active when the command was handled.
    pub faults: u32,
    /// Process id of the control holder, 0 when none.
    pub holder_pid: u32,
    /// [`crate::PROTOCOL_VERSION`] of the daemon.
    pub protocol_version: u32,
    /// Zero (padding to 8 bytes).
    pub reserved: u32,
    /// Why a command was refused (empty on success).
    pub message: Text<96>,
    /// Name of the control holder.
    pub holder_name: Text<32>,
}

impl Default for Reply {
    fn default() -> Self {
        Self {
            token: 0,
            seq: 0,
            gains: [0.0; 9],
            status: 0,
            code: 0,
            mode: 0,
            controller: 0,
            faults: 0,
            holder_pid: 0,
            protocol_version: crate::PROTOCOL_VERSION,
            reserved: 0,
            message: [0; 96],
            holder_name: [0; 32],
        }
    }
}

/// Daemon → clients on `<prefix>events` (pub/sub); each is also notified on the event
/// service of the same name, so clients can sleep on a WaitSet.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend), type_name("armd::Event"))]
#[cfg_attr(feature = "bytes", derive(bytemuck::Pod, bytemuck::Zeroable))]
#[repr(C)]
pub struct Event {
    /// Event counter, +1 per event; a gap means the subscriber lost events.
    pub seq: u64,
    /// When it happened, ns on the daemon's clock (`State.t_ns`'s).
    pub t_ns: u64,
    /// [`crate::EventKind`].
    pub kind: u32,
    /// Mode after the event.
    pub mode: u32,
    /// Latched fault bits after the event.
    pub faults: u32,
    /// Kind-specific: fault bits raised, or the pid of the client taking or releasing control.
    pub detail: u32,
}

/// Number of bins of the timing histograms.
pub const HIST_BINS: usize = 32;

/// Upper edges of the histogram bins, µs: bin k counts values in
/// [EDGES[k−1], EDGES[k]) (bin 0 from 0); the last bin is unbounded.
pub const HIST_EDGES_US: [u32; HIST_BINS] = [
    1,
    2,
    3,
    4,
    5,
    6,
    8,
    10,
    12,
    15,
    20,
    25,
    30,
    40,
    50,
    60,
    80,
    100,
    125,
    150,
    200,
    250,
    300,
    400,
    500,
    600,
    800,
    1000,
    2000,
    5000,
    10000,
    u32::MAX,
];

/// Daemon → clients at `daemon.diagnostics_hz`, on `<prefix>diagnostics`. Counters are
/// totals since start; histograms too.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("armd::Diagnostics")
)]
#[cfg_attr(feature = "bytes", derive(bytemuck::Pod, bytemuck::Zeroable))]
#[repr(C)]
pub struct Diagnostics {
    /// When these counters were taken, ns on the daemon's clock.
    pub t_ns: u64,
    /// Cycles run since start.
    pub cycles: u64,
    /// Deadlines missed (skipped) since start.
    pub overruns: u64,
    /// Setpoints accepted since start.
    pub setpoints_accepted: u64,
    /// Rejections by [`crate::SetpointRejection`] code.
    pub setpoints_rejected: [u64; crate::SetpointRejection::COUNT],
    /// Times a setpoint stream timed out (the daemon held).
    pub setpoint_timeouts: u64,
    /// Commands answered Ok.
    pub commands_ok: u64,
    /// Commands refused (any other [`crate::ReplyStatus`]).
    pub commands_refused: u64,
    /// Events that could not be published.
    pub events_dropped: u64,
    /// Wake-up latency, counts per bin of [`HIST_EDGES_US`].
    pub latency_hist: [u64; HIST_BINS],
    /// Cycle compute time, counts per bin of [`HIST_EDGES_US`].
    pub cycle_hist: [u64; HIST_BINS],
    /// The largest wake-up latency since start, ns.
    pub latency_max_ns: u64,
    /// The longest cycle compute time since start, ns.
    pub cycle_max_ns: u64,
    /// Plant link counters (serial plant; all 0 on the simulated plant).
    pub link: LinkCounters,
    /// Control-thread CPU time per cycle (CLOCK_THREAD_CPUTIME_ID), counts per bin of
    /// [`HIST_EDGES_US`].
    pub cycle_cpu_hist: [u64; HIST_BINS],
    /// The most control-thread CPU time of one cycle since start, ns.
    pub cycle_cpu_max_ns: u64,
    /// Trajectory points accepted into the buffer since start.
    pub points_accepted: u64,
    /// Trajectory points refused, by [`crate::PointRejection`] code.
    pub points_rejected: [u64; crate::PointRejection::COUNT],
    /// Trajectory points missing by sequence number (lost before the daemon saw them).
    pub points_lost: u64,
    /// Times the buffer ran dry before a trajectory's last point (the arm stopped smoothly).
    pub traj_underruns: u64,
    /// Trajectories executed to their last point.
    pub traj_completed: u64,
    /// Cycles that found the setpoint queue full: older setpoints may have been dropped
    /// unseen (the queue's overflow is not counted by iceoryx2 itself).
    pub setpoint_queue_full: u64,
    /// State, event and diagnostics samples the daemon could not publish.
    pub publish_failed: u64,
    /// The rest of the serial link's counters (all 0 on the simulated plant).
    pub link_detail: LinkDetail,
}

/// Daemon → clients once at start, on `<prefix>limits` (history 1, so every subscriber
/// gets it on connecting): the limits the daemon runs with, from its configuration, so
/// that a client can check a motion before sending it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend), type_name("armd::Limits"))]
#[cfg_attr(feature = "bytes", derive(bytemuck::Pod, bytemuck::Zeroable))]
#[repr(C)]
pub struct Limits {
    /// Soft joint limits, rad (`limits.q_min_rad`, `limits.q_max_rad`).
    pub q_min_rad: [f64; 3],
    /// Upper soft joint limits, rad (the lower ones are `q_min_rad`).
    pub q_max_rad: [f64; 3],
    /// Joint speed limits, rad/s (`limits.qd_max_rad_s`).
    pub qd_max_rad_s: [f64; 3],
    /// Acceleration limits of the daemon's own motion (moves, stops, jogging), rad/s²
    /// (`limits.qdd_max_rad_s2`).
    pub qdd_max_rad_s2: [f64; 3],
    /// Torque saturation, N·m (`controller.tau_max_nm`).
    pub tau_max_nm: [f64; 3],
    /// The Cartesian safe volume, inches (`limits.safe_min_in`, `limits.safe_max_in`).
    pub safe_min_in: [f64; 3],
    /// The safe volume's upper corner, inches (the lower is `safe_min_in`).
    pub safe_max_in: [f64; 3],
    /// Slack beyond the soft limits before a measured angle faults, rad.
    pub joint_limit_margin_rad: f64,
    /// Largest step between consecutive setpoints, rad.
    pub max_setpoint_jump_rad: f64,
    /// Largest `step` command, rad.
    pub max_step_rad: f64,
    /// Longest move-to, s.
    pub max_move_s: f64,
    /// Silence after which a setpoint stream falls back to hold, ms.
    pub setpoint_timeout_ms: f64,
    /// Jerk limits of the daemon's own motion, rad/s³ (`limits.qddd_max_rad_s3`).
    pub qddd_max_rad_s3: [f64; 3],
    /// Share of `qd_max_rad_s` the daemon's own motion plans to (`limits.plan_speed_fraction`).
    pub plan_speed_fraction: f64,
    /// Silence after which a jog stops, ms, as the whole cycles the daemon counts
    /// (`daemon.jog_timeout_ms`).
    pub jog_timeout_ms: f64,
    /// The control rate, Hz.
    pub rate_hz: u32,
    /// [`crate::PROTOCOL_VERSION`].
    pub protocol_version: u32,
}

/// Counters of the serial link, totals since start (part of [`Diagnostics`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("armd::LinkCounters")
)]
#[cfg_attr(feature = "bytes", derive(bytemuck::Pod, bytemuck::Zeroable))]
#[repr(C)]
pub struct LinkCounters {
    /// Valid sensor frames received.
    pub sensor_frames: u64,
    /// Frames rejected for a bad CRC.
    pub crc_errors: u64,
    /// Frames rejected for bad framing, length or type.
    pub framing_errors: u64,
    /// Sensor frames missing by sequence number.
    pub seq_gaps: u64,
    /// Sensor frames that answered an older torque frame than the last one sent.
    pub late_frames: u64,
    /// Link watchdog expiries.
    pub timeouts: u64,
    /// Links re-established after a loss.
    pub reconnects: u64,
    /// Torque frames not written whole (output buffer full).
    pub tx_dropped: u64,
}

/// The serial link's counters beyond [`LinkCounters`], totals since start (part of
/// [`Diagnostics`], after everything else so that the older fields keep their offsets).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("armd::LinkDetail")
)]
#[cfg_attr(feature = "bytes", derive(bytemuck::Pod, bytemuck::Zeroable))]
#[repr(C)]
pub struct LinkDetail {
    /// Frames with a good CRC but an unknown type or wrong length (also counted in
    /// [`LinkCounters::framing_errors`]).
    pub malformed: u64,
    /// Sensor frames whose seq was not newer than the newest taken: ignored.
    pub stale_seq: u64,
    /// Valid sensor frames that came in one read with a newer one: only the newest is used.
    pub superseded: u64,
    /// Valid frames of another type than Sensor mid-session: ignored.
    pub unexpected: u64,
    /// Sensor frames whose sample time did not advance: taken for their status only.
    pub stale_time: u64,
    /// Cycles after a torque frame that brought no new measurement.
    pub stale_cycles: u64,
    /// Torque frames written whole.
    pub torque_frames: u64,
    /// Torque frames the device rejected, as it last reported (its counter wraps at 2^16).
    pub device_rx_errors: u64,
    /// Device faults raised: a fault status bit, or amplifiers that did not follow ENABLE.
    pub device_faults: u64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, offset_of, size_of};

    #[test]
    fn layouts_match_the_readme() {
        assert_eq!((size_of::<State>(), align_of::<State>()), (288, 8));
        assert_eq!(offset_of!(State, q), 16);
        assert_eq!(offset_of!(State, tip_des_in), 184);
        assert_eq!(offset_of!(State, wake_latency_ns), 208);
        assert_eq!(offset_of!(State, cycle_ns), 216);
        assert_eq!(offset_of!(State, protocol_version), 240);
        assert_eq!(offset_of!(State, flags), 256);
        assert_eq!(offset_of!(State, cycle_cpu_ns), 260);
        assert_eq!(offset_of!(State, traj_seq), 264);
        assert_eq!(offset_of!(State, traj_rejected), 272);
        assert_eq!(offset_of!(State, traj_buffered), 280);
        assert_eq!(offset_of!(State, traj_capacity), 284);
        assert_eq!(size_of::<Setpoint>(), 88);
        assert_eq!(offset_of!(Setpoint, qdd), 64);
        assert_eq!(
            (size_of::<TrajectoryPoint>(), align_of::<TrajectoryPoint>()),
            (104, 8)
        );
        assert_eq!(offset_of!(TrajectoryPoint, token), 0);
        assert_eq!(offset_of!(TrajectoryPoint, seq), 8);
        assert_eq!(offset_of!(TrajectoryPoint, t_ns), 16);
        assert_eq!(offset_of!(TrajectoryPoint, q), 24);
        assert_eq!(offset_of!(TrajectoryPoint, qd), 48);
        assert_eq!(offset_of!(TrajectoryPoint, qdd), 72);
        assert_eq!(offset_of!(TrajectoryPoint, flags), 96);
        assert_eq!(offset_of!(TrajectoryPoint, reserved), 100);
        assert_eq!(size_of::<Command>(), 128);
        assert_eq!(offset_of!(Command, code), 80);
        assert_eq!(offset_of!(Command, name), 96);
        assert_eq!(size_of::<Reply>(), 248);
        assert_eq!(offset_of!(Reply, status), 88);
        assert_eq!(offset_of!(Reply, message), 120);
        assert_eq!(offset_of!(Reply, holder_name), 216);
        assert_eq!(size_of::<Event>(), 32);
        assert_eq!(
            (size_of::<Diagnostics>(), align_of::<Diagnostics>()),
            (1192, 8)
        );
        assert_eq!(offset_of!(Diagnostics, setpoints_rejected), 32);
        assert_eq!(offset_of!(Diagnostics, latency_hist), 120);
        assert_eq!(offset_of!(Diagnostics, cycle_hist), 376);
        assert_eq!(offset_of!(Diagnostics, latency_max_ns), 632);
        assert_eq!(offset_of!(Diagnostics, link), 648);
        assert_eq!(size_of::<LinkCounters>(), 64);
        assert_eq!(offset_of!(Diagnostics, cycle_cpu_hist), 712);
        assert_eq!(offset_of!(Diagnostics, cycle_cpu_max_ns), 968);
        assert_eq!(offset_of!(Diagnostics, points_accepted), 976);
        assert_eq!(offset_of!(Diagnostics, points_rejected), 984);
        assert_eq!(offset_of!(Diagnostics, points_lost), 1080);
        assert_eq!(offset_of!(Diagnostics, traj_underruns), 1088);
        assert_eq!(offset_of!(Diagnostics, traj_completed), 1096);
        assert_eq!(offset_of!(Diagnostics, setpoint_queue_full), 1104);
        assert_eq!(offset_of!(Diagnostics, publish_failed), 1112);
        assert_eq!(offset_of!(Diagnostics, link_detail), 1120);
        assert_eq!(size_of::<LinkDetail>(), 72);
        assert_eq!((size_of::<Limits>(), align_of::<Limits>()), (256, 8));
        assert_eq!(offset_of!(Limits, joint_limit_margin_rad), 168);
        assert_eq!(offset_of!(Limits, qddd_max_rad_s3), 208);
        assert_eq!(offset_of!(Limits, rate_hz), 248);
        assert_eq!(offset_of!(Limits, protocol_version), 252);
        assert_eq!(crate::PointRejection::COUNT, 12);
        assert_eq!(crate::SetpointRejection::COUNT, 7);
    }

    #[test]
    fn text_round_trips_and_truncates_on_a_char_boundary() {
        let t: Text<8> = text("arm-traj");
        assert_eq!(text_str(&t), "arm-traj");
        let t: Text<4> = text("aθθ");
        assert_eq!(text_str(&t), "aθ");
    }
}
