use super::*;
use armd_ipc_types::{CommandCode, ReplyStatus, SetpointRejection};
use std::f64::consts::FRAC_PI_2;

const MS: u64 = 1_000_000;

fn sup() -> Supervisor {
    let cfg = Config::default();
    Supervisor::new(Limits::from_config(&cfg), Kinematics::default(), pose(), 7)
}

fn pose() -> Joints {
    Joints::new(0.0, FRAC_PI_2, 0.0)
}

fn sp(token: u64, seq: u64, q: Joints) -> SetpointIn {
    SetpointIn {
        token,
        seq,
        setpoint: Setpoint::rest(q),
    }
}

fn enabled_with_control() -> (Supervisor, u64) {
    let mut s = sup();
    s.enable(0, &pose()).unwrap();
    let token = s.take_control(0, [0; 32], 100, |_| true).unwrap();
    (s, token)
}

#[test]
fn starts_disabled_with_zero_torque() {
    let mut s = sup();
    assert_eq!(s.mode(), Mode::Disabled);
    assert_eq!(s.desired(0), None);
}

#[test]
fn enable_holds_the_current_pose() {
    let mut s = sup();
    let q = Joints::new(0.1, 1.0, 0.2);
    s.enable(5, &q).unwrap();
    assert_eq!(s.mode(), Mode::Hold);
    assert_eq!(s.desired(6).unwrap().q, q);
    assert_eq!(s.events.pop().unwrap().kind, EventKind::ModeChanged);
}

#[test]
fn estop_is_latched_until_reset() {
    let (mut s, _) = enabled_with_control();
    s.estop(10);
    assert_eq!(s.desired(11), None);
    assert!(s.enable(12, &pose()).is_err());
    assert!(s.disable(12).is_err());
    assert_eq!(s.faults() & fault::ESTOP, fault::ESTOP);
    s.reset(13).unwrap();
    assert_eq!(s.mode(), Mode::Disabled);
    assert_eq!(s.faults(), 0);
    s.enable(14, &pose()).unwrap();
}

#[test]
fn first_valid_setpoint_starts_tracking_and_the_stream_times_out_into_hold() {
    let (mut s, token) = enabled_with_control();
    let q1 = pose() + Joints::repeat(0.01);
    s.offer_setpoint(MS, &sp(token, 1, q1)).unwrap();
    assert_eq!(s.mode(), Mode::Tracking);
    // 50 ms at 1 kHz = 50 cycles: the setpoint rules in the cycle that accepted it and 50
    // more; the 51st after it holds.
    for k in 0..=50 {
        assert_eq!(s.desired((1 + k) * MS).unwrap().q, q1, "cycle {k}");
        assert_eq!(s.mode(), Mode::Tracking);
    }
    let held = s.desired(52 * MS).unwrap();
    assert_eq!(s.mode(), Mode::Hold);
    assert_eq!(held, Setpoint::rest(q1));
    assert_eq!(s.counters.setpoint_timeouts, 1);
}

#[test]
fn bad_setpoints_are_rejected_counted_and_ignored() {
    let (mut s, token) = enabled_with_control();
    let ok = pose() + Joints::repeat(0.01);
    s.offer_setpoint(0, &sp(token, 5, ok)).unwrap();
    let cases = [
        (
            sp(token, 6, Joints::new(f64::NAN, 0.0, 0.0)),
            SetpointRejection::NonFinite,
        ),
        (sp(token + 2, 6, ok), SetpointRejection::NotInControl),
        (sp(token, 5, ok), SetpointRejection::OutOfOrder),
        (
            sp(token, 6, ok + Joints::new(0.0, 0.0, 0.2)),
            SetpointRejection::Jump,
        ),
        (
            sp(token, 6, Joints::new(0.0, 4.5, 0.0)),
            SetpointRejection::OutsideJointLimits,
        ),
    ];
    for (bad, why) in cases {
        assert_eq!(s.offer_setpoint(1, &bad), Err(why));
    }
    let mut fast = sp(token, 6, ok);
    fast.setpoint.qd[1] = Config::default().limits.qd_max_rad_s[1] + 1.0;
    assert_eq!(
        s.offer_setpoint(1, &fast),
        Err(SetpointRejection::OverSpeed)
    );
    assert_eq!(
        s.desired(2).unwrap().q,
        ok,
        "the last good setpoint still rules"
    );
    assert_eq!(s.counters.setpoints_rejected_total(), 6);
    assert_eq!(s.counters.setpoints_accepted, 1);
}

#[test]
fn setpoints_need_an_enabled_daemon() {
    let mut s = sup();
    let token = s.take_control(0, [0; 32], 1, |_| true).unwrap();
    assert_eq!(
        s.offer_setpoint(0, &sp(token, 1, pose())),
        Err(SetpointRejection::WrongMode)
    );
}

#[test]
fn take_control_needs_a_live_pid_and_leaves_control_free_otherwise() {
    // pid 0 used to be granted: every view then showed nobody in control while everyone
    // else was refused.
    let mut s = sup();
    assert_eq!(
        s.take_control(0, [0; 32], 0, |_| true),
        Err(Refusal::PidMissing)
    );
    assert_eq!(
        s.take_control(0, [0; 32], 4242, |pid| pid != 4242),
        Err(Refusal::PidNotRunning)
    );
    assert!(s.holder().is_none());
    assert_eq!(s.take_control(0, [0; 32], 7, |_| true).map(|_| ()), Ok(()));
    assert!(Refusal::PidMissing.reason().contains("pid"));
}

#[test]
fn the_holders_tokenless_command_is_told_its_token_is_missing() {
    // The holder is pid 100.
    let (mut s, token) = enabled_with_control();
    let err = s.authorize(1, 0, 100, |_| true).unwrap_err();
    assert_eq!(err, Refusal::TokenMissing);
    assert!(err.reason().contains("no token"), "{}", err.reason());
    // Another process, or a wrong token: control is held by another client.
    assert_eq!(s.authorize(1, 0, 200, |_| true), Err(Refusal::HolderOnly));
    assert_eq!(
        s.authorize(1, token + 2, 100, |_| true),
        Err(Refusal::HolderOnly)
    );
    assert_eq!(s.authorize(1, token, 100, |_| true), Ok(()));
}

#[test]
fn a_second_client_is_refused_while_the_holder_lives() {
    let (mut s, _) = enabled_with_control();
    let r = s.take_control(1, [1; 32], 200, |_| true);
    assert_eq!(r.unwrap_err().status(), ReplyStatus::ControlHeld);
    // The holder (pid 100) died: the next client gets control and the old token is void.
    let new = s.take_control(2, [1; 32], 200, |pid| pid != 100).unwrap();
    assert_eq!(s.holder().unwrap().pid, 200);
    assert!(s.release_control(3, new + 2).is_err());
    s.release_control(3, new).unwrap();
    assert!(s.holder().is_none());
}

#[test]
fn move_joint_is_smooth_and_ends_holding_the_target() {
    let (mut s, _) = enabled_with_control();
    let target = pose() + Joints::new(0.5, -0.3, 0.2);
    s.move_joint(0, &Setpoint::rest(pose()), &target, 2.0)
        .unwrap();
    assert_eq!(s.mode(), Mode::Moving);
    let mid = s.desired(1000 * MS).unwrap();
    assert!(
        ((mid.q - pose()) - (target - pose()) / 2.0).norm() < 1e-12,
        "a quintic is symmetric"
    );
    let end = s.desired(2000 * MS).unwrap();
    assert_eq!(end, Setpoint::rest(target));
    assert_eq!(s.mode(), Mode::Hold);
}

#[test]
fn moves_are_checked_before_anything_moves() {
    let (mut s, _) = enabled_with_control();
    let from = Setpoint::rest(pose());
    let refusals = [
        s.move_joint(0, &from, &Joints::new(0.0, 5.0, 0.0), 1.0),
        s.move_joint(0, &from, &(pose() + Joints::repeat(1.0)), 0.1),
        s.move_joint(0, &from, &pose(), -1.0),
        s.move_cartesian(0, &from, &Cartesian::new(25.0, 0.0, 0.0), 1.0),
        s.move_cartesian(0, &from, &Cartesian::new(10.0, 0.0, -8.0), 1.0),
    ];
    for r in refusals {
        assert!(r.is_err());
    }
    assert_eq!(s.mode(), Mode::Hold, "state unchanged");
    s.move_cartesian(0, &from, &Cartesian::new(13.5, 0.0, 8.0), 3.0)
        .unwrap();
    let end = s.desired(3000 * MS).unwrap();
    assert!((s.kinematics().fk(&end.q) - Cartesian::new(13.5, 0.0, 8.0)).norm() < 1e-9);
}

#[test]
fn a_cartesian_move_may_start_outside_the_safe_volume() {
    let mut s = sup();
    let hanging = Joints::new(0.0, std::f64::consts::PI, FRAC_PI_2);
    s.enable(0, &hanging).unwrap();
    assert!(!s.limits().within_safe_volume(&s.kinematics().fk(&hanging)));
    s.move_cartesian(
        0,
        &Setpoint::rest(hanging),
        &Cartesian::new(13.5, 0.0, 8.0),
        3.0,
    )
    .unwrap();
}

#[test]
fn step_jumps_the_held_pose_within_bounds() {
    let (mut s, _) = enabled_with_control();
    s.step(2.0, 0.5).unwrap();
    assert_eq!(s.desired(1).unwrap().q, pose() + Joints::new(0.0, 0.5, 0.0));
    assert!(s.step(2.0, 0.7).is_err(), "beyond max_step_rad");
    assert!(s.step(4.0, 0.1).is_err(), "no joint 4");
    assert!(s.step(3.0, f64::NAN).is_err());
    assert_eq!(
        s.desired(3).unwrap().q,
        pose() + Joints::new(0.0, 0.5, 0.0),
        "unchanged"
    );
}

#[test]
fn limits_fault_only_while_enabled() {
    let mut s = sup();
    let beyond = Joints::new(3.2, 1.0, 0.0);
    s.check_state(0, &beyond, &Joints::zeros());
    assert_eq!(s.mode(), Mode::Disabled);
    s.enable(0, &pose()).unwrap();
    let at = s.check_state(1, &beyond, &Joints::zeros());
    assert_eq!(at & 1, 1);
    assert_eq!(s.mode(), Mode::Faulted);
    assert_eq!(s.faults() & fault::JOINT_LIMIT, fault::JOINT_LIMIT);
    assert_eq!(s.desired(2), None);
}

#[test]
fn non_finite_sensor_faults() {
    let mut s = sup();
    s.check_state(0, &Joints::new(f64::NAN, 0.0, 0.0), &Joints::zeros());
    assert_eq!(s.mode(), Mode::Faulted);
    let _ = CommandCode::Enable;
}

#[test]
fn an_old_sequence_number_stays_rejected_after_the_stream_timed_out_into_hold() {
    let (mut s, token) = enabled_with_control();
    let q1 = pose() + Joints::repeat(0.01);
    s.offer_setpoint(0, &sp(token, 10, q1)).unwrap();
    for k in 0..60 {
        s.desired(k * MS);
    }
    assert_eq!(s.mode(), Mode::Hold, "timed out");
    assert_eq!(
        s.offer_setpoint(61 * MS, &sp(token, 9, q1)),
        Err(SetpointRejection::OutOfOrder)
    );
    assert_eq!(s.mode(), Mode::Hold, "the replay did not restart tracking");
    s.offer_setpoint(62 * MS, &sp(token, 11, q1)).unwrap();
    assert_eq!(s.mode(), Mode::Tracking);
    // A new holder starts its own numbering.
    let token = s
        .take_control(63 * MS, [0; 32], 101, |pid| pid == 101)
        .unwrap();
    s.offer_setpoint(64 * MS, &sp(token, 1, q1)).unwrap();
}

#[test]
fn rejections_are_reported_once_a_second_per_reason() {
    let (mut s, token) = enabled_with_control();
    while s.events.pop().is_some() {}
    let nan = sp(token, 1, Joints::new(f64::NAN, 0.0, 0.0));
    let far = sp(token, 1, pose() + Joints::new(0.0, 0.0, 0.2));
    for k in 0..1000 {
        let _ = s.offer_setpoint(k * MS, &nan);
        let _ = s.offer_setpoint(k * MS, &far);
    }
    let _ = s.offer_setpoint(1000 * MS, &nan);
    let mut details = Vec::new();
    while let Some(e) = s.events.pop() {
        assert_eq!(e.kind, EventKind::SetpointRejected);
        details.push(e.detail);
    }
    let (n, j) = (
        SetpointRejection::NonFinite.code(),
        SetpointRejection::Jump.code(),
    );
    assert_eq!(details, [n, j, n]);
    assert_eq!(s.counters.setpoints_rejected_total(), 2001);
}

#[test]
fn a_latched_e_stop_refuses_everything_that_would_change_the_arm() {
    let (mut s, _) = enabled_with_control();
    s.estop(10);
    let from = Setpoint::rest(pose());
    let latched = Err(Refusal::Latched);
    assert_eq!(s.hold(11, &from), latched);
    assert_eq!(s.step(2.0, 0.1), latched);
    assert_eq!(s.move_joint(11, &from, &pose(), 2.0), Err(Refusal::Latched));
    let target = Cartesian::new(13.5, 0.0, 8.0);
    assert_eq!(
        s.move_cartesian(11, &from, &target, 2.0),
        Err(Refusal::Latched)
    );
    assert_eq!(s.refuse_if_latched(), latched);
    assert_eq!(s.mode(), Mode::EStopped);
    s.reset(12).unwrap();
    assert_eq!(s.refuse_if_latched(), Ok(()));
}

#[test]
fn while_control_is_held_only_the_holders_token_authorizes() {
    let (mut s, token) = enabled_with_control();
    let held = s.authorize(1, token + 2, 200, |_| true);
    assert_eq!(held.unwrap_err().status(), ReplyStatus::ControlHeld);
    assert_eq!(
        s.authorize(1, 0, 200, |_| true).unwrap_err().status(),
        ReplyStatus::ControlHeld
    );
    assert_eq!(s.authorize(1, token, 100, |_| true), Ok(()));
    assert_eq!(
        s.holder().unwrap().token,
        token,
        "refusals leave the holder"
    );
    s.release_control(2, token).unwrap();
    assert_eq!(
        s.authorize(3, 0, 200, |_| true),
        Ok(()),
        "nobody holds control"
    );
}

#[test]
fn a_dead_holder_is_released_by_the_next_command() {
    let (mut s, _) = enabled_with_control();
    while s.events.pop().is_some() {}
    assert_eq!(s.authorize(5, 0, 200, |pid| pid != 100), Ok(()));
    assert!(s.holder().is_none());
    let e = s.events.pop().unwrap();
    assert_eq!((e.kind, e.detail), (EventKind::ControlReleased, 100));
}

#[test]
fn a_fault_event_carries_the_mode_it_was_raised_in_and_mode_changed_follows() {
    let (mut s, _) = enabled_with_control();
    while s.events.pop().is_some() {}
    s.fault(10, fault::JOINT_LIMIT);
    let f = s.events.pop().unwrap();
    assert_eq!((f.kind, f.mode), (EventKind::Fault, Mode::Hold));
    let m = s.events.pop().unwrap();
    assert_eq!((m.kind, m.mode), (EventKind::ModeChanged, Mode::Faulted));
    s.reset(11).unwrap();
    s.enable(12, &pose()).unwrap();
    while s.events.pop().is_some() {}
    s.estop(13);
    let f = s.events.pop().unwrap();
    assert_eq!(
        (f.kind, f.mode, f.detail),
        (EventKind::Fault, Mode::Hold, fault::ESTOP)
    );
    let m = s.events.pop().unwrap();
    assert_eq!((m.kind, m.mode), (EventKind::ModeChanged, Mode::EStopped));
}

#[test]
fn published_limits_read_back_as_the_supervisor_applies_them() {
    let mut cfg = Config::default();
    cfg.loop_.rate_hz = 500;
    cfg.daemon.setpoint_timeout_ms = 7.0;
    let back = Limits::from_published(&Limits::published(&cfg));
    // Debug prints every field: equal text is equal limits, exactly (no field is computed
    // differently on the way back but the rounded timeout, 3.5 → 4 cycles either way).
    assert_eq!(
        format!("{back:?}"),
        format!("{:?}", Limits::from_config(&cfg))
    );
    assert_eq!(back.setpoint_timeout_cycles, 4);
}

#[test]
fn a_cartesian_move_whose_path_leaves_the_safe_volume_is_refused() {
    // From (10, 0, 8) in turned by ∓0.5 rad about the base: the joint move's tip sweeps
    // the arc through x = 10 in, which a volume ending at x = 9 in leaves out though both
    // ends (x = 8.78 in) are inside it.
    let mut cfg = Config::default();
    cfg.limits.safe_max_in[0] = 9.0;
    let mut s = Supervisor::new(Limits::from_config(&cfg), Kinematics::default(), pose(), 7);
    let at = |yaw: f64| Cartesian::new(10.0 * yaw.cos(), 10.0 * yaw.sin(), 8.0);
    let from = s.kinematics().ik(&at(-0.5)).unwrap();
    s.enable(0, &from).unwrap();
    let r = s.move_cartesian(0, &Setpoint::rest(from), &at(0.5), 3.0);
    assert_eq!(r, Err(Refusal::PathLeavesSafeVolume));
    assert_eq!(
        s.move_cartesian(0, &Setpoint::rest(from), &at(-0.46), 3.0),
        Ok(3.0)
    );
}
