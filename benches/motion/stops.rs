//! Stops before and after: the old quintic stop (before.rs) against the jerk-limited stop
//! the supervisor plans now (`plan_stop`: `Generator::to_velocity` to zero at the motion
//! limits), from full speed and from the states of the report's paths where a buffer
//! running dry or a `hold` would stop them.

use super::before;
use armd_core::model::Kinematics;
use armd_core::supervisor::Limits;
use armd_core::traj::{CartesianPath, Generator, Motion, Segment, Setpoint, Trajectory};
use armd_core::Joints;

/// The control period the differences are taken over, s (1 kHz).
const CYCLE_S: f64 = 1e-3;
/// Step of the sampled peaks of the new stop, s: its jerk is piecewise constant and each
/// piece lasts longer than this.
const FINE_S: f64 = 1e-5;

/// One stop's figures; every figure the largest over the joints.
pub struct StopFigures {
    pub time_s: f64,
    pub distance_rad: f64,
    /// Peak |q̈|, rad/s²: analytic (before) or sampled every 10 µs (after).
    pub peak_acc: f64,
    /// Peak |q⃛|, rad/s³: analytic (before) or the generator's commanded jerk (after).
    pub peak_jerk: f64,
    /// Peak |Δq̈|/Δt between consecutive 1 kHz cycles, rad/s³.
    pub peak_jerk_1khz: f64,
}

pub struct StopCase {
    pub name: String,
    /// Largest |q̇| of the state stopped from, rad/s.
    pub speed: f64,
    pub before: StopFigures,
    pub after: StopFigures,
}

/// The states stopped from, named.
pub fn cases(l: &Limits) -> Vec<(String, Setpoint)> {
    let mid = (l.q_min + l.q_max) / 2.0;
    let full = Setpoint {
        q: mid,
        qd: l.motion.qd,
        qdd: Joints::zeros(),
    };
    let mut out = vec![(
        "full speed: every joint at its motion speed limit".to_string(),
        full,
    )];
    for j in 0..3 {
        let mut s = Setpoint::rest(mid);
        s.qd[j] = l.motion.qd[j];
        out.push((format!("full speed, joint {} alone", j + 1), s));
    }
    let k = Kinematics::default();
    for (name, path) in [
        ("circle", CartesianPath::report_circle(k)),
        ("figure-eight", CartesianPath::report_infinity(k)),
    ] {
        let states = sampled(&path);
        let fastest = states
            .iter()
            .max_by(|a, b| a.qd.amax().total_cmp(&b.qd.amax()))
            .copied();
        let braking = states
            .iter()
            .max_by(|a, b| a.qdd.amax().total_cmp(&b.qdd.amax()))
            .copied();
        if let (Some(f), Some(b)) = (fastest, braking) {
            out.push((format!("report's {name}, its fastest point"), f));
            out.push((format!("report's {name}, its largest acceleration"), b));
        }
        // Slow and decelerating: 50 ms before the path's end.
        if let Ok(s) = path.sample(path.duration() - 0.05) {
            out.push((format!("report's {name}, 50 ms before its end"), s));
        }
    }
    // The report's move to its start pose (3 s, hanging → upright), half way: its peak speed.
    let down = Joints::new(0.0, std::f64::consts::PI, std::f64::consts::FRAC_PI_2);
    let m = Segment::to_rest(0.0, &Setpoint::rest(down), Joints::zeros(), 3.0);
    out.push((
        "report's 3 s move (hanging → upright), half way".to_string(),
        m.eval(1.5),
    ));
    out
}

fn sampled(path: &CartesianPath) -> Vec<Setpoint> {
    let n = (path.duration() / CYCLE_S) as usize;
    (0..=n)
        .filter_map(|k| path.sample(k as f64 * CYCLE_S).ok())
        .collect()
}

/// Both stops from each case. The limits' soft joint limits are set far away: both
/// versions end a stop on a soft limit it would cross, which changes its shape; the
/// comparison is of the stops themselves.
pub fn measure(l: &Limits) -> Vec<StopCase> {
    let mut far = *l;
    far.q_min = Joints::repeat(-1e3);
    far.q_max = Joints::repeat(1e3);
    let mut gen = Generator::new(l.period_s);
    let mut m = Motion::default();
    cases(l)
        .into_iter()
        .map(|(name, from)| {
            gen.to_velocity(0.0, &from, &Joints::zeros(), &far.motion, &mut m)
                .expect("the generator stops from a state within the limits");
            StopCase {
                name,
                speed: from.qd.amax(),
                before: old(&far, &from),
                after: new(&m, &from),
            }
        })
        .collect()
}

fn old(l: &Limits, from: &Setpoint) -> StopFigures {
    let (t, seg) = before::stop(l, 0.0, from);
    let end = before::stop_at(&seg, t, t);
    let (acc, jerk) = before::peaks(from, &end.q, t);
    StopFigures {
        time_s: t,
        distance_rad: (end.q - from.q).amax(),
        peak_acc: acc.amax(),
        peak_jerk: jerk.amax(),
        peak_jerk_1khz: differenced(t, |s| before::stop_at(&seg, t, s)),
    }
}

fn new(m: &Motion, from: &Setpoint) -> StopFigures {
    let t = m.duration();
    let n = (t / FINE_S).ceil() as usize;
    let (mut acc, mut jerk) = (0.0_f64, 0.0_f64);
    for k in 0..=n {
        let (s, j) = m.eval_with_jerk((k as f64 * FINE_S).min(t));
        acc = acc.max(s.qdd.amax());
        jerk = jerk.max(j.amax());
    }
    StopFigures {
        time_s: t,
        distance_rad: (m.eval(t).q - from.q).amax(),
        peak_acc: acc,
        peak_jerk: jerk,
        peak_jerk_1khz: differenced(t, |s| m.eval(s)),
    }
}

/// Peak |Δq̈|/Δt over the cycles from the stop's start to one cycle after its end.
fn differenced(t: f64, at: impl Fn(f64) -> Setpoint) -> f64 {
    let n = (t / CYCLE_S).ceil() as usize + 1;
    let mut prev = at(0.0);
    let mut peak = 0.0_f64;
    for k in 1..=n {
        let s = at(k as f64 * CYCLE_S);
        peak = peak.max(((s.qdd - prev.qdd) / CYCLE_S).amax());
        prev = s;
    }
    peak
}
