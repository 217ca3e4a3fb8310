//! The `cdr` message encoding: `armd_msgs/msg/State` in the ROS 2 wire format (OMG CDR,
//! little-endian, with the 4-byte encapsulation header `00 01 00 00`), described by its
//! `.msg` definition (schema encoding `ros2msg`), as rosbag2's MCAP storage writes it.
//!
//! Every field is fixed-size and in an order that needs no padding, so each message is
//! exactly 280 bytes long (the 4-byte header and 276 of fields) and a field's offset can be read off the definition.
//! The field names are the JSON encoding's (less its two name strings, which the codes
//! give), so the same Foxglove plot path works on both.

use armd_ipc_types::State;
use serde::{Deserialize, Serialize};

pub const SCHEMA_NAME: &str = "armd_msgs/msg/State";
pub const MESSAGE_ENCODING: &str = "cdr";
pub const SCHEMA_ENCODING: &str = "ros2msg";

/// The message definition, as ROS 2 writes one with its dependencies (the separator line
/// and `MSG:` header are rosbag2's).
pub const SCHEMA: &str = "\
# armd's state, one sample per control cycle. Joints 1, 2, 3; angles rad, speeds rad/s,
# accelerations rad/s^2, torques N.m, positions inches.
uint64 seq              # cycle counter: +1 per cycle, from 0 at the daemon's start
uint64 t_ns             # the cycle's deadline, ns, CLOCK_MONOTONIC (also the log time)
float64 t               # seconds since the segment's first sample
uint32 mode             # 0 disabled, 1 hold, 2 tracking, 3 moving, 4 faulted, 5 e-stopped
uint32 controller       # 0 off, 1 pd, 2 pid, 3 pid-ff, 4 model-ff, 5 ctc
float64[3] q            # measured joint angles
float64[3] qd           # estimated joint speeds
float64[3] q_des        # desired joint angles
float64[3] qd_des       # desired joint speeds
float64[3] qdd_des      # desired joint accelerations
float64[3] tau          # commanded torques after saturation
armd_msgs/Xyz tip       # tip position FK(q)
armd_msgs/Xyz tip_des   # desired tip position FK(q_des)
float64 wake_latency_us # how late the cycle woke after its deadline, us
float64 cycle_us        # wall-clock time of the previous cycle (preemption included), us
float64 cycle_cpu_us    # CPU time of the control thread in the previous cycle, us
uint64 overruns         # deadlines missed since the daemon started
uint64 setpoints_rejected # setpoints rejected since the daemon started
uint32 traj_buffered    # trajectory points waiting in the daemon's buffer
uint32 faults           # latched fault bits
uint32 flags            # flag bits of this cycle
================================================================================
MSG: armd_msgs/Xyz
float64 x
float64 y
float64 z
";

/// The fields in the order of [`SCHEMA`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct StateCdr {
    seq: u64,
    t_ns: u64,
    t: f64,
    mode: u32,
    controller: u32,
    q: [f64; 3],
    qd: [f64; 3],
    q_des: [f64; 3],
    qd_des: [f64; 3],
    qdd_des: [f64; 3],
    tau: [f64; 3],
    tip: [f64; 3],
    tip_des: [f64; 3],
    wake_latency_us: f64,
    cycle_us: f64,
    cycle_cpu_us: f64,
    overruns: u64,
    setpoints_rejected: u64,
    traj_buffered: u32,
    faults: u32,
    flags: u32,
}

pub fn encode(out: &mut Vec<u8>, t: f64, s: &State) {
    let msg = StateCdr {
        seq: s.seq,
        t_ns: s.t_ns,
        t,
        mode: s.mode,
        controller: s.controller,
        q: s.q,
        qd: s.qd,
        q_des: s.q_des,
        qd_des: s.qd_des,
        qdd_des: s.qdd_des,
        tau: s.tau,
        tip: s.tip_in,
        tip_des: s.tip_des_in,
        wake_latency_us: s.wake_latency_ns as f64 / 1000.0,
        cycle_us: s.cycle_ns as f64 / 1000.0,
        cycle_cpu_us: f64::from(s.cycle_cpu_ns) / 1000.0,
        overruns: s.overruns,
        setpoints_rejected: s.setpoints_rejected,
        traj_buffered: s.traj_buffered,
        faults: s.faults,
        flags: s.flags,
    };
    ::cdr::serialize_into::<_, _, _, ::cdr::CdrLe>(out, &msg, ::cdr::Infinite)
        .expect("a Vec takes any fixed-size message");
}

pub fn decode(data: &[u8]) -> Option<(f64, State)> {
    let m: StateCdr = ::cdr::deserialize(data).ok()?;
    let ns = |us: f64| (us * 1000.0).round().max(0.0) as u64;
    let state = State {
        seq: m.seq,
        t_ns: m.t_ns,
        mode: m.mode,
        controller: m.controller,
        q: m.q,
        qd: m.qd,
        q_des: m.q_des,
        qd_des: m.qd_des,
        qdd_des: m.qdd_des,
        tau: m.tau,
        tip_in: m.tip,
        tip_des_in: m.tip_des,
        wake_latency_ns: ns(m.wake_latency_us),
        cycle_ns: ns(m.cycle_us),
        cycle_cpu_ns: ns(m.cycle_cpu_us) as u32,
        overruns: m.overruns,
        setpoints_rejected: m.setpoints_rejected,
        traj_buffered: m.traj_buffered,
        faults: m.faults,
        flags: m.flags,
        ..State::default()
    };
    Some((m.t, state))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MESSAGE_BYTES: usize = 280;

    fn sample() -> State {
        State {
            seq: 0x0102_0304_0506_0708,
            t_ns: 5_000_000_123,
            mode: 2,
            controller: 5,
            q: [0.25, -1.5, f64::NAN],
            tau: [1.0, -2.0, 3.0],
            tip_in: [13.5, 0.0, 8.0],
            wake_latency_ns: 12_345,
            cycle_ns: 20_000,
            cycle_cpu_ns: 9_000,
            overruns: 7,
            setpoints_rejected: 3,
            traj_buffered: 4096,
            faults: 0x10,
            flags: 0x3,
            ..State::default()
        }
    }

    /// Offsets computed from the definition by CDR's rules (each primitive aligned to its
    /// size, counted from after the header), independently of the serializer.
    #[test]
    fn the_bytes_are_the_definition_laid_out_by_cdr_rules() {
        let mut out = Vec::new();
        encode(&mut out, 0.5, &sample());
        assert_eq!(out.len(), MESSAGE_BYTES);
        assert_eq!(out[..4], [0x00, 0x01, 0x00, 0x00], "CDR_LE encapsulation");
        let body = &out[4..];
        let u64_at = |o: usize| u64::from_le_bytes(body[o..o + 8].try_into().unwrap());
        let u32_at = |o: usize| u32::from_le_bytes(body[o..o + 4].try_into().unwrap());
        let f64_at = |o: usize| f64::from_le_bytes(body[o..o + 8].try_into().unwrap());
        assert_eq!(u64_at(0), 0x0102_0304_0506_0708);
        assert_eq!(u64_at(8), 5_000_000_123);
        assert_eq!(f64_at(16), 0.5);
        assert_eq!((u32_at(24), u32_at(28)), (2, 5));
        // q at 32, qd 56, q_des 80, qd_des 104, qdd_des 128, tau 152, tip 176, tip_des 200.
        assert_eq!((f64_at(32), f64_at(40)), (0.25, -1.5));
        assert!(f64_at(48).is_nan());
        assert_eq!([f64_at(152), f64_at(160), f64_at(168)], [1.0, -2.0, 3.0]);
        assert_eq!([f64_at(176), f64_at(184), f64_at(192)], [13.5, 0.0, 8.0]);
        assert_eq!(f64_at(224), 12.345, "wake_latency_us");
        assert_eq!((f64_at(232), f64_at(240)), (20.0, 9.0));
        assert_eq!((u64_at(248), u64_at(256)), (7, 3));
        assert_eq!((u32_at(264), u32_at(268), u32_at(272)), (4096, 0x10, 0x3));
        assert_eq!(body.len(), 276);
    }

    #[test]
    fn a_message_decodes_to_the_sample() {
        let mut out = Vec::new();
        encode(&mut out, 0.5, &sample());
        let (t, s) = decode(&out).unwrap();
        assert_eq!(t, 0.5);
        let want = sample();
        assert_eq!(
            (s.seq, s.t_ns, s.mode, s.controller),
            (want.seq, want.t_ns, 2, 5)
        );
        assert_eq!(s.q[..2], want.q[..2]);
        assert!(s.q[2].is_nan());
        assert_eq!(s.tip_in, want.tip_in);
        assert_eq!(
            (s.wake_latency_ns, s.cycle_ns, s.cycle_cpu_ns),
            (12_345, 20_000, 9_000)
        );
        assert_eq!((s.traj_buffered, s.faults, s.flags), (4096, 0x10, 0x3));
        assert!(decode(&out[..100]).is_none(), "a short message is refused");
    }

    /// The schema declares exactly the fields the struct writes, in order.
    #[test]
    fn the_schema_lists_the_fields_in_order() {
        let main = SCHEMA.split("=====").next().unwrap();
        let fields: Vec<&str> = main
            .lines()
            .map(|l| l.split('#').next().unwrap().trim())
            .filter(|l| !l.is_empty())
            .map(|l| l.split_whitespace().nth(1).unwrap())
            .collect();
        let mut out = Vec::new();
        encode(&mut out, 0.0, &State::default());
        let json = serde_json::to_value(::cdr::deserialize::<StateCdr>(&out).unwrap()).unwrap();
        let keys: Vec<&String> = json.as_object().unwrap().keys().collect();
        let mut sorted = fields.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, keys, "the same set of fields");
        assert_eq!(fields.len(), 21);
        assert_eq!(fields[0], "seq");
        assert_eq!(fields[20], "flags");
    }
}
