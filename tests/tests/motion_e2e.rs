//! The daemon's own motion end to end, against the reference generator (Ruckig's Python
//! binding, `armd_tests::reference`): a real `armd` on the simulated plant makes a
//! time-optimal move, and a `hold` sent while it moves stops the arm. Every check is on
//! what the daemon published (its desired state each cycle, stamped with the cycle's
//! deadline; its reply; its limits), never on when the test saw it.
//!
//! Tolerances. The daemon plans and samples in seconds as f64 of its clock's nanoseconds:
//! a time is known to a few ulps of the clock's reading (`time_tolerance`), and a desired
//! value to what a motion shifted by that time gives (speed × τ, acceleration × τ,
//! jerk × τ), plus the generator's own 1e-9 of the duration (motion_reference.rs). The
//! bounds on speed and acceleration hold to 1e-9 (rounding); the jerk is measured as the
//! change of acceleration between recorded consecutive cycles over the time between their
//! deadlines, which is a mean of the commanded jerk, so it too stays within the bound but
//! for rounding of the differences (1e-6 relative allows it).

use armd_client::{check, command, control, move_joint, Connection};
use armd_core::traj::otg::MotionLimits;
use armd_core::traj::Setpoint;
use armd_core::Joints;
use armd_ipc_types::{CommandCode as C, Mode, Reply, State};
use armd_tests::daemon::{wait_state, Armd};
use armd_tests::need::{require, PY_RUCKIG};
use armd_tests::reference::{self, Case};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

const T: Duration = Duration::from_secs(3);
/// The move's target from the hanging pose (0, π, π/2): all three joints, joint 1 the
/// slowest (some 0.7 s, near its speed limit), inside the soft limits.
const TARGET: [f64; 3] = [1.5, 0.2, -0.8];

/// Records every state sample it receives until stopped.
struct Recorder {
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<Vec<State>>,
}

impl Recorder {
    /// Returns once the recorder has its first sample, so nothing after is missed.
    fn start(prefix: &str) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let (flag, prefix) = (stop.clone(), prefix.to_string());
        let (ready, started) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            let conn = Connection::connect(&prefix, "motion-e2e-recorder").unwrap();
            let sub = conn.state_subscriber_with_buffer(4096).unwrap();
            let mut out = Vec::new();
            while !flag.load(Ordering::Relaxed) {
                sub.drain(|s| out.push(*s));
                if !out.is_empty() {
                    let _ = ready.send(());
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            sub.drain(|s| out.push(*s));
            out
        });
        started
            .recv_timeout(Duration::from_secs(10))
            .expect("the recorder's first state");
        Self { stop, thread }
    }

    fn finish(self) -> Vec<State> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().unwrap()
    }
}

fn joints(x: [f64; 3]) -> Joints {
    Joints::new(x[0], x[1], x[2])
}

fn desired(s: &State) -> Setpoint {
    Setpoint {
        q: joints(s.q_des),
        qd: joints(s.qd_des),
        qdd: joints(s.qdd_des),
    }
}

/// The motion limits as the daemon publishes them: speed is `plan_speed_fraction` of the
/// speed limit.
fn published_motion(l: &armd_ipc_types::Limits) -> MotionLimits {
    MotionLimits {
        qd: joints(l.qd_max_rad_s) * l.plan_speed_fraction,
        qdd: joints(l.qdd_max_rad_s2),
        qddd: joints(l.qddd_max_rad_s3),
    }
}

/// Seconds between two deadlines.
fn since(t_ns: u64, t0_ns: u64) -> f64 {
    (t_ns as f64 - t0_ns as f64) * 1e-9
}

/// How far the daemon's time within a motion may be from the exact one, s: its clock in
/// seconds as f64 (a few ulps of the reading), and the generator's 1e-9 of the duration.
fn time_tolerance(t_ns: u64, duration: f64) -> f64 {
    8.0 * f64::EPSILON * (t_ns as f64 * 1e-9) + 1e-9 * duration + 1e-12
}

/// The recorded state of cycle `seq`.
fn at_seq(states: &[State], seq: u64, what: &str) -> State {
    *states
        .iter()
        .find(|s| s.seq == seq)
        .unwrap_or_else(|| panic!("the state of {what} (cycle {seq}) was not recorded"))
}

/// Every recorded desired state within the motion limits; the jerk between consecutive
/// recorded cycles too. Returns the largest share of each limit used.
fn within_limits(states: &[State], l: &MotionLimits) -> [f64; 3] {
    let mut used = [0.0f64; 3];
    for s in states {
        for i in 0..3 {
            let (v, a) = (s.qd_des[i].abs(), s.qdd_des[i].abs());
            assert!(
                v <= l.qd[i] * (1.0 + 1e-9),
                "cycle {}: q̇d {v} on {i}",
                s.seq
            );
            assert!(
                a <= l.qdd[i] * (1.0 + 1e-9),
                "cycle {}: q̈d {a} on {i}",
                s.seq
            );
            used[0] = used[0].max(v / l.qd[i]);
            used[1] = used[1].max(a / l.qdd[i]);
        }
    }
    for w in states.windows(2).filter(|w| w[1].seq == w[0].seq + 1) {
        let dt = since(w[1].t_ns, w[0].t_ns);
        for i in 0..3 {
            let jerk = (w[1].qdd_des[i] - w[0].qdd_des[i]).abs() / dt;
            let bound = l.qddd[i] * (1.0 + 1e-6) + 1e-9 / dt;
            assert!(
                jerk <= bound,
                "cycles {}→{}: jerk {jerk} on {i}",
                w[0].seq,
                w[1].seq
            );
            used[2] = used[2].max(jerk / l.qddd[i]);
        }
    }
    used
}

/// Each recorded desired state of `states` is the reference's `planned` sample at its time
/// since `t0_ns` (the cases' times are those), within the daemon's time tolerance.
fn follows(states: &[&State], planned: &reference::Planned, l: &MotionLimits, what: &str) -> f64 {
    let mut worst = 0.0f64;
    for (s, r) in states.iter().zip(&planned.samples) {
        let tau = time_tolerance(s.t_ns, planned.duration);
        let d = desired(s);
        for i in 0..3 {
            let checks = [
                (d.q[i], r.q[i], l.qd[i]),
                (d.qd[i], r.qd[i], l.qdd[i]),
                (d.qdd[i], r.qdd[i], l.qddd[i]),
            ];
            for (k, (ours, theirs, rate)) in checks.into_iter().enumerate() {
                let tol = rate * tau + 1e-12 * (1.0 + theirs.abs());
                let diff = (ours - theirs).abs();
                assert!(
                    diff <= tol,
                    "{what}, cycle {}: derivative {k} of joint {i} is {ours}, the \
                     reference's {theirs} (tolerance {tol})",
                    s.seq
                );
                worst = worst.max(diff / tol);
            }
        }
    }
    worst
}

fn request(conn: &Connection, mut cmd: armd_ipc_types::Command, token: u64) -> Reply {
    cmd.token = token;
    let reply = conn.request(cmd, T).expect("reply");
    check(&reply).unwrap_or_else(|e| panic!("refused: {e}"));
    reply
}

#[test]
fn a_time_optimal_move_and_a_hold_while_moving_are_the_reference_ruckigs() {
    if !require(PY_RUCKIG) {
        return;
    }
    let armd = Armd::start("motion_ref", &[]);
    let conn = Connection::connect(&armd.prefix, "motion-e2e").unwrap();
    let limits = conn.limits(T).unwrap().expect("the limits service");
    let l = published_motion(&limits);
    let period_ns = 1_000_000_000 / u64::from(limits.rate_hz);
    let (token, _) = control::take(&conn, T).unwrap();
    let rec = Recorder::start(&armd.prefix);
    request(&conn, command(C::Enable), token);
    wait_state(&conn, T, "hold", |s| s.mode == Mode::Hold.code());

    // Time-optimal (duration 0, speed scale 0 = 1); the reply's token is its duration, ns.
    let moved = request(&conn, move_joint(TARGET, 0.0), token);
    let started = wait_state(&conn, T, "moving", |s| s.seq > moved.seq);
    // Hold a tenth of the way, speeding up: from the slowest joint's velocity peak on (near
    // half way), a time-optimal move is itself the fastest stop, and the hold would end
    // where the move does. The test may be some 0.25 s late before that happens.
    let tenth_ns = moved.token / 10;
    wait_state(&conn, T, "under way", |s| s.t_ns > started.t_ns + tenth_ns);
    let held = request(&conn, command(C::Hold), token);
    let rest = wait_state(&conn, Duration::from_secs(10), "stopped", |s| {
        s.mode == Mode::Hold.code() && s.seq > held.seq
    });
    wait_state(&conn, T, "recorded", |s| s.seq > rest.seq + 5);
    let states = rec.finish();

    // The move: from the state commanded the cycle before its command, started at the
    // command's cycle (from rest); the stop from the state commanded the cycle before the
    // hold, continuing from that cycle (core's `Supervisor::start_ns`).
    let move_from = at_seq(&states, moved.seq - 1, "the cycle before the move");
    let t_move = at_seq(&states, moved.seq, "the move's cycle").t_ns;
    let hold_from = at_seq(&states, held.seq - 1, "the cycle before the hold");
    let t_hold = hold_from.t_ns;
    let moving: Vec<&State> = states
        .iter()
        .filter(|s| s.seq >= moved.seq && s.seq < held.seq)
        .collect();
    let stopping: Vec<&State> = states
        .iter()
        .filter(|s| s.seq >= held.seq && s.mode == Mode::Moving.code())
        .collect();
    let mut move_case = Case::to_rest(desired(&move_from), joints(TARGET), l, None);
    move_case.times = moving.iter().map(|s| since(s.t_ns, t_move)).collect();
    let mut stop_case = Case::to_velocity(desired(&hold_from), Joints::zeros(), l);
    stop_case.times = stopping.iter().map(|s| since(s.t_ns, t_hold)).collect();
    let answers = reference::compute(&[move_case, stop_case]);
    let (the_move, the_stop) = match &answers[..] {
        [Ok(m), Ok(s)] => (m, s),
        other => panic!("the reference refused: {other:?}"),
    };

    // The move's duration, as the reply gave it (to the nanosecond).
    let d_move = moved.token as f64 * 1e-9;
    assert!(
        (d_move - the_move.duration).abs() <= 0.5e-9 + 1e-9 * the_move.duration,
        "the move takes {d_move} s, the reference's {} s",
        the_move.duration
    );
    let worst_move = follows(&moving, the_move, &l, "the move");
    let worst_stop = follows(&stopping, the_stop, &l, "the stop");
    // The stop ends at the reference's duration after the hold's cycle: the last cycle
    // still stopping is before it, the first holding at or after it.
    let end_ns = t_hold as f64 + the_stop.duration * 1e9;
    let tau_ns = time_tolerance(t_hold, the_stop.duration) * 1e9;
    let last = stopping
        .last()
        .expect("a stop under way (the hold reached the daemon after the move ended)");
    let first_held = states
        .iter()
        .find(|s| s.seq > last.seq)
        .expect("a state after the stop");
    assert_eq!(first_held.mode, Mode::Hold.code(), "{first_held:?}");
    assert!(
        (last.t_ns as f64) < end_ns + tau_ns && first_held.t_ns as f64 >= end_ns - tau_ns,
        "the stop's last cycle at {} ns, the first held at {} ns, the reference ends at {end_ns}",
        last.t_ns,
        first_held.t_ns
    );
    let move_end_ns = t_move as f64 + d_move * 1e9;
    assert!(
        end_ns < move_end_ns - 10e6,
        "the stop ends at {end_ns} ns, the move would have at {move_end_ns}"
    );
    let stop_cycles = first_held.seq - held.seq;
    let missed = (first_held.t_ns - t_hold) / period_ns - stop_cycles;
    // Where it holds: where the reference's stop ends.
    let ends_at = reference::compute(&[{
        let mut c = Case::to_velocity(desired(&hold_from), Joints::zeros(), l);
        c.times = vec![the_stop.duration];
        c
    }]);
    let end = ends_at[0].as_ref().unwrap().samples[0].q;
    let travel = end - joints(hold_from.q_des);
    let held_at = joints(first_held.q_des);
    assert!(
        (held_at - end).amax() <= 1e-9,
        "holds at {held_at:?}, the reference's stop ends at {end:?}"
    );
    assert!(
        joints(first_held.qd_des).amax() == 0.0 && joints(first_held.qdd_des).amax() == 0.0,
        "held at rest"
    );
    assert!(
        (held_at - joints(TARGET)).amax() > 0.05,
        "stopped short of the target"
    );

    // Within the limits all along, the measured speed too: no fault, no over-speed.
    let used = within_limits(&states, &l);
    for s in &states {
        assert_eq!(s.faults, 0, "cycle {}: faults {:#x}", s.seq, s.faults);
        assert_ne!(s.mode, Mode::Faulted.code(), "cycle {}", s.seq);
    }
    let peak_measured = states
        .iter()
        .flat_map(|s| (0..3).map(|i| s.qd[i].abs() / limits.qd_max_rad_s[i]))
        .fold(0.0, f64::max);
    // The stop continues the motion from the cycle before the hold: over the hold's cycle
    // the desired position moves on (by about q̇·Δt), it does not stand still.
    let hold_cycle = at_seq(&states, held.seq, "the hold's cycle");
    let dt = since(hold_cycle.t_ns, hold_from.t_ns);
    let (moved_on, fastest) = (0..3)
        .map(|i| {
            (
                hold_cycle.q_des[i] - hold_from.q_des[i],
                hold_from.qd_des[i],
            )
        })
        .fold(
            (0.0, 0.0),
            |m: (f64, f64), (dq, v)| if v.abs() > m.1.abs() { (dq, v) } else { m },
        );
    assert!(
        moved_on * fastest > 0.0 && moved_on.abs() > 0.5 * fastest.abs() * dt,
        "over the hold's cycle ({dt} s) the fastest joint moved {moved_on} rad at {fastest} rad/s"
    );
    eprintln!(
        "move {d_move} s (reference {}), stop {} s over {stop_cycles} cycles ({missed} \
         missed), travel {travel:?}; worst share of tolerance: move {worst_move:.3e}, \
         stop {worst_stop:.3e}; share of limits used (q̇, q̈, q⃛): {used:?}; peak measured \
         speed {peak_measured:.3} of the fault limit; {} states recorded",
        the_move.duration,
        the_stop.duration,
        states.len()
    );
}
