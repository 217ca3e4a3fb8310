//! The `cdr` message encoding: `armd_msgs/msg/State` in the ROS 2 wire format (OMG CDR,
//! little-endian, with the 4-byte encapsulation header `00 01 00 00`), described by its
//! `.msg` definition (schema encoding `ros2msg`), as rosbag2's MCAP storage writes it.
//!
//! Every field is fixed-size and in an order that needs no padding, so each message is
//! exactly 280 bytes long (the 4-byte header and 276 of fields) and a field's offset can be read off the definition.
//! The field names are the JSON encoding's (less its two name strings, which the codes
//! give), so the same Foxglove plot path works on both.

use super::fields::{Kind, Layout, Sample, Value};
use armd_ipc_types::State;
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::ser::{SerializeTuple, Serializer};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

pub const SCHEMA_NAME: &str = "armd_msgs/msg/State";
pub const MESSAGE_ENCODING: &str = "cdr";
pub const SCHEMA_ENCODING: &str = "ros2msg";

/// The definition's header: the units the fields do not state themselves.
const HEADER: &str = "\
# armd's state, one sample per control cycle. Joints 1, 2, 3; angles rad, speeds rad/s,
# accelerations rad/s^2, torques N.m, positions inches.
";

/// The definitions the message's depends on, after rosbag2's separator line and `MSG:`
/// header.
const DEPENDENCIES: &str = "\
================================================================================
MSG: armd_msgs/Xyz
float64 x
float64 y
float64 z
";

/// The CDR message's order of the fields, as files have had it since protocol 2: the
/// table's, but `traj_buffered` (a u32) after the u64 counters, so that no field needs
/// padding. A field added to the table goes after `flags`.
pub static LAYOUT: Layout = Layout::moved(&[("traj_buffered", "setpoints_rejected")]);

/// The message definition, as ROS 2 writes one with its dependencies: one line a field
/// of [`LAYOUT`], its comment aligned.
pub fn schema() -> String {
    let mut out = HEADER.to_string();
    for f in LAYOUT.fields() {
        let ty = match f.kind {
            Kind::U64 => "uint64",
            Kind::U32 | Kind::Code(..) => "uint32",
            Kind::F64 => "float64",
            Kind::Joints => "float64[3]",
            Kind::Xyz(_) => "armd_msgs/Xyz",
        };
        let decl = format!("{ty} {}", f.name);
        let _ = writeln!(out, "{decl:<23} # {}", f.cdr_comment());
    }
    out.push_str(DEPENDENCIES);
    out
}

/// A sample as CDR serializes it: the fields of [`LAYOUT`] one after the other (a struct
/// in CDR is its fields in order; a fixed array, three numbers).
struct Message(Sample);

impl Serialize for Message {
    fn serialize<S: Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        let fields = LAYOUT.fields();
        let mut t = ser.serialize_tuple(fields.len())?;
        for f in fields {
            match (f.kind, (f.get)(&self.0)) {
                (Kind::U32 | Kind::Code(..), Value::Int(i)) => t.serialize_element(&(i as u32))?,
                (_, Value::Int(i)) => t.serialize_element(&i)?,
                (_, Value::Real(x)) => t.serialize_element(&x)?,
                (_, Value::Three(v)) => t.serialize_element(&v)?,
            }
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Message {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Fields;
        impl<'de> Visitor<'de> for Fields {
            type Value = Sample;

            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(SCHEMA_NAME)
            }

            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Sample, A::Error> {
                let mut sample = Sample::default();
                for (i, f) in LAYOUT.fields().iter().enumerate() {
                    let short = || de::Error::invalid_length(i, &self);
                    let value = match f.kind {
                        Kind::U64 => Value::Int(seq.next_element::<u64>()?.ok_or_else(short)?),
                        Kind::U32 | Kind::Code(..) => {
                            Value::Int(u64::from(seq.next_element::<u32>()?.ok_or_else(short)?))
                        }
                        Kind::F64 => Value::Real(seq.next_element()?.ok_or_else(short)?),
                        Kind::Joints | Kind::Xyz(_) => {
                            Value::Three(seq.next_element()?.ok_or_else(short)?)
                        }
                    };
                    (f.set)(&mut sample, value);
                }
                Ok(sample)
            }
        }
        d.deserialize_tuple(LAYOUT.fields().len(), Fields)
            .map(Message)
    }
}

pub fn encode(out: &mut Vec<u8>, t: f64, s: &State) {
    let msg = Message(Sample { t, state: *s });
    ::cdr::serialize_into::<_, _, _, ::cdr::CdrLe>(out, &msg, ::cdr::Infinite)
        .expect("a Vec takes any fixed-size message");
}

/// Reads a message written by [`encode`]; `None` for one too short.
pub fn decode(data: &[u8]) -> Option<(f64, State)> {
    let Message(m) = ::cdr::deserialize(data).ok()?;
    Some((m.t, m.state))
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

    /// The schema declares exactly the fields the message holds, in order: those of
    /// protocol 2 first, as they always were (`cdr_schema_v2.msg`).
    #[test]
    fn the_schema_lists_the_fields_in_order() {
        let schema = schema();
        let main = schema.split("=====").next().unwrap();
        let fields: Vec<&str> = main
            .lines()
            .map(|l| l.split('#').next().unwrap().trim())
            .filter(|l| !l.is_empty())
            .map(|l| l.split_whitespace().nth(1).unwrap())
            .collect();
        let layout: Vec<&str> = LAYOUT.fields().iter().map(|f| f.name).collect();
        assert_eq!(fields, layout);
        assert_eq!(fields[0], "seq");
        assert_eq!(fields[20], "flags");
        let v2 = include_str!("cdr_schema_v2.msg");
        let (v2_main, v2_deps) = v2.split_once("=====").unwrap();
        assert!(main.starts_with(v2_main), "{schema}");
        assert!(schema.ends_with(v2_deps));
        if fields.len() == 21 {
            assert_eq!(schema, v2);
        }
    }

    #[test]
    fn the_message_carries_every_field() {
        use crate::format::fields::tests::{assert_every_field, distinct_sample};
        let s = distinct_sample();
        let mut out = Vec::new();
        encode(&mut out, s.t, &s.state);
        let (t, state) = decode(&out).unwrap();
        assert_every_field(&Sample { t, state }, "cdr");
        for f in &crate::format::fields::FIELDS {
            assert!(schema().contains(&format!(" {} ", f.name)), "{}", f.name);
        }
    }
}
