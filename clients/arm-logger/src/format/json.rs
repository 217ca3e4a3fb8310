//! The `json` message encoding: one JSON object a sample, described by a JSON schema.

use armd_ipc_types::{ControllerCode, Mode, State};
use serde::Serialize;
use serde_json::Value;

pub const SCHEMA_NAME: &str = "armd.State";
pub const MESSAGE_ENCODING: &str = "json";
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// One state sample as JSON. Arrays are joints 1..3 (Foxglove indexes from 0:
/// `q[0]` is joint 1); non-finite numbers are `null`.
#[derive(Serialize)]
pub struct StateMsg {
    pub seq: u64,
    pub t_ns: u64,
    /// Seconds since the segment's first sample (the CSV's `t`).
    pub t: f64,
    pub mode: u32,
    pub mode_name: &'static str,
    pub controller: u32,
    pub controller_name: &'static str,
    pub q: [f64; 3],
    pub qd: [f64; 3],
    pub q_des: [f64; 3],
    pub qd_des: [f64; 3],
    pub qdd_des: [f64; 3],
    pub tau: [f64; 3],
    pub tip: Xyz,
    pub tip_des: Xyz,
    pub wake_latency_us: f64,
    pub cycle_us: f64,
    pub cycle_cpu_us: f64,
    pub traj_buffered: u32,
    pub overruns: u64,
    pub setpoints_rejected: u64,
    pub faults: u32,
    pub flags: u32,
}

#[derive(Serialize)]
pub struct Xyz {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Xyz {
    fn from(v: [f64; 3]) -> Self {
        Self {
            x: v[0],
            y: v[1],
            z: v[2],
        }
    }
}

impl StateMsg {
    pub fn new(t: f64, s: &State) -> Self {
        Self {
            seq: s.seq,
            t_ns: s.t_ns,
            t,
            mode: s.mode,
            mode_name: Mode::from_code(s.mode).map_or("unknown", |m| m.text()),
            controller: s.controller,
            controller_name: ControllerCode::from_code(s.controller)
                .map_or("unknown", |c| c.text()),
            q: s.q,
            qd: s.qd,
            q_des: s.q_des,
            qd_des: s.qd_des,
            qdd_des: s.qdd_des,
            tau: s.tau,
            tip: Xyz::from(s.tip_in),
            tip_des: Xyz::from(s.tip_des_in),
            wake_latency_us: s.wake_latency_ns as f64 / 1000.0,
            cycle_us: s.cycle_ns as f64 / 1000.0,
            cycle_cpu_us: f64::from(s.cycle_cpu_ns) / 1000.0,
            traj_buffered: s.traj_buffered,
            overruns: s.overruns,
            setpoints_rejected: s.setpoints_rejected,
            faults: s.faults,
            flags: s.flags,
        }
    }
}

/// The JSON schema of [`StateMsg`].
pub fn schema() -> serde_json::Value {
    use serde_json::json;
    let int = |d: &str| json!({ "type": "integer", "description": d });
    let num = |d: &str| json!({ "type": "number", "description": d });
    let joints = |d: &str| {
        json!({
            "type": "array",
            "items": { "type": "number" },
            "minItems": 3,
            "maxItems": 3,
            "description": format!("{d}, joints 1, 2, 3"),
        })
    };
    let xyz = |d: &str| {
        json!({
            "type": "object",
            "description": d,
            "properties": {
                "x": { "type": "number" },
                "y": { "type": "number" },
                "z": { "type": "number" },
            },
            "required": ["x", "y", "z"],
        })
    };
    let properties = json!({
        "seq": int("cycle counter: +1 per cycle, from 0 at the daemon's start"),
        "t_ns": int("the cycle's deadline, ns, CLOCK_MONOTONIC (also the log time)"),
        "t": num("seconds since the segment's first sample"),
        "mode": int("mode code: 0 disabled, 1 hold, 2 tracking, 3 moving, 4 faulted, 5 e-stopped"),
        "mode_name": { "type": "string", "description": "mode name" },
        "controller": int("controller code: 0 off, 1 pd, 2 pid, 3 pid-ff, 4 model-ff, 5 ctc"),
        "controller_name": { "type": "string", "description": "controller name" },
        "q": joints("measured joint angles, rad"),
        "qd": joints("estimated joint speeds, rad/s"),
        "q_des": joints("desired joint angles, rad"),
        "qd_des": joints("desired joint speeds, rad/s"),
        "qdd_des": joints("desired joint accelerations, rad/s²"),
        "tau": joints("commanded torques after saturation, N·m"),
        "tip": xyz("tip position FK(q), inches"),
        "tip_des": xyz("desired tip position FK(q_des), inches"),
        "wake_latency_us": num("how late the cycle woke after its deadline, µs"),
        "cycle_us": num("wall-clock time of the previous cycle (preemption included), µs"),
        "cycle_cpu_us": num("CPU time of the control thread in the previous cycle, µs"),
        "traj_buffered": int("trajectory points waiting in the daemon's buffer"),
        "overruns": int("deadlines missed since the daemon started"),
        "setpoints_rejected": int("setpoints rejected since the daemon started"),
        "faults": int("latched fault bits"),
        "flags": int("flag bits of this cycle"),
    });
    let required: Vec<&String> = properties.as_object().unwrap().keys().collect();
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
    serde_json::to_writer(out, &StateMsg::new(t, s)).expect("a Vec takes any JSON");
}

/// Reads a message written by [`encode`] (or by an older logger: a field it lacks stays
/// at its default; `null`, written for a non-finite number, reads as NaN).
pub fn decode(data: &[u8]) -> Option<(f64, State)> {
    let v: Value = serde_json::from_slice(data).ok()?;
    let seq = v.get("seq")?.as_u64()?;
    let int = |k: &str| v.get(k).and_then(Value::as_u64).unwrap_or(0);
    let num = |k: &str| v.get(k).map_or(0.0, |x| x.as_f64().unwrap_or(f64::NAN));
    let joints = |k: &str| {
        let mut out = [f64::NAN; 3];
        if let Some(a) = v.get(k).and_then(Value::as_array) {
            for (o, x) in out.iter_mut().zip(a) {
                *o = x.as_f64().unwrap_or(f64::NAN);
            }
        }
        out
    };
    let xyz = |k: &str| {
        let p = v.get(k);
        ["x", "y", "z"].map(|c| {
            p.and_then(|p| p.get(c))
                .map_or(f64::NAN, |x| x.as_f64().unwrap_or(f64::NAN))
        })
    };
    let ns = |k: &str| (num(k) * 1000.0).round().max(0.0) as u64;
    let state = State {
        seq,
        t_ns: int("t_ns"),
        mode: int("mode") as u32,
        controller: int("controller") as u32,
        q: joints("q"),
        qd: joints("qd"),
        q_des: joints("q_des"),
        qd_des: joints("qd_des"),
        qdd_des: joints("qdd_des"),
        tau: joints("tau"),
        tip_in: xyz("tip"),
        tip_des_in: xyz("tip_des"),
        wake_latency_ns: ns("wake_latency_us"),
        cycle_ns: ns("cycle_us"),
        cycle_cpu_ns: ns("cycle_cpu_us") as u32,
        traj_buffered: int("traj_buffered") as u32,
        overruns: int("overruns"),
        setpoints_rejected: int("setpoints_rejected"),
        faults: int("faults") as u32,
        flags: int("flags") as u32,
        ..State::default()
    };
    Some((num("t"), state))
}
