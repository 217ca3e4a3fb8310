use super::super::*;
use crate::traj::{Segment, Waypoint};
use armd_ipc_types::{point_flag, PointRejection as Why, TrajectoryPoint};
use std::f64::consts::{FRAC_PI_2, PI};

const MS: u64 = 1_000_000;

fn pose() -> Joints {
    Joints::new(0.0, FRAC_PI_2, 0.0)
}

fn enabled_with_control() -> (Supervisor, u64) {
    let cfg = Config::default();
    let mut s = Supervisor::new(Limits::from_config(&cfg), Kinematics::default(), pose(), 7);
    s.enable(0, &pose()).unwrap();
    let token = s.take_control(0, [0; 32], 100, |_| true).unwrap();
    (s, token)
}

/// Joint 1 follows q(t) = A·(ωt − sin ωt)/2π from the pose: at rest with q̈ = 0 at both
/// ends of a period, A rad further on, exact derivatives; peak speed 2A/T at T/2.
fn wave(t_s: f64) -> Setpoint {
    let (a, w) = (1.0, 2.0 * PI);
    let mut s = Setpoint::rest(pose());
    s.q[0] = a * (w * t_s - (w * t_s).sin()) / (2.0 * PI);
    s.qd[0] = a * w * (1.0 - (w * t_s).cos()) / (2.0 * PI);
    s.qdd[0] = a * w * w * (w * t_s).sin() / (2.0 * PI);
    s
}

fn point(token: u64, seq: u64, t_ns: u64, s: &Setpoint, flags: u32) -> TrajectoryPoint {
    TrajectoryPoint {
        token,
        seq,
        t_ns,
        q: s.q.into(),
        qd: s.qd.into(),
        qdd: s.qdd.into(),
        flags,
        reserved: 0,
    }
}

/// Points of `wave` every `every_ms` from 100 ms on (trajectory time 0 at 100 ms), the
/// wave's own time `k·every_ms`.
fn wave_points(token: u64, every_ms: u64, n: u64) -> Vec<TrajectoryPoint> {
    (0..n)
        .map(|k| {
            let t_ms = k * every_ms;
            point(
                token,
                k + 1,
                (100 + t_ms) * MS,
                &wave(t_ms as f64 * 1e-3),
                0,
            )
        })
        .collect()
}

fn kinds(s: &mut Supervisor) -> Vec<EventKind> {
    std::iter::from_fn(|| s.events.pop())
        .map(|e| e.kind)
        .collect()
}

#[test]
fn sparse_points_are_followed_on_the_exact_path_and_a_last_point_ends_in_hold() {
    let (mut s, token) = enabled_with_control();
    kinds(&mut s);
    // One period of the wave at 20 ms spacing, sent whole before it starts.
    let mut pts = wave_points(token, 20, 51);
    pts.last_mut().unwrap().flags = point_flag::LAST;
    for p in &pts {
        s.offer_point(MS, p).unwrap();
    }
    assert_eq!(s.mode(), Mode::Tracking);
    assert_eq!(s.traj_status().buffered, 51);
    let mut worst: f64 = 0.0;
    for ms in 100..1100 {
        let d = s.desired(ms * MS).unwrap();
        let exact = wave((ms - 100) as f64 * 1e-3);
        worst = worst.max((d.q - exact.q).amax());
    }
    // The quintic through q, q̇, q̈ every 20 ms of a 1 Hz sine: error ~ (ωh)⁶/6!·A/64.
    assert!(worst < 1e-7, "worst deviation from the wave {worst:e} rad");
    let end = s.desired(1100 * MS).unwrap();
    assert_eq!(s.mode(), Mode::Hold);
    assert!((end.q - wave(1.0).q).amax() < 1e-12 && end.qd == Joints::zeros());
    assert_eq!(s.traj_counters().completed, 1);
    assert!(kinds(&mut s).contains(&EventKind::TrajectoryDone));
}

#[test]
fn before_its_first_point_the_trajectory_joins_the_held_pose_smoothly() {
    let (mut s, token) = enabled_with_control();
    // The first point 100 ms ahead, 0.01 rad away at rest: the loop moves there on the
    // quintic from the held pose, never jumps.
    let mut target = Setpoint::rest(pose());
    target.q[0] = 0.01;
    s.offer_point(0, &point(token, 1, 100 * MS, &target, point_flag::LAST))
        .unwrap();
    let mut prev = pose()[0];
    for ms in 1..=100 {
        let q = s.desired(ms * MS).unwrap().q[0];
        assert!(q >= prev && q - prev < 0.0005, "{ms} ms: {prev} → {q}");
        prev = q;
    }
    assert!((prev - 0.01).abs() < 1e-12);
}

#[test]
fn a_dry_buffer_stops_the_arm_smoothly_along_its_path_within_the_motion_limits() {
    let (mut s, token) = enabled_with_control();
    // Half a period of the wave: it runs dry at full speed (2 rad/s).
    for p in &wave_points(token, 10, 51) {
        s.offer_point(MS, p).unwrap();
    }
    kinds(&mut s);
    let dt = 1e-3;
    let mut q = Vec::new();
    let mut ms = 100;
    while s.mode() == Mode::Tracking {
        q.push(s.desired(ms * MS).unwrap());
        ms += 1;
        assert!(ms < 2000, "never came to rest");
    }
    let ev = kinds(&mut s);
    assert!(ev.contains(&EventKind::TrajectoryUnderrun), "{ev:?}");
    assert!(!ev.contains(&EventKind::Fault));
    assert_eq!(s.traj_counters().underruns, 1);
    let dry_at = 600 - 100;
    let v0 = q[dry_at].qd[0];
    assert!(v0 > 1.99, "at full speed when it ran dry: {v0}");
    // Speed: continuous where the buffer ran dry, then falls to zero monotonically.
    for w in q[dry_at..].windows(2) {
        assert!(w[1].qd[0] <= w[0].qd[0] + 1e-9 && w[1].qd[0] >= -1e-9);
        let a = Config::default().limits.qdd_max_rad_s2[0];
        assert!(
            (w[1].qd[0] - w[0].qd[0]).abs() <= a * 1e-3 * 1.01,
            "speed jump {w:?}"
        );
    }
    let dt: f64 = dt;
    // Deceleration and jerk by differencing the positions, independently of the generator.
    let l = Config::default().limits;
    let (a, j) = (l.qdd_max_rad_s2[0], l.qddd_max_rad_s3[0]);
    let peak = |order: usize| {
        q[dry_at..]
            .windows(order + 1)
            .map(|w| match order {
                2 => (w[2].q[0] - 2.0 * w[1].q[0] + w[0].q[0]) / dt.powi(2),
                _ => (w[3].q[0] - 3.0 * w[2].q[0] + 3.0 * w[1].q[0] - w[0].q[0]) / dt.powi(3),
            })
            .fold(0.0, |m: f64, x| m.max(x.abs()))
    };
    assert!(peak(2) <= a * 1.02, "peak deceleration {} > {a}", peak(2));
    assert!(peak(3) <= j * 1.02, "peak jerk {} > {j}", peak(3));
    // It went on in the direction of motion. The time-optimal stop from v0 (at zero
    // acceleration) ramps the deceleration up at the jerk limit, holds it at a, ramps it
    // down: T = v0/a + a/j; below v0 = a²/j it never reaches a: T = 2·√(v0/j). Either way
    // its speed is symmetric about T/2, so it travels v0·T/2.
    let t = if v0 >= a * a / j {
        v0 / a + a / j
    } else {
        2.0 * (v0 / j).sqrt()
    };
    let travel = s.desired(ms * MS).unwrap().q[0] - q[dry_at].q[0];
    let expected = v0 * t / 2.0;
    assert!(
        (travel - expected).abs() < 0.01 * expected,
        "{travel} vs {expected}"
    );
    let took = (q.len() - dry_at) as f64 * dt;
    assert!(
        (took - t).abs() <= 2.0 * dt,
        "took {took} s, expected {t} s"
    );
    assert_eq!(s.desired((ms + 1) * MS).unwrap().qd, Joints::zeros());
}

#[test]
fn every_bad_point_is_refused_with_its_reason_and_the_motion_never_changes() {
    let good = wave_points(7, 10, 40);
    let follow = |extra: &[(usize, TrajectoryPoint, Why)]| {
        let (mut s, token) = enabled_with_control();
        let mut out = Vec::new();
        for (k, p) in good.iter().enumerate() {
            for (at, bad, why) in extra {
                if *at == k {
                    assert_eq!(s.offer_point(MS, bad), Err(*why), "{why:?}");
                }
            }
            s.offer_point(MS, &TrajectoryPoint { token, ..*p }).unwrap();
        }
        for ms in 100..500 {
            out.push(s.desired(ms * MS).unwrap());
        }
        (out, s.traj_counters().rejected_total())
    };
    let (clean, none) = follow(&[]);
    assert_eq!(none, 0);
    let (_, token) = enabled_with_control();
    let at = |k: usize, f: &dyn Fn(&mut TrajectoryPoint)| {
        let mut p = good[k - 1];
        p.token = token;
        p.seq = 1000 + k as u64;
        p.t_ns += 5 * MS;
        f(&mut p);
        p
    };
    let bad = [
        (3, at(3, &|p| p.q[1] = f64::NAN), Why::NonFinite),
        (4, at(4, &|p| p.token ^= 2), Why::NotInControl),
        (5, at(5, &|p| p.seq = 1), Why::OutOfOrder),
        (6, at(6, &|p| p.t_ns = MS / 2), Why::Late),
        (7, at(7, &|p| p.t_ns -= 10 * MS), Why::TimeOrder),
        (8, at(8, &|p| p.q[2] = 2.6), Why::OutsideJointLimits),
        (
            9,
            at(9, &|p| {
                p.qd[0] = Config::default().limits.qd_max_rad_s[0] + 1.0
            }),
            Why::OverSpeed,
        ),
        (
            10,
            at(10, &|p| p.flags = point_flag::LAST),
            Why::LastNotAtRest,
        ),
        (11, at(11, &|p| p.q[0] += 0.2), Why::Jump),
    ];
    let (with_bad, refused) = follow(&bad);
    assert_eq!(refused, bad.len() as u64);
    assert_eq!(with_bad, clean, "a refused point changed the motion");
}

#[test]
fn a_point_whose_path_overshoots_a_soft_limit_is_refused_though_both_ends_are_inside() {
    let (mut s, token) = enabled_with_control();
    let q_max = Config::default().limits.q_max_rad[0];
    // Rest at the pose, then 2.9 rad 1 s later, already coming back at 2 rad/s: the
    // quintic between them overshoots the 3 rad limit (checked here by sampling it).
    let mut end = Setpoint::rest(pose());
    end.q[0] = 2.9;
    end.qd[0] = -2.0;
    let a = Waypoint {
        t_s: 0.0,
        state: Setpoint::rest(pose()),
    };
    let b = Waypoint {
        t_s: 1.0,
        state: end,
    };
    let seg = Segment::new(crate::traj::Order::Quintic, &a, &b);
    let peak = (0..=1000)
        .map(|k| seg.eval(k as f64 * 1e-3).q[0])
        .fold(f64::MIN, f64::max);
    assert!(peak > q_max, "the test's path must overshoot: {peak}");
    assert_eq!(
        s.offer_point(0, &point(token, 1, 1000 * MS, &end, 0)),
        Err(Why::Jump)
    );
    assert_eq!(s.mode(), Mode::Hold);
}

#[test]
fn a_servo_stream_cannot_interrupt_a_buffered_trajectory_and_lost_points_are_counted() {
    let (mut s, token) = enabled_with_control();
    let pts = wave_points(token, 10, 10);
    for p in pts.iter().filter(|p| p.seq != 4 && p.seq != 5) {
        s.offer_point(MS, p).unwrap();
    }
    assert_eq!(s.traj_counters().lost, 2);
    assert_eq!(s.traj_status().seq, 10);
    let servo = SetpointIn {
        token,
        seq: 1,
        setpoint: Setpoint::rest(pose()),
    };
    assert_eq!(
        s.offer_setpoint(2 * MS, &servo),
        Err(armd_ipc_types::SetpointRejection::WrongMode)
    );
}

#[test]
fn taking_control_mid_trajectory_brings_the_arm_to_rest_without_a_jump() {
    let (mut s, token) = enabled_with_control();
    for p in &wave_points(token, 10, 60) {
        s.offer_point(MS, p).unwrap();
    }
    let before = s.desired(300 * MS).unwrap();
    s.take_control(300 * MS, [0; 32], 200, |pid| pid == 200)
        .unwrap();
    let after = s.desired(301 * MS).unwrap();
    assert!((after.q - before.q).amax() < 0.003 && (after.qd - before.qd).amax() < 0.05);
    let mut ms = 301;
    while s.mode() == Mode::Tracking {
        ms += 1;
        s.desired(ms * MS);
    }
    assert_eq!(s.mode(), Mode::Hold);
    assert_eq!(s.traj_status().buffered, 0);
}

#[test]
fn a_replacing_point_takes_over_from_the_state_now_without_a_stop() {
    let (mut s, token) = enabled_with_control();
    // A whole period of the wave, 10 ms apart, sent ahead; then at 500 ms (wave time
    // 0.4 s, moving at speed) a replacement: to rest 0.2 rad past the wave's start, at
    // 900 ms.
    for p in &wave_points(token, 10, 101) {
        s.offer_point(MS, p).unwrap();
    }
    for ms in 100..500 {
        s.desired(ms * MS).unwrap();
    }
    let mut target = Setpoint::rest(pose());
    target.q[0] = 0.2;
    let flags = point_flag::REPLACE | point_flag::LAST;
    s.offer_point(500 * MS, &point(token, 200, 900 * MS, &target, flags))
        .unwrap();
    assert_eq!(
        s.traj_status().buffered,
        1,
        "the old points not yet reached are gone"
    );
    // Where the old trajectory stood: position, speed and acceleration of the wave.
    let at = s.desired(500 * MS).unwrap();
    let old = wave(0.4);
    assert!((at.q - old.q).amax() < 1e-7, "{at:?} vs {old:?}");
    assert!((at.qd - old.qd).amax() < 1e-6 && (at.qdd - old.qdd).amax() < 1e-4);
    assert!(old.qd[0] > 1.0, "replaced while moving: {old:?}");
    // Then on to the new point with no jump in speed: at most a small change per period.
    let mut prev = at;
    for ms in 501..=900 {
        let d = s.desired(ms * MS).unwrap();
        assert!((d.qd - prev.qd).amax() < 0.05, "{ms} ms: {prev:?} → {d:?}");
        prev = d;
    }
    assert!((prev.q - target.q).amax() < 1e-12 && prev.qd == Joints::zeros());
    s.desired(901 * MS).unwrap();
    assert_eq!(s.mode(), Mode::Hold);
    assert_eq!(s.traj_counters().completed, 1);
}

#[test]
fn a_late_replacement_is_refused_and_the_running_trajectory_goes_on() {
    let (mut s, token) = enabled_with_control();
    for p in &wave_points(token, 10, 101) {
        s.offer_point(MS, p).unwrap();
    }
    for ms in 100..500 {
        s.desired(ms * MS).unwrap();
    }
    let before = s.traj_status().buffered;
    let late = point(token, 200, 500 * MS, &wave(0.4), point_flag::REPLACE);
    assert_eq!(s.offer_point(500 * MS, &late), Err(Why::Late));
    assert_eq!(s.traj_status().buffered, before);
    let d = s.desired(600 * MS).unwrap();
    assert!((d.q - wave(0.5).q).amax() < 1e-7);
    // In hold, a replacing point starts a trajectory as any first point does.
    let (mut s, token) = enabled_with_control();
    let mut target = Setpoint::rest(pose());
    target.q[0] = 0.01;
    let p = point(
        token,
        1,
        100 * MS,
        &target,
        point_flag::REPLACE | point_flag::LAST,
    );
    s.offer_point(0, &p).unwrap();
    assert_eq!(s.mode(), Mode::Tracking);
}

#[test]
fn a_replacing_point_takes_over_a_stop_under_way_from_where_it_stands() {
    let (mut s, token) = enabled_with_control();
    for p in &wave_points(token, 10, 101) {
        s.offer_point(MS, p).unwrap();
    }
    for ms in 100..=500 {
        s.desired(ms * MS).unwrap();
    }
    // The holder lets go at speed: the daemon's stop begins; a new holder takes control.
    s.release_control(500 * MS, token).unwrap();
    let token = s.take_control(500 * MS, [0; 32], 200, |_| true).unwrap();
    let stopping = s.desired(501 * MS).unwrap();
    assert!(stopping.qd[0] > 1.0, "still moving: {stopping:?}");
    // Without REPLACE, a point cannot join the stop; with it, it takes over.
    let mut target = Setpoint::rest(pose());
    target.q[0] = 0.2;
    let p = point(token, 1, 900 * MS, &target, point_flag::LAST);
    assert_eq!(s.offer_point(501 * MS, &p), Err(Why::WrongMode));
    let flags = point_flag::REPLACE | point_flag::LAST;
    s.offer_point(501 * MS, &point(token, 2, 900 * MS, &target, flags))
        .unwrap();
    let mut prev = stopping;
    for ms in 502..=900 {
        assert_eq!(s.mode(), Mode::Tracking, "{ms} ms");
        let d = s.desired(ms * MS).unwrap();
        assert!((d.qd - prev.qd).amax() < 0.05, "{ms} ms: {prev:?} → {d:?}");
        prev = d;
    }
    assert!((prev.q - target.q).amax() < 1e-12);
    assert_eq!((s.mode(), s.traj_counters().completed), (Mode::Hold, 1));
}

#[test]
fn points_may_enter_the_safe_volume_but_not_leave_it_once_inside() {
    // The volume above z = 0.05 in: the held pose's tip (z = 0) is outside it, and joint
    // 3 at −0.01 rad lifts the tip to z = 0.1 in, inside.
    let mut cfg = Config::default();
    cfg.limits.safe_min_in[2] = 0.05;
    let mut s = Supervisor::new(Limits::from_config(&cfg), Kinematics::default(), pose(), 7);
    s.enable(0, &pose()).unwrap();
    let token = s.take_control(0, [0; 32], 100, |_| true).unwrap();
    let mut inside = Setpoint::rest(pose());
    inside.q[2] = -0.01;
    assert!(!s.limits().within_safe_volume(&s.kinematics().fk(&pose())));
    assert!(s.limits().within_safe_volume(&s.kinematics().fk(&inside.q)));
    s.offer_point(MS, &point(token, 1, 100 * MS, &inside, 0))
        .unwrap();
    let back = point(token, 2, 200 * MS, &Setpoint::rest(pose()), 0);
    assert_eq!(s.offer_point(MS, &back), Err(Why::OutsideSafeVolume));
}
