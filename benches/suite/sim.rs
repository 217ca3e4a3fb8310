//! Offline simulator speed: simulated seconds per wall second for the report's circle with
//! each controller, beside the floor of a bare plant integration (no control, no
//! trajectory); and one plant step beside a bare RK4 step of the same equations. Timings
//! are medians of several runs in one process, so the ratios between rows hold on a noisy
//! machine.

use crate::report::{self, Row};
use armd_config::{Config, ControllerKind};
use armd_core::model::{ArmModel, Kinematics};
use armd_core::plant::{Plant, SimPlant};
use armd_core::sim::Simulation;
use armd_core::traj::{CartesianPath, Trajectory};
use armd_core::Joints;
use std::hint::black_box;
use std::time::Instant;

/// The target: simulated seconds per wall second.
const MIN_SPEED: f64 = 2000.0;
/// Plant steps per timing of the step rows.
const STEPS: u32 = 20_000;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Wall seconds to simulate the circle once with `kind`, and its periods.
fn circle_once(cfg: &Config, kind: ControllerKind) -> (f64, u64) {
    let path = CartesianPath::report_circle(Kinematics::default());
    let q0 = path.sample(0.0).unwrap().q;
    let periods = (path.duration() / cfg.period_s()).round() as u64;
    let mut sim = Simulation::new(cfg, kind, path, q0);
    let start = Instant::now();
    for _ in 0..periods {
        black_box(sim.step().unwrap());
    }
    (start.elapsed().as_secs_f64(), periods)
}

/// Wall seconds for `periods` plant periods with a constant torque (the floor of a period).
fn bare_plant_once(cfg: &Config, periods: u64) -> f64 {
    let mut plant = new_plant(cfg);
    let start = Instant::now();
    for _ in 0..periods {
        plant
            .write(black_box(&Joints::new(0.0, 0.1, -0.1)), true)
            .unwrap();
    }
    start.elapsed().as_secs_f64()
}

fn new_plant(cfg: &Config) -> SimPlant {
    SimPlant::new(
        ArmModel::default(),
        &cfg.plant,
        cfg.period_s(),
        Joints::new(0.0, 1.0, 0.2),
    )
}

/// ns per `SimPlant` period (read the sensors, then write: hold the torque and integrate).
fn plant_step_ns(cfg: &Config) -> f64 {
    let mut plant = new_plant(cfg);
    let tau = Joints::new(0.0, 0.1, -0.1);
    let start = Instant::now();
    for _ in 0..STEPS {
        black_box(plant.read().unwrap());
        plant.write(black_box(&tau), true).unwrap();
    }
    start.elapsed().as_nanos() as f64 / f64::from(STEPS)
}

/// The floor: classic RK4 on `ArmModel::forward`, the plant's substeps per period, with
/// nothing else (no sensor model, no state kept beyond q, q̇).
fn bare_rk4_ns(cfg: &Config) -> f64 {
    let m = ArmModel::default();
    let h = cfg.period_s() / f64::from(cfg.plant.substeps);
    let tau = Joints::new(0.0, 0.1, -0.1);
    let (mut q, mut w) = (Joints::new(0.0, 1.0, 0.2), Joints::zeros());
    let start = Instant::now();
    for _ in 0..STEPS {
        for _ in 0..cfg.plant.substeps {
            let f = |q: &Joints, w: &Joints| m.forward(q, w, black_box(&tau));
            let a1 = f(&q, &w);
            let (q2, w2) = (q + w * (h / 2.0), w + a1 * (h / 2.0));
            let a2 = f(&q2, &w2);
            let (q3, w3) = (q + w2 * (h / 2.0), w + a2 * (h / 2.0));
            let a3 = f(&q3, &w3);
            let (q4, w4) = (q + w3 * h, w + a3 * h);
            let a4 = f(&q4, &w4);
            q += (w + w2 * 2.0 + w3 * 2.0 + w4) * (h / 6.0);
            w += (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (h / 6.0);
        }
        black_box((&q, &w));
    }
    start.elapsed().as_nanos() as f64 / f64::from(STEPS)
}

/// The rows: one per controller (ns per period and real-time factor against the bare
/// plant) and the plant step against bare RK4. `runs`: timings per median.
pub fn rows(runs: usize, ctx: &mut Vec<String>) -> Vec<Row> {
    let cfg = Config::default();
    ctx.push(format!(
        "offline sim: the report's circle ({:.0} s with ramps) at 1 kHz, {} RK4 substeps, \
         median of {runs} runs per controller",
        CartesianPath::report_circle(Kinematics::default()).duration(),
        cfg.plant.substeps
    ));
    let periods = circle_once(&cfg, ControllerKind::Off).1;
    let sim_s = periods as f64 * cfg.period_s();
    let floor = median((0..runs).map(|_| bare_plant_once(&cfg, periods)).collect());
    let floor_ns = floor * 1e9 / periods as f64;
    let mut rows = Vec::new();
    for kind in ControllerKind::ALL {
        let wall = median((0..runs).map(|_| circle_once(&cfg, kind).0).collect());
        let ns = wall * 1e9 / periods as f64;
        let speed = sim_s / wall;
        rows.push(Row {
            case: format!("offline sim, {}", kind.name()),
            metric: "ns / period (sim s / wall s)".into(),
            ours: format!("{ns:.0} ns ({speed:.0}×)"),
            reference: format!("{floor_ns:.0} ns ({:.0}×, bare plant)", sim_s / floor),
            ratio: report::ratio(ns, floor_ns),
            target: format!("≥ {MIN_SPEED:.0}× {}", report::verdict(speed >= MIN_SPEED)),
        });
    }
    let plant = median((0..runs).map(|_| plant_step_ns(&cfg)).collect());
    let rk4 = median((0..runs).map(|_| bare_rk4_ns(&cfg)).collect());
    rows.push(Row {
        case: "plant step".into(),
        metric: "ns / step (read + write)".into(),
        ours: format!("{plant:.0} ns"),
        reference: format!("{rk4:.0} ns (bare RK4 ×{})", cfg.plant.substeps),
        ratio: report::ratio(plant, rk4),
        target: String::new(),
    });
    rows
}
