//! Proves that the control step allocates nothing: a counting global allocator watches
//! thousands of simulated periods of every controller on every trajectory kind. It counts
//! only on the thread under test, so the test harness's own threads cannot interfere.

use armd_config::{Config, ControllerKind};
use armd_core::model::Kinematics;
use armd_core::sim::{SimError, Simulation};
use armd_core::traj::{CartesianPath, Hold, LeadIn, PolySegments, ThreePoint, Trajectory};
use armd_core::Joints;

use armd_alloc_count::counted;

/// The lead-in's limits as armd-plan gives them: the shipped motion limits, capped at the
/// lead-in's speed.
fn lead_limits() -> armd_core::traj::MotionLimits {
    armd_core::supervisor::Limits::from_config(&Config::default())
        .motion
        .capped(1.0)
}

fn trajectories() -> Vec<(&'static str, Box<dyn Trajectory>)> {
    let k = Kinematics::default();
    let hang = Joints::new(0.0, std::f64::consts::PI, std::f64::consts::FRAC_PI_2);
    vec![
        ("hold", Box::new(Hold(hang))),
        ("cubic", Box::new(PolySegments::report_cubic(hang, 0.5))),
        (
            "circle",
            Box::new(
                LeadIn::new(hang, CartesianPath::report_circle(k), 1.0, &lead_limits()).unwrap(),
            ),
        ),
        (
            "infinity-3pt",
            Box::new(ThreePoint {
                inner: CartesianPath::report_infinity(k),
                delta_s: 0.005,
            }),
        ),
    ]
}

/// Runs every trajectory under each of `kinds` for 5000 steps (or until the daemon's cycle
/// faults) after a warm-up step, asserting that the steps allocate nothing, then hands each
/// simulation to `after`.
fn assert_steps_allocate_nothing(
    cfg: &Config,
    kinds: &[ControllerKind],
    after: impl Fn(&Simulation<Box<dyn Trajectory>>),
) {
    for &kind in kinds {
        for (name, traj) in trajectories() {
            let q0 = traj.sample(0.0).unwrap().q;
            let mut sim = Simulation::new(cfg, kind, traj, q0);
            sim.step().unwrap(); // warm-up outside the measured window
                                 // Until the daemon's cycle faults, as the live daemon would (zero torque with
                                 // `off` lets the arm fall onto a soft limit; a long actuation delay makes a law
                                 // overshoot its speed limit): the fault's cycle is counted too.
            let ((last, steps), n) = counted(|| {
                let (mut last, mut steps) = (0.0, 0);
                while steps < 5_000 {
                    match sim.step() {
                        Ok(s) => last = s.out.tau[1],
                        Err(SimError::Faulted { .. }) => break,
                        Err(e) => panic!("{kind} on {name}: {e}"),
                    }
                    steps += 1;
                }
                (last, steps)
            });
            // At least one and a half turns of the longest delay line (100 periods).
            assert!(
                steps >= 150,
                "{kind} on {name}: only {steps} steps before a fault"
            );
            assert_eq!(n, 0, "{kind} on {name}: {n} allocations in {steps} steps");
            assert!(last.is_finite());
            after(&sim);
        }
    }
}

#[test]
fn simulation_steps_allocate_nothing() {
    assert_steps_allocate_nothing(&Config::default(), &ControllerKind::ALL, |_| {});
}

#[test]
fn simulation_steps_with_every_plant_effect_allocate_nothing() {
    // The arm as it really is: another arm than the model, torque quantisation, the
    // longest actuation delay, encoder quantisation and noise.
    let text =
        "[plant]\nactuation_delay_periods = 100\ntorque_quantum_nm = [0.0002, 0.0002, 0.0002]\n\
                encoder_counts_per_rev = 4096\nsensor_noise_rad = 1e-4\n\
                [plant.truth]\np = [0.033, 0.0115, 0.0084, 0.083, 0.027]\n";
    let cfg = Config::from_toml_str(text, "effects.toml").unwrap();
    let kinds = [ControllerKind::PidFf, ControllerKind::Ctc];
    assert_steps_allocate_nothing(&cfg, &kinds, |sim| {
        // The delay line was full and turned over (the fault, if any, came later).
        assert!(sim.plant().applied_torque()[1].is_finite());
    });
}

#[test]
fn the_counter_sees_allocations() {
    // Guards the test above against a counter that cannot count.
    let (v, n) = counted(|| std::hint::black_box(vec![1u64, 2, 3]));
    assert!(n > 0 && v.len() == 3);
}
