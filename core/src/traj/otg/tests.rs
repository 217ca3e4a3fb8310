use super::*;

fn limits() -> MotionLimits {
    MotionLimits {
        qd: Joints::new(3.0, 4.0, 5.0),
        qdd: Joints::new(20.0, 30.0, 40.0),
        qddd: Joints::new(400.0, 600.0, 800.0),
    }
}

/// Samples `m` every 0.1 ms from its start to past its end.
fn samples(m: &Motion) -> impl Iterator<Item = (f64, Setpoint, Joints)> + '_ {
    let n = ((m.duration() + 0.05) / 1e-4) as usize;
    (0..=n).map(move |k| {
        let t = m.t0() + k as f64 * 1e-4;
        let (s, j) = m.eval_with_jerk(t);
        (t, s, j)
    })
}

fn assert_within(m: &Motion, l: &MotionLimits) {
    for (t, s, j) in samples(m) {
        for i in 0..3 {
            assert!(
                s.qd[i].abs() <= l.qd[i] * (1.0 + 1e-9),
                "q̇{i} at {t}: {s:?}"
            );
            assert!(
                s.qdd[i].abs() <= l.qdd[i] * (1.0 + 1e-9),
                "q̈{i} at {t}: {s:?}"
            );
            assert!(
                j[i].abs() <= l.qddd[i] * (1.0 + 1e-9),
                "jerk {i} at {t}: {j:?}"
            );
        }
    }
}

#[test]
fn a_move_keeps_every_limit_and_all_joints_arrive_together_at_rest() {
    let mut g = Generator::new(1e-3);
    let mut m = Motion::default();
    let from = Setpoint::rest(Joints::new(0.0, 1.0, -0.5));
    let target = Joints::new(1.5, 0.2, 0.5);
    g.to_rest(2.0, &from, &target, &limits(), None, &mut m)
        .unwrap();
    assert_within(&m, &limits());
    assert_eq!(m.eval(2.0), from);
    let end = m.eval(m.t1());
    assert!((end.q - target).amax() < 1e-9 && end.qd.amax() < 1e-9 && end.qdd.amax() < 1e-9);
    // Time-synchronised: each joint is still on its way until just before the end.
    let before = m.eval(m.t1() - 0.02);
    for i in 0..3 {
        assert!(
            (before.q[i] - target[i]).abs() > 1e-7,
            "joint {i} arrived early"
        );
    }
    // Joint 1 travels farthest at the lowest limits: it sets the time, which no motion
    // within its limits can beat: the rest-to-rest bang-bang time at its acceleration.
    assert!(m.duration() >= 2.0 * (1.5f64 / 20.0).sqrt());
}

#[test]
fn a_stretched_move_takes_the_given_time_and_a_shorter_one_takes_the_optimum() {
    let mut g = Generator::new(1e-3);
    let (mut fast, mut slow) = (Motion::default(), Motion::default());
    let from = Setpoint::rest(Joints::zeros());
    let target = Joints::new(1.0, -1.0, 0.5);
    g.to_rest(0.0, &from, &target, &limits(), None, &mut fast)
        .unwrap();
    g.to_rest(0.0, &from, &target, &limits(), Some(3.0), &mut slow)
        .unwrap();
    assert!(fast.duration() < 3.0);
    assert!((slow.duration() - 3.0).abs() < 1e-9);
    assert_within(&slow, &limits());
    g.to_rest(0.0, &from, &target, &limits(), Some(0.1), &mut slow)
        .unwrap();
    assert!((slow.duration() - fast.duration()).abs() < 1e-12);
}

#[test]
fn a_stop_from_full_speed_comes_to_rest_within_the_limits_along_the_motion() {
    let mut g = Generator::new(1e-3);
    let mut m = Motion::default();
    let l = limits();
    let from = Setpoint {
        q: Joints::zeros(),
        qd: Joints::new(3.0, -4.0, 2.0),
        // At the speed limit an acceleration outward would overshoot it by q̈²/(2·jerk)
        // whatever the generator does: these accelerate no joint beyond its speed.
        qdd: Joints::new(-5.0, 0.0, 10.0),
    };
    g.to_velocity(0.0, &from, &Joints::zeros(), &l, &mut m)
        .unwrap();
    assert_within(&m, &l);
    let end = m.eval(m.t1() + 1.0);
    assert!(end.qd.amax() < 1e-9 && end.qdd.amax() < 1e-9, "{end:?}");
    // Along the motion: joint 1 ends ahead, joint 2 behind, and the range includes both.
    assert!(end.q[0] > 0.0 && end.q[1] < 0.0);
    let r = m.position_range();
    assert!(r[0].1 >= end.q[0] - 1e-12 && r[1].0 <= end.q[1] + 1e-12);
}

#[test]
fn scaling_follows_the_same_path_in_one_over_s_the_time() {
    let mut g = Generator::new(1e-3);
    let (mut full, mut half) = (Motion::default(), Motion::default());
    let from = Setpoint::rest(Joints::zeros());
    let target = Joints::new(1.0, 2.0, -0.5);
    g.to_rest(0.0, &from, &target, &limits(), None, &mut full)
        .unwrap();
    g.to_rest(0.0, &from, &target, &limits().scaled(0.5), None, &mut half)
        .unwrap();
    assert!((half.duration() - 2.0 * full.duration()).abs() < 1e-9);
    for k in 0..=20 {
        let t = full.duration() * k as f64 / 20.0;
        assert!((half.eval(2.0 * t).q - full.eval(t).q).amax() < 1e-9);
    }
}

#[test]
fn bad_inputs_are_refused_before_the_generator_sees_them() {
    let mut g = Generator::new(1e-3);
    let mut m = Motion::default();
    let from = Setpoint::rest(Joints::zeros());
    let nan = Joints::new(f64::NAN, 0.0, 0.0);
    let zero_jerk = MotionLimits {
        qddd: Joints::zeros(),
        ..limits()
    };
    assert_eq!(
        g.to_rest(0.0, &from, &nan, &limits(), None, &mut m),
        Err(PlanError::BadInput)
    );
    assert_eq!(
        g.to_rest(0.0, &from, &Joints::zeros(), &zero_jerk, None, &mut m),
        Err(PlanError::BadInput)
    );
    assert_eq!(
        g.to_velocity(
            0.0,
            &Setpoint::rest(nan),
            &Joints::zeros(),
            &limits(),
            &mut m
        ),
        Err(PlanError::BadInput)
    );
}
