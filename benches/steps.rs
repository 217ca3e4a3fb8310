//! Criterion benches of the math the cycle and the simulator run, one function each, so
//! that a regression shows as a changed estimate: `cargo bench -p armd-benches --bench steps`
//! (criterion keeps the previous run under target/criterion and prints the change).

use armd_config::{Config, ControllerKind};
use armd_core::control::{AnyController, ControlInput, Controller};
use armd_core::model::{ArmModel, Kinematics};
use armd_core::plant::{Plant, SimPlant};
use armd_core::traj::{CartesianPath, Setpoint, Trajectory};
use armd_core::Joints;
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

/// A pose on the report's circle, away from singularities.
fn pose() -> (Joints, Joints) {
    (Joints::new(0.1, 1.0, 0.4), Joints::new(0.2, -0.3, 0.5))
}

fn dynamics(c: &mut Criterion) {
    let m = ArmModel::default();
    let (q, qd) = pose();
    let tau = Joints::new(0.0, 0.5, -0.2);
    c.bench_function("dynamics/forward", |b| {
        b.iter(|| m.forward(black_box(&q), black_box(&qd), black_box(&tau)))
    });
    c.bench_function("dynamics/inverse", |b| {
        b.iter(|| m.inverse(black_box(&q), black_box(&qd), black_box(&tau)))
    });
    let cfg = Config::default();
    let mut plant = SimPlant::new(m, &cfg.plant, cfg.period_s(), q);
    // One control period: `plant.substeps` RK4 steps with the torque held.
    c.bench_function("plant/rk4 period (write)", |b| {
        b.iter(|| plant.write(black_box(&tau), true).unwrap())
    });
}

fn controllers(c: &mut Criterion) {
    let cfg = Config::default();
    let (q, qd) = pose();
    let input = ControlInput {
        q,
        qd,
        des: Setpoint {
            q: q + Joints::repeat(0.01),
            qd,
            qdd: Joints::new(0.1, 0.2, -0.1),
        },
        dt: cfg.period_s(),
    };
    for kind in ControllerKind::ALL {
        let mut law = AnyController::new(kind, &cfg.controller, ArmModel::default());
        c.bench_function(&format!("control/{}", kind.name()), |b| {
            b.iter(|| law.update(black_box(&input)))
        });
    }
}

fn kinematics(c: &mut Criterion) {
    let k = Kinematics::default();
    let (q, _) = pose();
    let p = k.fk(&q);
    c.bench_function("kinematics/fk", |b| b.iter(|| k.fk(black_box(&q))));
    c.bench_function("kinematics/ik", |b| b.iter(|| k.ik(black_box(&p)).unwrap()));
    c.bench_function("kinematics/jacobian", |b| {
        b.iter(|| k.jacobian(black_box(&q)))
    });
}

fn trajectory(c: &mut Criterion) {
    let path = CartesianPath::report_circle(Kinematics::default());
    let t = path.duration() * 0.4;
    c.bench_function("trajectory/circle sample", |b| {
        b.iter(|| path.sample(black_box(t)).unwrap())
    });
}

criterion_group!(benches, dynamics, controllers, kinematics, trajectory);
criterion_main!(benches);
