use super::*;
use crate::build::{plan, Source};
use crate::check::check;
use crate::refusal::PlanError;
use armd_config::Config;

const KIN: Kinematics = Kinematics { link_in: 10.0 };
/// arm-traj's default point spacing (100 points/s).
const EVERY: u64 = 10_000_000;

fn at(p: [f64; 3]) -> Joints {
    KIN.ik(&Cartesian::from(p)).unwrap()
}

/// Distance of `p` from the line through `a` and `b`: |(p − a) × (b − a)| / |b − a|.
fn off_line(p: &Cartesian, a: &Cartesian, b: &Cartesian) -> f64 {
    (p - a).cross(&(b - a)).norm() / (b - a).norm()
}

fn line_source(to: [f64; 3], limits: PathLimits, duration: Option<f64>) -> Source {
    Source::Line {
        to,
        limits,
        duration,
    }
}

#[test]
fn the_sampled_tip_lies_on_the_line_and_fk_of_ik_is_the_identity_along_it() {
    let (a, b) = ([10.0, -2.0, 8.0], [13.0, 3.0, 11.0]);
    let line = Line::new(KIN, at(a), Cartesian::from(b), &PathLimits::default(), None).unwrap();
    let (a, b) = (Cartesian::from(a), Cartesian::from(b));
    let n = (line.duration() / 1e-3).ceil() as usize;
    for k in 0..=n {
        let t = k as f64 * 1e-3;
        let s = line.sample(t).unwrap();
        let tip = KIN.fk(&s.q);
        assert!(off_line(&tip, &a, &b) < 1e-9, "t = {t}: {tip:?}");
        // Between the ends, and where the profile says along the line.
        let along = (tip - a).dot(&(b - a)) / (b - a).norm();
        assert!((along - line.along(t).0).abs() < 1e-9, "t = {t}");
        assert!((-1e-9..=(b - a).norm() + 1e-9).contains(&along), "t = {t}");
        // IK of the tip gives the joints back: FK∘IK is the identity along the line.
        assert!((KIN.ik(&tip).unwrap() - s.q).amax() < 1e-9, "t = {t}");
        // q̇ realises the tip velocity along the line: J q̇ = ṡ u.
        let v = KIN.jacobian(&s.q) * s.qd;
        assert!((v - (b - a) / (b - a).norm() * line.along(t).1).norm() < 1e-9);
    }
    let start = line.sample(0.0).unwrap();
    assert!((start.q - at([10.0, -2.0, 8.0])).amax() < 1e-12);
    assert!(start.qd.amax() < 1e-12 && start.qdd.amax() < 1e-12);
    let end = line.sample(line.duration()).unwrap();
    assert!((KIN.fk(&end.q) - b).norm() < 1e-9);
    assert_eq!((end.qd.amax(), end.qdd.amax()), (0.0, 0.0));
}

#[test]
fn the_profile_keeps_its_path_limits_and_is_time_optimal() {
    let limits = PathLimits::default();
    let from = at([10.0, 0.0, 8.0]);
    // 5 in: long enough to reach both the speed and the acceleration limit (v ≥ a²/j and
    // L ≥ v(v/a + a/j)), so the optimum is the textbook L/v + v/a + a/j = 0.5 + 0.2 + 0.1 s.
    let line = Line::new(KIN, from, Cartesian::new(15.0, 0.0, 8.0), &limits, None).unwrap();
    assert!((line.duration() - 0.8).abs() < 1e-9, "{}", line.duration());
    let dt = 1e-5;
    let n = (line.duration() / dt).ceil() as usize;
    let (mut peak_v, mut peak_a, mut peak_j) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut before = line.along(0.0);
    for k in 1..=n {
        let now = line.along(k as f64 * dt);
        assert!(now.0 >= before.0 - 1e-12 && now.0 <= 5.0 + 1e-12);
        peak_v = peak_v.max(now.1.abs());
        peak_a = peak_a.max(now.2.abs());
        peak_j = peak_j.max(((now.2 - before.2) / dt).abs());
        before = now;
    }
    let tol = 1e-9;
    assert!(peak_v <= limits.v_in_s + tol && peak_v > limits.v_in_s - 1e-6);
    assert!(peak_a <= limits.a_in_s2 + tol && peak_a > limits.a_in_s2 - 1e-6);
    assert!(peak_j <= limits.j_in_s3 * (1.0 + 1e-6), "{peak_j}");
    let end = line.along(line.duration());
    assert!(
        (end.0 - 5.0).abs() < 1e-12 && end.1 == 0.0 && end.2 == 0.0,
        "{end:?}"
    );
    // At half speed (v·s, a·s², j·s³) the same line takes twice as long.
    let half = limits.scaled(0.5);
    let slow = Line::new(KIN, from, Cartesian::new(15.0, 0.0, 8.0), &half, None).unwrap();
    assert!((slow.duration() - 1.6).abs() < 1e-9, "{}", slow.duration());
}

#[test]
fn a_duration_stretches_the_profile_and_a_shorter_one_is_refused_naming_the_optimum() {
    let (from, to) = (at([10.0, 0.0, 8.0]), Cartesian::new(15.0, 0.0, 8.0));
    let limits = PathLimits::default();
    let line = Line::new(KIN, from, to, &limits, Some(2.0)).unwrap();
    assert!((line.duration() - 2.0).abs() < 1e-9);
    assert!((line.optimum_s() - 0.8).abs() < 1e-9);
    assert!((KIN.fk(&line.sample(2.0).unwrap().q) - to).norm() < 1e-9);
    let e = Line::new(KIN, from, to, &limits, Some(0.5)).unwrap_err();
    assert!(matches!(e, LineError::TooShort { .. }), "{e:?}");
    assert!(e.to_string().contains("(0.800 s)"), "{e}");
}

#[test]
fn typical_lines_at_the_default_limits_pass_the_daemons_checks() {
    let cfg = Config::default();
    for (a, b) in [
        ([10.0, 0.0, 8.0], [13.5, 0.0, 8.0]),
        ([10.0, 0.0, 8.0], [8.0, 5.0, 12.0]),
        ([12.0, -4.0, 2.0], [6.0, 4.0, 10.0]),
        // tests/tests/linear_move_e2e.rs's line.
        ([10.0, -2.0, 8.0], [13.0, 3.0, 11.0]),
    ] {
        let p = plan(&line_source(b, PathLimits::default(), None), &cfg, at(a)).unwrap();
        assert!(p.motion_limited && p.cartesian && p.lead_s == 0.0);
        check(&p, &cfg, EVERY).unwrap_or_else(|e| panic!("{a:?} → {b:?}: {e}"));
    }
}

#[test]
fn a_line_through_a_joint_limit_is_refused_at_its_first_point_naming_the_joint() {
    // The base angle θ1 = atan2(y, x) sweeps from −0.46 to 0.46 rad along y at x = 10:
    // with q_max_rad[0] = 0.2 the first point past it is at y = 10·tan 0.2 = 2.027 in.
    let mut cfg = Config::default();
    cfg.limits.q_max_rad[0] = 0.2;
    let src = line_source([10.0, 5.0, 8.0], PathLimits::default(), None);
    let p = plan(&src, &cfg, at([10.0, -5.0, 8.0])).unwrap();
    let e = check(&p, &cfg, EVERY).unwrap_err();
    let PlanError::Limits { message, .. } = &e else {
        panic!("{e:?}")
    };
    assert!(message.contains("joint 1 would be at 0.200"), "{message}");
    assert!(message.contains("limits.q_min_rad, q_max_rad"), "{message}");
    // The tip named is the first sample past the limit: within a period's travel
    // (10 in/s × 1 ms) of y = 2.027 in.
    let tip = message.rsplit("the tip would be at (").next().unwrap();
    let y: f64 = tip.split(", ").nth(1).unwrap().parse().unwrap();
    let y0 = 10.0 * 0.2_f64.tan();
    assert!(y >= y0 - 1e-3 && y <= y0 + 0.011, "{y} vs {y0}: {message}");
    let t: f64 = message["at t = ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let line = Line::new(
        KIN,
        at([10.0, -5.0, 8.0]),
        Cartesian::new(10.0, 5.0, 8.0),
        &PathLimits::default(),
        None,
    )
    .unwrap();
    assert!((line.tip(t)[1] - y).abs() < 1e-3, "{t}");
}

#[test]
fn a_line_out_past_the_reach_is_refused_by_the_joints_motion_limits_before_it() {
    // Towards the 20 in reach the elbow's angle γ = acos(d/2L) changes ever faster:
    // γ̈ = ḋ²·d/(4L² − d²)^1.5 is 250 rad/s² at 19.9 in and 10 in/s, over joint 2's and 3's
    // limits (33, 98 rad/s²), and its jerk grows faster still: a joint's acceleration or
    // jerk limit is broken before the line leaves the reach or the safe volume.
    let cfg = Config::default();
    let src = line_source([25.0, 0.0, 0.0], PathLimits::default(), None);
    let e = check(
        &plan(&src, &cfg, at([10.0, 0.0, 0.0])).unwrap(),
        &cfg,
        EVERY,
    )
    .unwrap_err();
    let PlanError::Motion { joint, key, .. } = &e else {
        panic!("{e:?}")
    };
    assert!(*joint == 1 || *joint == 2, "{e}");
    assert!(
        ["limits.qdd_max_rad_s2", "limits.qddd_max_rad_s3"].contains(key),
        "{e}"
    );
    let e = e.to_string();
    assert!(
        e.starts_with("at t = ") && e.contains(&format!("joint {}", joint + 1)),
        "{e}"
    );
    let x: f64 = e.rsplit("the tip would be at (").next().unwrap()[..6]
        .trim_end_matches(',')
        .parse()
        .unwrap();
    assert!(x > 18.0 && x < 20.0, "{e}");
}

#[test]
fn bad_starts_and_targets_are_refused_by_name() {
    let limits = PathLimits::default();
    let q = at([10.0, 0.0, 8.0]);
    let e = Line::new(KIN, q, KIN.fk(&q), &limits, None).unwrap_err();
    assert!(matches!(e, LineError::AtTarget { .. }), "{e:?}");
    // The same tip on the elbow-down branch: θ2' = θ2 + 2γ, θ3' = θ3 − 2γ.
    let p = Cartesian::new(10.0, 0.0, 8.0);
    let d = p.norm();
    let gamma = (100.0 - d * d / 4.0).sqrt().atan2(d / 2.0);
    let down = Joints::new(q[0], q[1] + 2.0 * gamma, q[2] - 2.0 * gamma);
    assert!((KIN.fk(&down) - p).norm() < 1e-9);
    let e = Line::new(KIN, down, Cartesian::new(12.0, 0.0, 8.0), &limits, None).unwrap_err();
    assert!(matches!(e, LineError::OtherBranch { .. }), "{e:?}");
    let e = Line::new(KIN, q, Cartesian::new(f64::NAN, 0.0, 8.0), &limits, None).unwrap_err();
    assert_eq!(e, LineError::BadInput);
}
