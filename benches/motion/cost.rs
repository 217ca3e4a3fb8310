//! What the generator costs, call by call: `to_rest` and `to_velocity` (a stop) from random
//! moving states, `Motion::eval` at random times, and the supervisor's whole `desired()`
//! per cycle while a move runs; beside the C++ Ruckig of the reference tests (pip `ruckig`)
//! timing itself on the same machine, when it is installed.

use super::Rng;
use armd_core::model::Kinematics;
use armd_core::supervisor::{Limits, Pace, Supervisor};
use armd_core::traj::{Generator, Motion, Setpoint};
use armd_core::Joints;
use std::hint::black_box;
use std::process::{Command, Stdio};
use std::time::Instant;

/// Per-call times, ns, sorted.
pub struct Times(pub Vec<u64>);

impl Times {
    fn new(mut v: Vec<u64>) -> Self {
        v.sort_unstable();
        Self(v)
    }
    /// The value at rank round((n−1)·q), µs.
    pub fn at(&self, q: f64) -> f64 {
        let i = ((self.0.len() - 1) as f64 * q).round() as usize;
        self.0[i] as f64 / 1e3
    }
    pub fn max(&self) -> f64 {
        self.at(1.0)
    }
    pub fn mean(&self) -> f64 {
        self.0.iter().sum::<u64>() as f64 / self.0.len() as f64 / 1e3
    }
    pub fn calls(&self) -> usize {
        self.0.len()
    }
}

pub struct Costs {
    pub clock: Times,
    pub to_rest: Times,
    pub to_velocity: Times,
    pub eval: Times,
    pub desired: Times,
    pub move_joint: Times,
    /// Plans the generator refused (to rest, stops), reported beside the times.
    pub failed: (usize, usize),
    /// The C++ Ruckig's own `calculation_duration`: to rest, and a stop.
    pub reference: Option<(Times, Times)>,
    pub reference_version: String,
}

/// A random state: anywhere within the soft limits, moving at up to the motion speed and
/// acceleration limits either way.
fn state(rng: &mut Rng, l: &Limits) -> Setpoint {
    let m = &l.motion;
    Setpoint {
        q: rng.pose(l),
        qd: Joints::from_fn(|i, _| rng.within(-m.qd[i], m.qd[i])),
        qdd: Joints::from_fn(|i, _| rng.within(-m.qdd[i], m.qdd[i])),
    }
}

fn timed<T>(f: impl FnOnce() -> T) -> (T, u64) {
    let t = Instant::now();
    let r = f();
    (r, t.elapsed().as_nanos() as u64)
}

pub fn measure(l: &Limits, rng: &mut Rng, calls: usize) -> Costs {
    let inputs: Vec<(Setpoint, Joints)> =
        (0..calls).map(|_| (state(rng, l), rng.pose(l))).collect();
    let mut gen = Generator::new(l.period_s);
    let mut m = Motion::default();
    // Warm-up: the first plan sizes the trajectory's storage; caches and branch predictors.
    for (s, q) in inputs.iter().take(1000) {
        let _ = gen.to_rest(0.0, s, q, &l.motion, None, &mut m);
    }
    let clock = Times::new((0..calls).map(|_| timed(|| ()).1).collect());
    let mut failed = (0, 0);
    let mut motions = Vec::with_capacity(calls);
    let mut to_rest = Vec::with_capacity(calls);
    for (s, q) in &inputs {
        let (r, ns) = timed(|| gen.to_rest(0.0, black_box(s), q, &l.motion, None, &mut m));
        failed.0 += usize::from(r.is_err());
        to_rest.push(ns);
        motions.push(m.clone());
    }
    let mut to_velocity = Vec::with_capacity(calls);
    for (s, _) in &inputs {
        let (r, ns) =
            timed(|| gen.to_velocity(0.0, black_box(s), &Joints::zeros(), &l.motion, &mut m));
        failed.1 += usize::from(r.is_err());
        to_velocity.push(ns);
    }
    let eval = motions
        .iter()
        .map(|m| {
            let t = rng.within(0.0, m.duration());
            let (s, ns) = timed(|| m.eval(black_box(t)));
            black_box(s);
            ns
        })
        .collect();
    let (desired, move_joint) = supervisor(l, rng, calls);
    let (reference, reference_version) = match reference(l, calls) {
        Some((a, b, v)) => (Some((a, b)), v),
        None => (None, String::new()),
    };
    Costs {
        clock,
        to_rest: Times::new(to_rest),
        to_velocity: Times::new(to_velocity),
        eval: Times::new(eval),
        desired: Times::new(desired),
        move_joint: Times::new(move_joint),
        failed,
        reference,
        reference_version,
    }
}

/// The supervisor's `desired()` every 1 ms cycle of time-optimal moves between random poses
/// (the Moving cycles only), until `cycles` are timed; and each `move_joint` (the plan and
/// its checks: limits, overshoot).
fn supervisor(l: &Limits, rng: &mut Rng, cycles: usize) -> (Vec<u64>, Vec<u64>) {
    let q0 = rng.pose(l);
    let mut s = Supervisor::new(*l, Kinematics::default(), q0, 7);
    s.enable(0, &q0).expect("a pose within the limits enables");
    let (mut desired, mut moves) = (Vec::with_capacity(cycles), Vec::new());
    let mut now: u64 = 0;
    let mut here = q0;
    while desired.len() < cycles {
        let target = rng.pose(l);
        let (r, ns) = timed(|| s.move_joint(now, &Setpoint::rest(here), &target, Pace::optimal()));
        r.expect("a move from rest between poses within the limits is accepted");
        moves.push(ns);
        while s.mode() == armd_ipc_types::Mode::Moving {
            now += 1_000_000;
            let (d, ns) = timed(|| s.desired(black_box(now)));
            black_box(d);
            desired.push(ns);
            while s.events.pop().is_some() {}
        }
        // The last call ended the move (Hold): it is not a Moving cycle.
        desired.pop();
        here = target;
    }
    (desired, moves)
}

/// The C++ Ruckig's timing of itself (`OutputParameter.calculation_duration`, its own
/// steady clock around the calculation, in `update`), through its Python module, on
/// states drawn as [`state`] draws them; `None` when python3 or the module is missing.
fn reference(l: &Limits, calls: usize) -> Option<(Times, Times, String)> {
    let m = &l.motion;
    let v = |x: &Joints| format!("[{},{},{}]", x[0], x[1], x[2]);
    let args = [
        calls.to_string(),
        v(&l.q_min),
        v(&l.q_max),
        v(&m.qd),
        v(&m.qdd),
        v(&m.qddd),
    ];
    let out = Command::new("python3")
        .arg("-c")
        .arg(REFERENCE_PY)
        .args(args)
        .stderr(Stdio::null())
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    let version = lines.next()?.to_string();
    let mut read = || -> Option<Times> {
        let ns = lines
            .next()?
            .split_whitespace()
            .map(|x| x.parse::<f64>().map(|us| (us * 1e3).round() as u64))
            .collect::<Result<Vec<_>, _>>()
            .ok()?;
        Some(Times::new(ns))
    };
    let (a, b) = (read()?, read()?);
    Some((a, b, version))
}

const REFERENCE_PY: &str = r#"
import json, random, sys
import ruckig
from ruckig import ControlInterface, InputParameter, OutputParameter, Ruckig
n = int(sys.argv[1])
lo, hi, qd, qdd, qddd = (json.loads(a) for a in sys.argv[2:7])
otg = Ruckig(3, 0.001)
def run(velocity):
    out = OutputParameter(3)
    times = []
    for k in range(n + 1000):
        inp = InputParameter(3)
        inp.current_position = [random.uniform(lo[i], hi[i]) for i in range(3)]
        inp.current_velocity = [random.uniform(-qd[i], qd[i]) for i in range(3)]
        inp.current_acceleration = [random.uniform(-qdd[i], qdd[i]) for i in range(3)]
        inp.target_position = [random.uniform(lo[i], hi[i]) for i in range(3)]
        inp.target_velocity = [0.0] * 3
        inp.target_acceleration = [0.0] * 3
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = qd, qdd, qddd
        if velocity:
            inp.control_interface = ControlInterface.Velocity
        otg.update(inp, out)
        if k >= 1000:
            times.append(out.calculation_duration)
    return " ".join(repr(t) for t in times)
print(getattr(ruckig, "__version__", "?"))
print(run(False))
print(run(True))
"#;
