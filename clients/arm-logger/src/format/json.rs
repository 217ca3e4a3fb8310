//! The `json` message encoding: one JSON object a sample, described by a JSON schema.

use super::fields::{Kind, Sample, Value, FIELDS, TABLE_ORDER};
use armd_ipc_types::State;
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;
use serde_json::Value as JsonValue;

pub const SCHEMA_NAME: &str = "armd.State";
pub const MESSAGE_ENCODING: &str = "json";
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// One state sample as JSON, the fields of [`FIELDS`] in its order (a code followed by
/// its name). Arrays are joints 1..3 (Foxglove indexes from 0: `q[0]` is joint 1); points
/// are objects `{x, y, z}`; non-finite numbers are `null`.
struct Message<'a>(&'a Sample);

impl Serialize for Message<'_> {
    fn serialize<S: Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        let mut m = ser.serialize_map(Some(FIELDS.len() + 2))?;
        for f in TABLE_ORDER.fields() {
            match (f.kind, (f.get)(self.0)) {
                (Kind::Xyz(_), Value::Three([x, y, z])) => {
                    m.serialize_entry(f.name, &Xyz { x, y, z })?
                }
                (_, Value::Three(v)) => m.serialize_entry(f.name, &v)?,
                (_, Value::Real(x)) => m.serialize_entry(f.name, &x)?,
                (Kind::Code(name_key, name), Value::Int(code)) => {
                    m.serialize_entry(f.name, &code)?;
                    m.serialize_entry(name_key, name(code as u32))?;
                }
                (_, Value::Int(i)) => m.serialize_entry(f.name, &i)?,
            }
        }
        m.end()
    }
}

#[derive(Serialize)]
struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}

/// The JSON schema of the messages.
pub fn schema() -> serde_json::Value {
    use serde_json::json;
    let mut properties = serde_json::Map::new();
    for f in TABLE_ORDER.fields() {
        let d = f.json_description();
        let property = match f.kind {
            Kind::U64 | Kind::U32 | Kind::Code(..) => {
                json!({ "type": "integer", "description": d })
            }
            Kind::F64 => json!({ "type": "number", "description": d }),
            Kind::Joints => json!({
                "type": "array",
                "items": { "type": "number" },
                "minItems": 3,
                "maxItems": 3,
                "description": d,
            }),
            Kind::Xyz(_) => json!({
                "type": "object",
                "description": d,
                "properties": {
                    "x": { "type": "number" },
                    "y": { "type": "number" },
                    "z": { "type": "number" },
                },
                "required": ["x", "y", "z"],
            }),
        };
        properties.insert(f.name.to_string(), property);
        if let Kind::Code(name_key, _) = f.kind {
            let d = format!("{} name", f.name);
            properties.insert(
                name_key.to_string(),
                json!({ "type": "string", "description": d }),
            );
        }
    }
    let required: Vec<&String> = properties.keys().collect();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCHEMA_NAME,
        "description": "armd's state, one sample per control cycle",
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

pub fn encode(out: &mut Vec<u8>, t: f64, s: &State) {
    let sample = Sample { t, state: *s };
    serde_json::to_writer(out, &Message(&sample)).expect("a Vec takes any JSON");
}

/// Reads a message written by [`encode`] (or by an older logger: a field it lacks stays
/// at its default, 0, or NaN for joints and points; `null`, written for a non-finite
/// number, reads as NaN).
pub fn decode(data: &[u8]) -> Option<(f64, State)> {
    let v: JsonValue = serde_json::from_slice(data).ok()?;
    // Not a sample without its sequence number.
    v.get("seq")?.as_u64()?;
    let num = |x: &JsonValue| x.as_f64().unwrap_or(f64::NAN);
    let mut sample = Sample::default();
    for f in TABLE_ORDER.fields() {
        let field = v.get(f.name);
        let value = match f.kind {
            Kind::U64 | Kind::U32 | Kind::Code(..) => {
                Value::Int(field.and_then(JsonValue::as_u64).unwrap_or(0))
            }
            Kind::F64 => Value::Real(field.map_or(0.0, num)),
            Kind::Joints => {
                let mut out = [f64::NAN; 3];
                if let Some(a) = field.and_then(JsonValue::as_array) {
                    for (o, x) in out.iter_mut().zip(a) {
                        *o = num(x);
                    }
                }
                Value::Three(out)
            }
            Kind::Xyz(_) => Value::Three(
                ["x", "y", "z"].map(|c| field.and_then(|p| p.get(c)).map_or(f64::NAN, num)),
            ),
        };
        (f.set)(&mut sample, value);
    }
    Some((sample.t, sample.state))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::format::fields::tests::{assert_every_field, distinct_sample};

    #[test]
    fn the_message_carries_every_field_and_the_schema_describes_each() {
        let s = distinct_sample();
        let mut out = Vec::new();
        encode(&mut out, s.t, &s.state);
        let (t, state) = decode(&out).unwrap();
        assert_every_field(&Sample { t, state }, "json");
        let v: JsonValue = serde_json::from_slice(&out).unwrap();
        let schema = schema();
        for f in &FIELDS {
            assert!(v.get(f.name).is_some(), "{}", f.name);
            assert!(schema["properties"].get(f.name).is_some(), "{}", f.name);
        }
    }

    /// The schema describes the fields files have carried since protocol 2 as it always
    /// has (`json_schema_v2.json`, byte for byte before any field was added).
    #[test]
    fn the_schema_keeps_its_descriptions() {
        let v2: JsonValue = serde_json::from_str(include_str!("json_schema_v2.json")).unwrap();
        let now = schema();
        for (key, value) in v2.as_object().unwrap() {
            match key.as_str() {
                "properties" => {
                    for (name, property) in value.as_object().unwrap() {
                        assert_eq!(&now["properties"][name], property, "{name}");
                    }
                }
                "required" => {
                    for name in value.as_array().unwrap() {
                        assert!(now["required"].as_array().unwrap().contains(name));
                    }
                }
                _ => assert_eq!(&now[key], value, "{key}"),
            }
        }
        if now["properties"].as_object().unwrap().len() == 23 {
            let text = serde_json::to_string(&now).unwrap();
            assert_eq!(text, include_str!("json_schema_v2.json").trim_end());
        }
    }

    /// A message's bytes are those every logger of protocol 2 wrote.
    #[test]
    fn a_message_is_unchanged() {
        let state = State {
            seq: 1813,
            t_ns: 4_043_179_567_996,
            mode: 1,
            controller: 3,
            q: [0.0, 3.25, 1.5],
            qd: [f64::NAN, 1e-9, -2.5],
            tip_in: [13.5, 0.0, 8.0],
            wake_latency_ns: 102_400,
            cycle_ns: 14_000,
            cycle_cpu_ns: 11_300,
            overruns: 103,
            faults: 8,
            flags: 257,
            ..State::default()
        };
        let mut out = Vec::new();
        encode(&mut out, 0.25, &state);
        // (A field added later goes after `flags`.)
        let v2 = r#"{"seq":1813,"t_ns":4043179567996,"t":0.25,"mode":1,"mode_name":"hold","controller":3,"controller_name":"pid-ff","q":[0.0,3.25,1.5],"qd":[null,1e-9,-2.5],"q_des":[0.0,0.0,0.0],"qd_des":[0.0,0.0,0.0],"qdd_des":[0.0,0.0,0.0],"tau":[0.0,0.0,0.0],"tip":{"x":13.5,"y":0.0,"z":8.0},"tip_des":{"x":0.0,"y":0.0,"z":0.0},"wake_latency_us":102.4,"cycle_us":14.0,"cycle_cpu_us":11.3,"traj_buffered":0,"overruns":103,"setpoints_rejected":0,"faults":8,"flags":257"#;
        let text = String::from_utf8(out).unwrap();
        assert!(text.starts_with(v2), "{text}");
    }
}
