//! The core's trajectory generator (`armd_core::traj::otg`, rsruckig, a pure-Rust port of
//! Ruckig) against the reference, Ruckig's own Python binding of the C++ original
//! (`armd_tests::reference`): several hundred seeded random cases, each planned by both,
//! their durations and their states along the motion compared.
//!
//! Tolerances. Both solve the same closed-form profiles in double precision, so they differ
//! only by rounding, in the order of operations and in the roots' polishing: measured, the
//! durations agree to a few 1e-15 s. The test allows a relative 1e-9 of the duration (plus
//! 1e-12 s for the shortest moves): a million times the measured difference, so that a
//! rounding change in either never fails it, and still a thousand times below anything the
//! loop could see (1 ns on a 1 s move, against a 1 ms cycle); a different profile (another
//! phase order, a missed time-optimal solution) differs by far more. A state sampled at the
//! same time differs by what a profile shifted by that duration difference `δ` would: speed
//! × δ in position, acceleration × δ in velocity, jerk × δ in acceleration, plus 1e-12 for
//! rounding of the values themselves.

use armd_config::Config;
use armd_core::supervisor::Limits;
use armd_core::traj::otg::{Generator, Motion, MotionLimits};
use armd_core::traj::Setpoint;
use armd_core::Joints;
use armd_tests::need::{require, PY_RUCKIG};
use armd_tests::reference::{self, Case, Interface};

/// Relative tolerance of a duration, and the absolute floor (s).
const DURATION_REL: f64 = 1e-9;
const DURATION_ABS: f64 = 1e-12;
/// Rounding of a sampled value itself.
const VALUE_ABS: f64 = 1e-12;
/// Samples per case: evenly over the motion, and past its end.
const SAMPLES: usize = 16;

fn shipped() -> MotionLimits {
    Limits::from_config(&Config::default()).motion
}

fn uniform(rng: &mut fastrand::Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.f64()
}

fn joints(mut f: impl FnMut(usize) -> f64) -> Joints {
    Joints::new(f(0), f(1), f(2))
}

/// Limits of an arm: speed, acceleration and jerk each over two decades.
fn random_limits(rng: &mut fastrand::Rng) -> MotionLimits {
    MotionLimits {
        qd: joints(|_| uniform(rng, 0.3, 20.0)),
        qdd: joints(|_| uniform(rng, 2.0, 120.0)),
        qddd: joints(|_| uniform(rng, 20.0, 3000.0)),
    }
}

/// The shipped limits, random ones, or the shipped ones at a speed scale, in turn.
fn limits_for(k: usize, rng: &mut fastrand::Rng) -> MotionLimits {
    match k % 3 {
        0 => shipped(),
        1 => random_limits(rng),
        _ => shipped().scaled(uniform(rng, 0.05, 1.0)),
    }
}

/// A state within `l`: |q̇| ≤ 0.8 q̇max, and |q̈| small enough that the speed it carries on
/// to under the jerk limit (q̈²/2j) stays within the speed limit, as a motion the
/// generator planned leaves it.
fn moving(rng: &mut fastrand::Rng, l: &MotionLimits) -> Setpoint {
    let q = joints(|_| uniform(rng, -3.0, 3.0));
    let qd = joints(|i| uniform(rng, -0.8, 0.8) * l.qd[i]);
    let qdd = joints(|i| {
        let room = (l.qddd[i] * (l.qd[i] - qd[i].abs())).sqrt();
        uniform(rng, -0.8, 0.8) * room.min(l.qdd[i])
    });
    Setpoint { q, qd, qdd }
}

/// A target `from.q` plus up to 3 rad per joint; one in ten within a milliradian.
fn target_near(rng: &mut fastrand::Rng, from: &Setpoint) -> Joints {
    let reach = if rng.usize(0..10) == 0 { 1e-3 } else { 3.0 };
    from.q + joints(|_| uniform(rng, -reach, reach))
}

/// Plans `case` with the core's generator, sampled over its duration and past its end.
fn push(mut case: Case, gen: &mut Generator, out: &mut Vec<(Case, Motion)>) {
    let m = plan(gen, &case, &case.limits);
    let t1 = m.duration();
    case.times = (0..SAMPLES)
        .map(|k| t1 * k as f64 / (SAMPLES - 2) as f64)
        .collect();
    out.push((case, m));
}

/// The cases, planned by the core's generator: each with its motion.
fn cases(seed: u64) -> Vec<(Case, Motion)> {
    let mut rng = fastrand::Rng::with_seed(seed);
    let mut gen = Generator::new(1e-3);
    let mut out = Vec::new();
    for k in 0..150 {
        let l = limits_for(k, &mut rng);
        let from = Setpoint::rest(joints(|_| uniform(&mut rng, -3.0, 3.0)));
        let target = target_near(&mut rng, &from);
        push(Case::to_rest(from, target, l, None), &mut gen, &mut out);
    }
    for k in 0..200 {
        let l = limits_for(k, &mut rng);
        let from = moving(&mut rng, &l);
        let target = target_near(&mut rng, &from);
        push(Case::to_rest(from, target, l, None), &mut gen, &mut out);
    }
    for k in 0..120 {
        // Stretched: to a duration of 1 to 3 times the optimum, from rest or moving.
        let l = limits_for(k, &mut rng);
        let from = if k % 2 == 0 {
            Setpoint::rest(joints(|_| uniform(&mut rng, -3.0, 3.0)))
        } else {
            moving(&mut rng, &l)
        };
        let target = target_near(&mut rng, &from);
        let mut probe = Motion::default();
        gen.to_rest(0.0, &from, &target, &l, None, &mut probe)
            .unwrap();
        let min = probe.duration() * uniform(&mut rng, 1.0, 3.0);
        push(
            Case::to_rest(from, target, l, Some(min)),
            &mut gen,
            &mut out,
        );
    }
    for k in 0..200 {
        // The daemon's every stop: to zero velocity from a moving state.
        let l = limits_for(k, &mut rng);
        let from = moving(&mut rng, &l);
        push(
            Case::to_velocity(from, Joints::zeros(), l),
            &mut gen,
            &mut out,
        );
    }
    for k in 0..60 {
        let l = limits_for(k, &mut rng);
        let from = moving(&mut rng, &l);
        let v = joints(|i| uniform(&mut rng, -0.8, 0.8) * l.qd[i]);
        push(Case::to_velocity(from, v, l), &mut gen, &mut out);
    }
    out
}

/// The largest difference of each kind found, each as a share of its tolerance too.
#[derive(Default, Debug)]
struct Worst {
    duration_rel: f64,
    q: f64,
    qd: f64,
    qdd: f64,
    share: f64,
}

/// Ok when `ours` is `theirs` within the tolerances (recording the differences in `w`),
/// else what differs.
fn compare(
    case: &Case,
    ours: &Motion,
    theirs: &reference::Planned,
    w: &mut Worst,
) -> Result<(), String> {
    let (t_ours, t_ref) = (ours.duration(), theirs.duration);
    let delta = DURATION_REL * t_ref + DURATION_ABS;
    let dt = (t_ours - t_ref).abs();
    if dt > delta {
        return Err(format!("duration {t_ours} s, the reference's {t_ref} s"));
    }
    w.duration_rel = w.duration_rel.max(dt / t_ref.max(1e-300));
    w.share = w.share.max(dt / delta);
    if case
        .minimum_duration
        .is_some_and(|min| t_ref < min * (1.0 - 1e-12))
    {
        return Err(format!("the reference's {t_ref} s is shorter than asked"));
    }
    let l = &case.limits;
    for (k, (&t, r)) in case.times.iter().zip(&theirs.samples).enumerate() {
        let s = ours.eval(t);
        for j in 0..3 {
            let checks = [
                ("q", s.q[j], r.q[j], l.qd[j], &mut w.q),
                ("q̇", s.qd[j], r.qd[j], l.qdd[j], &mut w.qd),
                ("q̈", s.qdd[j], r.qdd[j], l.qddd[j], &mut w.qdd),
            ];
            for (what, a, b, rate, worst) in checks {
                let tol = rate * delta + VALUE_ABS * (1.0 + b.abs());
                let d = (a - b).abs();
                if d > tol {
                    return Err(format!(
                        "sample {k} (t {t} s), joint {j}: {what} {a}, the reference's {b} \
                         (tolerance {tol})"
                    ));
                }
                *worst = worst.max(d);
                w.share = w.share.max(d / tol);
            }
        }
    }
    Ok(())
}

fn plan(gen: &mut Generator, c: &Case, limits: &MotionLimits) -> Motion {
    let mut m = Motion::default();
    let min = c.minimum_duration;
    match c.interface {
        Interface::Position => gen.to_rest(0.0, &c.from, &c.target.q, limits, min, &mut m),
        Interface::Velocity => gen.to_velocity(0.0, &c.from, &c.target.qd, limits, &mut m),
    }
    .unwrap_or_else(|e| panic!("the core's generator: {e} for {c:?}"));
    m
}

#[test]
fn the_generator_plans_every_case_as_the_reference_ruckig_does() {
    if !require(PY_RUCKIG) {
        return;
    }
    let cases = cases(0x25_0717);
    let only: Vec<Case> = cases.iter().map(|(c, _)| c.clone()).collect();
    let answers = reference::compute(&only);
    let mut worst = Worst::default();
    let mut differ = Vec::new();
    let mut joint_by_joint = 0;
    for (i, ((case, ours), theirs)) in cases.iter().zip(&answers).enumerate() {
        let theirs = theirs
            .as_ref()
            .unwrap_or_else(|e| panic!("case {i}: the reference refused it ({e}): {case:?}"));
        if !ours.synchronised() {
            // rsruckig's synchronised velocity change broke the jerk limit (core's otg.rs
            // says how): planned joint by joint, the slowest joint's time is the same, the
            // others arrive earlier than the reference's. Only velocity changes do this.
            joint_by_joint += 1;
            let (a, b) = (ours.duration(), theirs.duration);
            if !matches!(case.interface, Interface::Velocity)
                || (a - b).abs() > DURATION_REL * b + DURATION_ABS
            {
                differ.push(format!("case {i}: planned joint by joint, {a} s vs {b} s"));
            }
            continue;
        }
        if let Err(e) = compare(case, ours, theirs, &mut worst) {
            differ.push(format!("case {i} ({:?}): {e}: {case:?}", case.interface));
        }
    }
    let shipped_cases = cases.iter().filter(|(c, _)| c.limits == shipped()).count();
    assert!(
        shipped_cases >= 200,
        "the shipped limits in {shipped_cases} cases"
    );
    // The measured differences, for the record (docs: the tolerances above).
    eprintln!(
        "{} cases ({shipped_cases} at the shipped limits, {joint_by_joint} planned joint by \
         joint): worst {worst:?}",
        cases.len()
    );
    // The fallback stays the exception it was measured to be (15 of 730).
    assert!(
        joint_by_joint * 20 <= cases.len(),
        "{joint_by_joint} cases planned joint by joint"
    );
    assert!(
        differ.is_empty(),
        "{} of {} cases differ from the reference; the first:\n{}",
        differ.len(),
        cases.len(),
        differ[..differ.len().min(3)].join("\n")
    );
}

/// The comparison catches a different motion: the same cases planned by the core with
/// every limit 1e-6 larger (a plan a millionth faster) fail it.
#[test]
fn a_motion_planned_to_slightly_different_limits_fails_the_comparison() {
    if !require(PY_RUCKIG) {
        return;
    }
    let cases: Vec<(Case, Motion)> = cases(7)
        .into_iter()
        .filter(|(c, _)| c.minimum_duration.is_none())
        .step_by(25)
        .collect();
    let only: Vec<Case> = cases.iter().map(|(c, _)| c.clone()).collect();
    let answers = reference::compute(&only);
    let mut gen = Generator::new(1e-3);
    for ((case, _), theirs) in cases.iter().zip(answers) {
        let l = case.limits;
        let off = MotionLimits {
            qd: l.qd * (1.0 + 1e-6),
            qdd: l.qdd * (1.0 + 1e-6),
            qddd: l.qddd * (1.0 + 1e-6),
        };
        let m = plan(&mut gen, case, &off);
        let r = compare(case, &m, &theirs.unwrap(), &mut Worst::default());
        assert!(r.is_err(), "a plan 1e-6 off passed: {case:?}");
    }
}

/// Found by the comparison above: a stop (velocity interface, synchronised to another
/// joint's longer stop) on which joint 3, moving slowly against its acceleration, was
/// planned with a jerk of 8493 rad/s³ against its 1960 limit. The reference brakes it
/// within the limit. The jerk is the generator's own (`eval_with_jerk`), sampled finely.
#[test]
fn a_synchronised_stop_keeps_every_joints_jerk_limit() {
    let from = Setpoint {
        q: Joints::new(
            2.8709336021671623,
            -0.25180101740119243,
            0.15357099490088366,
        ),
        qd: Joints::new(
            -6.387500398041943,
            -1.0083534003182406,
            -0.10404085055007051,
        ),
        qdd: Joints::new(12.84329301575504, -1.7748725809703805, 42.038428001887475),
    };
    let l = shipped();
    let mut m = Motion::default();
    Generator::new(1e-3)
        .to_velocity(0.0, &from, &Joints::zeros(), &l, &mut m)
        .unwrap();
    // rsruckig's synchronised plan broke the jerk limit here: the core planned it again
    // joint by joint.
    assert!(!m.synchronised());
    for k in 0..=1000 {
        let t = m.duration() * k as f64 / 1000.0;
        let (s, jerk) = m.eval_with_jerk(t);
        for i in 0..3 {
            assert!(
                jerk[i].abs() <= l.qddd[i] * (1.0 + 1e-9),
                "t {t} s: joint {i}'s jerk {} (limit {}), state {s:?}",
                jerk[i],
                l.qddd[i]
            );
        }
    }
}

/// Without the reference: every motion of the random cases keeps its limits all along (the
/// cases start within them), sampled at 400 points with the generator's own jerk.
#[test]
fn every_planned_motion_keeps_its_speed_acceleration_and_jerk_limits() {
    let mut over = Vec::new();
    for (n, (case, m)) in cases(0x25_0717).iter().enumerate() {
        let l = &case.limits;
        let worst = (0..=400)
            .map(|k| m.eval_with_jerk(m.duration() * k as f64 / 400.0))
            .flat_map(|(s, j)| {
                (0..3).map(move |i| {
                    let shares = [
                        s.qd[i].abs() / l.qd[i],
                        s.qdd[i].abs() / l.qdd[i],
                        j[i].abs() / l.qddd[i],
                    ];
                    shares.into_iter().fold(0.0, f64::max)
                })
            })
            .fold(0.0, f64::max);
        if worst > 1.0 + 1e-9 {
            over.push(format!(
                "case {n} ({:?}): {worst:.3} of a limit",
                case.interface
            ));
        }
    }
    assert!(
        over.is_empty(),
        "{} motions exceed a limit: {}",
        over.len(),
        over.join("; ")
    );
}
