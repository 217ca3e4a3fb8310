use super::*;
use crate::model::Kinematics;
use crate::supervisor::Limits;
use armd_config::Config;
use armd_ipc_types::ReplyStatus;
use std::f64::consts::FRAC_PI_2;

const MS: u64 = 1_000_000;

fn enabled_at(q0: Joints) -> Supervisor {
    let cfg = Config::default();
    let mut s = Supervisor::new(Limits::from_config(&cfg), Kinematics::default(), q0, 7);
    s.enable(0, &q0).unwrap();
    s
}

fn j1(v: f64) -> Joints {
    Joints::new(v, 0.0, 0.0)
}

/// Runs cycles `from_ms..to_ms`, sending a keep-alive of `v` every `every` cycles (none
/// when 0); returns the desired states and the keep-alives refused. Stops early once the
/// jog has ended in Hold.
fn run(
    s: &mut Supervisor,
    from_ms: u64,
    to_ms: u64,
    v: Joints,
    every: u64,
) -> (Vec<Setpoint>, Vec<Refusal>) {
    let (mut out, mut refused) = (Vec::new(), Vec::new());
    let mut moved = s.mode() == Mode::Moving;
    for k in from_ms..to_ms {
        if every > 0 && k % every == 0 {
            let from = *out.last().unwrap_or(&s.last_des);
            if let Err(why) = s.jog(k * MS, &from, &v, 0.0) {
                refused.push(why);
            }
        }
        out.push(s.desired(k * MS).unwrap());
        moved |= s.mode() == Mode::Moving;
        if moved && s.mode() == Mode::Hold {
            break;
        }
    }
    (out, refused)
}

/// Checks speed, acceleration and jerk (by differences, 1 ms apart) against the limits.
fn assert_within_limits(states: &[Setpoint], l: &crate::traj::MotionLimits, top: &Joints) {
    for w in states.windows(2) {
        for i in 0..3 {
            let jerk = (w[1].qdd[i] - w[0].qdd[i]) / 1e-3;
            assert!(jerk.abs() <= l.qddd[i] * 1.001, "joint {i} jerk {jerk}");
            assert!(
                w[1].qdd[i].abs() <= l.qdd[i] * 1.001,
                "joint {i} {:?}",
                w[1]
            );
            assert!(
                w[1].qd[i].abs() <= top[i].abs() + 1e-9,
                "joint {i} {:?}",
                w[1]
            );
            // The position follows the velocity (no jump): within a trapezoid's error.
            let dq = w[1].q[i] - w[0].q[i];
            let mean = (w[1].qd[i] + w[0].qd[i]) / 2.0 * 1e-3;
            assert!((dq - mean).abs() < 1e-6, "joint {i} jumped: {dq} vs {mean}");
        }
    }
}

#[test]
fn a_jog_ramps_up_to_its_speed_and_down_to_rest_within_the_limits() {
    let q0 = Joints::new(-1.0, 3.0, 1.5);
    let mut s = enabled_at(q0);
    let l = s.limits().motion;
    let v = Joints::new(1.0, -0.5, 0.0);
    // One second of keep-alives every 50 ms, then none.
    let (mut states, refused) = run(&mut s, 1, 1001, v, 50);
    assert_eq!(refused, []);
    assert_eq!(s.mode(), Mode::Moving);
    // At its speed long before the second is up: a ramp to 1 rad/s at 1700 rad/s³ takes
    // 2·√(1/1700) s ≈ 49 ms (joint 1 sets the time; joint 2's is shorter).
    let cruising = states[500];
    assert!((cruising.qd - v).amax() < 1e-9, "{cruising:?}");
    assert!(cruising.qdd.amax() < 1e-9);
    states.extend(run(&mut s, 1001, 3000, v, 0).0);
    assert_eq!(s.mode(), Mode::Hold);
    let last = *states.last().unwrap();
    assert_eq!(last, Setpoint::rest(last.q));
    assert_within_limits(&states, &l, &v);
    // It went where a second at the speed takes it, and some way further (the lapse and the
    // stop), never back.
    let travel = last.q[0] - q0[0];
    assert!(travel > 1.0 && travel < 1.3, "{travel}");
    assert!(states.windows(2).all(|w| w[1].q[0] >= w[0].q[0] - 1e-12));
    let mut kinds = Vec::new();
    while let Some(e) = s.events.pop() {
        kinds.push(e.kind);
    }
    assert!(kinds.contains(&EventKind::JogTimeout), "{kinds:?}");
}

#[test]
fn a_lapsed_keep_alive_stops_within_the_timeout_plus_the_stop_from_the_jog_speed() {
    let q0 = Joints::new(-1.0, 3.0, 1.5);
    let mut s = enabled_at(q0);
    let (a, j) = (s.limits().motion.qdd[0], s.limits().motion.qddd[0]);
    let timeout = s.limits().jog_timeout_cycles;
    assert_eq!(timeout, 100, "the default 100 ms at 1 kHz");
    let v = 1.5;
    let (states, refused) = run(&mut s, 1, 500, j1(v), 10);
    assert_eq!(refused, []);
    let last_alive = 490;
    assert!((states.last().unwrap().qd[0] - v).abs() < 1e-9);
    // Independently: the jerk-limited stop from v (at zero acceleration) takes v/a + a/j
    // when v ≥ a²/j (85²/1700 = 4.25 rad/s here), else 2·√(v/j) (the acceleration never
    // reaches a): 59 ms from 1.5 rad/s.
    let stop_s = if v >= a * a / j {
        v / a + a / j
    } else {
        2.0 * (v / j).sqrt()
    };
    let stop_cycles = (stop_s * 1e3).ceil() as u64;
    let mut held_at = None;
    for k in 500..2000u64 {
        let d = s.desired(k * MS).unwrap();
        if k <= last_alive + timeout {
            // Not a cycle early: the keep-alive still rules.
            assert!((d.qd[0] - v).abs() < 1e-9, "cycle {k}: {d:?}");
        }
        if s.mode() == Mode::Hold {
            held_at = Some(k);
            break;
        }
    }
    let held_at = held_at.expect("never stopped");
    let bound = last_alive + timeout + 1 + stop_cycles + 1;
    assert!(held_at <= bound, "held at {held_at}, bound {bound}");
    assert!(
        held_at >= last_alive + timeout + stop_cycles - 1,
        "{held_at}"
    );
}

#[test]
fn a_jog_toward_a_soft_limit_stops_on_it_without_crossing() {
    let q0 = Joints::new(2.0, 3.0, 1.5);
    let mut s = enabled_at(q0);
    let q_max = s.limits().q_max[0];
    let l = s.limits().motion;
    let v = j1(l.qd[0]);
    // Keep-alives every cycle: only the limit stops it, and refuses those that would
    // start it again past the limit.
    let (states, refused) = run(&mut s, 1, 5000, v, 1);
    assert!(
        refused.iter().all(|r| *r == Refusal::JogAtLimit),
        "{refused:?}"
    );
    assert_eq!(s.mode(), Mode::Hold);
    assert!(states.iter().all(|d| d.q[0] <= q_max), "crossed");
    let end = states.last().unwrap();
    assert!((end.q[0] - q_max).abs() < 1e-9, "stopped short: {end:?}");
    assert_within_limits(&states, &l, &v);
    // At the limit, a jog further out is refused and one back in accepted.
    let t = 6000 * MS;
    let r = s.jog(t, end, &v, 0.0);
    assert_eq!(r, Err(Refusal::JogAtLimit));
    assert_eq!(r.unwrap_err().status(), ReplyStatus::OutsideLimits);
    assert_eq!(s.mode(), Mode::Hold);
    s.jog(t, end, &(-v), 0.0).unwrap();
    assert_eq!(s.mode(), Mode::Moving);
}

#[test]
fn a_jog_stops_before_its_tip_would_leave_the_safe_volume() {
    // Joint 1 turns the arm about the vertical: the tip's x falls to 0, the volume's edge,
    // at q1 = π/2, long before joint 1's limit (3 rad).
    let q0 = Joints::new(1.0, FRAC_PI_2, 0.0);
    let mut s = enabled_at(q0);
    let k = Kinematics::default();
    assert!(s.limits().within_safe_volume(&k.fk(&q0)));
    let (states, refused) = run(&mut s, 1, 5000, j1(1.0), 1);
    assert!(
        refused.iter().all(|r| *r == Refusal::JogLeavesSafeVolume),
        "{refused:?}"
    );
    assert_eq!(s.mode(), Mode::Hold);
    assert!(states
        .iter()
        .all(|d| s.limits().within_safe_volume(&k.fk(&d.q))));
    let q1 = states.last().unwrap().q[0];
    assert!(q1 > FRAC_PI_2 - 0.05 && q1 < FRAC_PI_2, "{q1}");
    // Further, the tip would leave at once.
    let beyond = Setpoint::rest(Joints::new(FRAC_PI_2, FRAC_PI_2, 0.0));
    assert_eq!(
        s.jog(6000 * MS, &beyond, &j1(1.0), 0.0),
        Err(Refusal::JogLeavesSafeVolume)
    );
}

#[test]
fn a_jog_replaces_a_move_and_a_zero_jog_stops_like_hold() {
    let q0 = Joints::new(-1.0, 3.0, 1.5);
    let mut s = enabled_at(q0);
    let target = q0 + Joints::new(2.0, -1.0, 0.5);
    s.move_joint(
        0,
        &Setpoint::rest(q0),
        &target,
        crate::supervisor::Pace::optimal(),
    )
    .unwrap();
    let mut states: Vec<Setpoint> = (1..300).map(|k| s.desired(k * MS).unwrap()).collect();
    let v = Joints::new(-0.5, 0.2, 0.0);
    for k in 300..600 {
        if k % 50 == 0 {
            s.jog(k * MS, states.last().unwrap(), &v, 0.0).unwrap();
        }
        states.push(s.desired(k * MS).unwrap());
    }
    assert!(
        (states.last().unwrap().qd - v).amax() < 1e-9,
        "{:?} {:?} {:?}",
        states[299],
        states.last(),
        s.mode()
    );
    s.jog(600 * MS, states.last().unwrap(), &Joints::zeros(), 0.0)
        .unwrap();
    for k in 600..2000 {
        states.push(s.desired(k * MS).unwrap());
        if s.mode() == Mode::Hold {
            break;
        }
    }
    assert_eq!(s.mode(), Mode::Hold);
    // One continuous motion within the limits (the move's own speed is the top).
    let top = Joints::repeat(f64::INFINITY);
    assert_within_limits(&states, &s.limits().motion, &top);
}

#[test]
fn jogs_are_refused_with_reasons_and_change_nothing() {
    let q0 = Joints::new(-1.0, 3.0, 1.5);
    let mut s = enabled_at(q0);
    let rest = Setpoint::rest(q0);
    let top = s.limits().motion.qd;
    let cases = [
        (j1(f64::NAN), 0.0, Refusal::JogNotFinite),
        (j1(top[0] * 1.01), 0.0, Refusal::JogTooFast),
        // Half the scale, half the speed limit.
        (j1(top[0] * 0.6), 0.5, Refusal::JogTooFast),
        (j1(0.1), 1.5, Refusal::BadSpeedScale),
        (j1(0.1), -1.0, Refusal::BadSpeedScale),
    ];
    for (v, scale, why) in cases {
        assert_eq!(s.jog(MS, &rest, &v, scale), Err(why), "{v:?} {scale}");
        assert_eq!(s.mode(), Mode::Hold);
    }
    assert_eq!(Refusal::JogTooFast.status(), ReplyStatus::OutsideLimits);
    // At the limit speed itself it is accepted.
    s.jog(MS, &rest, &j1(top[0]), 0.0).unwrap();
    // Not in Tracking (a stream or a trajectory has the arm), nor disabled or latched.
    let mut t = enabled_at(q0);
    let token = t.take_control(0, [0; 32], 100, |_| true).unwrap();
    let sp = crate::supervisor::SetpointIn {
        token,
        seq: 1,
        setpoint: rest,
    };
    t.offer_setpoint(MS, &sp).unwrap();
    assert_eq!(t.mode(), Mode::Tracking);
    assert_eq!(
        t.jog(2 * MS, &rest, &j1(0.1), 0.0),
        Err(Refusal::JogNeedsHoldOrMoving)
    );
    t.disable(3 * MS).unwrap();
    assert_eq!(
        t.jog(4 * MS, &rest, &j1(0.1), 0.0),
        Err(Refusal::NotEnabled)
    );
    t.estop(5 * MS);
    assert_eq!(t.jog(6 * MS, &rest, &j1(0.1), 0.0), Err(Refusal::Latched));
}

#[test]
fn releasing_control_mid_jog_stops_the_arm() {
    let q0 = Joints::new(-1.0, 3.0, 1.5);
    let mut s = enabled_at(q0);
    let token = s.take_control(0, [0; 32], 100, |_| true).unwrap();
    assert_eq!(run(&mut s, 1, 200, j1(1.0), 10).1, []);
    s.release_control(200 * MS, token).unwrap();
    // Stopping now, long before the keep-alive would lapse.
    let d = s.desired(201 * MS).unwrap();
    assert!(d.qdd[0] < 0.0, "{d:?}");
    let (states, _) = run(&mut s, 202, 1000, j1(1.0), 0);
    assert!(states.len() < 150, "{}", states.len());
    assert_eq!(s.mode(), Mode::Hold);
}
