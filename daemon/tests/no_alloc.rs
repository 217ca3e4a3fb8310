//! Proves that the control step allocates nothing: a counting global allocator watches
//! thousands of simulated periods of every controller on every trajectory kind. It counts
//! only on the thread under test, so the test harness's own threads cannot interfere.

use armd::model::Kinematics;
use armd::sim::Simulation;
use armd::traj::{CartesianPath, Hold, LeadIn, PolySegments, ThreePoint, Trajectory};
use armd::Joints;
use armd_config::{Config, ControllerKind};

mod support;
use support::counted;

fn trajectories() -> Vec<(&'static str, Box<dyn Trajectory>)> {
    let k = Kinematics::default();
    let hang = Joints::new(0.0, std::f64::consts::PI, std::f64::consts::FRAC_PI_2);
    vec![
        ("hold", Box::new(Hold(hang))),
        ("cubic", Box::new(PolySegments::report_cubic(hang, 0.5))),
        (
            "circle",
            Box::new(LeadIn::new(hang, CartesianPath::report_circle(k), 1.0, 1.0).unwrap()),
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

#[test]
fn simulation_steps_allocate_nothing() {
    let cfg = Config::default();
    for kind in ControllerKind::ALL {
        for (name, traj) in trajectories() {
            let q0 = traj.sample(0.0).unwrap().q;
            let mut sim = Simulation::new(&cfg, kind, traj, q0);
            sim.step().unwrap(); // warm-up outside the measured window
            let (last, n) = counted(|| {
                let mut last = 0.0;
                for _ in 0..5_000 {
                    last = sim.step().unwrap().out.tau[1];
                }
                last
            });
            assert_eq!(n, 0, "{kind} on {name}: {n} allocations in 5000 steps");
            assert!(last.is_finite());
        }
    }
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
    for kind in [ControllerKind::PidFf, ControllerKind::Ctc] {
        for (name, traj) in trajectories() {
            let q0 = traj.sample(0.0).unwrap().q;
            let mut sim = Simulation::new(&cfg, kind, traj, q0);
            sim.step().unwrap();
            let (last, n) = counted(|| {
                let mut last = 0.0;
                for _ in 0..5_000 {
                    last = sim.step().unwrap().out.tau[1];
                }
                last
            });
            assert_eq!(n, 0, "{kind} on {name}: {n} allocations in 5000 steps");
            assert!(last.is_finite());
            // The delay line was full and turned over many times.
            assert!(sim.plant().applied_torque()[1].is_finite());
        }
    }
}

#[test]
fn the_counter_sees_allocations() {
    // Guards the test above against a counter that cannot count.
    let (v, n) = counted(|| std::hint::black_box(vec![1u64, 2, 3]));
    assert!(n > 0 && v.len() == 3);
}
