//! The reference trajectory generator: the `ruckig` package (Ruckig's own Python binding of
//! the C++ original, tests/python/requirements.txt) run by tests/python/ruckig_reference.py,
//! many cases in one process. The tests compare the core's generator (rsruckig, a port) and
//! the daemon's motion with it. Ask [`crate::need::require`] for
//! [`crate::need::PY_RUCKIG`] first.

use armd_core::traj::otg::MotionLimits;
use armd_core::traj::Setpoint;
use armd_core::Joints;
use serde_json::{json, Value};
use std::io::Write;
use std::process::{Command, Stdio};

/// Which of the generator's interfaces a case plans with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interface {
    /// To a target state (`Generator::to_rest` when the target is at rest).
    Position,
    /// To a target velocity, wherever that ends (`Generator::to_velocity`; a stop at zero).
    Velocity,
}

/// One motion to plan, and the times (from its start, s) to sample it at.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// The interface.
    pub interface: Interface,
    /// The start state.
    pub from: Setpoint,
    /// The target state (its position unused by the velocity interface).
    pub target: Setpoint,
    /// The limits.
    pub limits: MotionLimits,
    /// The shortest duration, s (the motion is stretched to it when longer than optimal).
    pub minimum_duration: Option<f64>,
    /// When to sample it, s from its start.
    pub times: Vec<f64>,
}

impl Case {
    /// From `from` to rest at `target`, as `Generator::to_rest` plans it.
    pub fn to_rest(from: Setpoint, target: Joints, limits: MotionLimits, min: Option<f64>) -> Self {
        Self {
            interface: Interface::Position,
            from,
            target: Setpoint::rest(target),
            limits,
            minimum_duration: min,
            times: Vec::new(),
        }
    }

    /// From `from` to moving at `velocity`, as `Generator::to_velocity` plans it.
    pub fn to_velocity(from: Setpoint, velocity: Joints, limits: MotionLimits) -> Self {
        Self {
            interface: Interface::Velocity,
            from,
            target: Setpoint {
                q: Joints::zeros(),
                qd: velocity,
                qdd: Joints::zeros(),
            },
            limits,
            minimum_duration: None,
            times: Vec::new(),
        }
    }

    fn to_json(&self) -> Value {
        let v = |x: &Joints| json!([x[0], x[1], x[2]]);
        let state = |s: &Setpoint| json!({"p": v(&s.q), "v": v(&s.qd), "a": v(&s.qdd)});
        let l = &self.limits;
        json!({
            "interface": match self.interface {
                Interface::Position => "position",
                Interface::Velocity => "velocity",
            },
            "current": state(&self.from),
            "target": state(&self.target),
            "max": {"v": v(&l.qd), "a": v(&l.qdd), "j": v(&l.qddd)},
            "minimum_duration": self.minimum_duration,
            "times": self.times,
        })
    }
}

/// What the reference computed for a case.
#[derive(Debug, Clone, PartialEq)]
pub struct Planned {
    /// The motion's duration, s.
    pub duration: f64,
    /// The state at each of the case's times.
    pub samples: Vec<Setpoint>,
}

/// Computes every case with the reference, in one Python process; a case the reference
/// refused is `Err` with its words. Panics when the script cannot run or answers nonsense.
pub fn compute(cases: &[Case]) -> Vec<Result<Planned, String>> {
    let script = crate::workspace::root().join("tests/python/ruckig_reference.py");
    let input = Value::Array(cases.iter().map(Case::to_json).collect()).to_string();
    let mut child = Command::new("python3")
        .arg(&script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("python3 {}: {e}", script.display()));
    // Written from a thread: the script answers as it reads, and both pipes are bounded.
    let mut stdin = child.stdin.take().expect("stdin piped");
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let out = child
        .wait_with_output()
        .expect("ruckig_reference.py's output");
    writer.join().unwrap().expect("write the cases");
    assert!(
        out.status.success(),
        "ruckig_reference.py failed: {}",
        crate::stderr(&out)
    );
    let answer: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("ruckig_reference.py's output is not JSON: {e}"));
    let answers = answer.as_array().expect("a JSON list");
    assert_eq!(answers.len(), cases.len(), "one answer per case");
    answers.iter().map(parse).collect()
}

fn parse(a: &Value) -> Result<Planned, String> {
    if let Some(e) = a.get("error") {
        return Err(e.as_str().unwrap_or("?").to_string());
    }
    let joints = |x: &Value| {
        let n = |i: usize| x[i].as_f64().unwrap_or_else(|| panic!("a number: {x}"));
        Joints::new(n(0), n(1), n(2))
    };
    let samples = a["samples"]
        .as_array()
        .expect("samples")
        .iter()
        .map(|s| Setpoint {
            q: joints(&s["p"]),
            qd: joints(&s["v"]),
            qdd: joints(&s["a"]),
        })
        .collect();
    Ok(Planned {
        duration: a["duration"].as_f64().expect("duration"),
        samples,
    })
}
