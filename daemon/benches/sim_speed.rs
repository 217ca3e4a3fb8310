//! Offline simulator speed: simulated seconds per wall second for the report's 10 s circle
//! with each controller, beside the floor of a bare plant integration (no control, no
//! trajectory). Prints a table; timings are medians of several runs in one process, so the
//! ratios between rows hold on a noisy machine. Run: `cargo bench -p armd --bench sim_speed`.

use armd::model::{ArmModel, Kinematics};
use armd::plant::{Plant, SimPlant};
use armd::sim::Simulation;
use armd::traj::CartesianPath;
use armd::Joints;
use armd_config::{Config, ControllerKind};
use std::hint::black_box;
use std::time::Instant;

const RUNS: usize = 7;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Wall seconds to simulate the circle once with `kind`.
fn circle_once(cfg: &Config, kind: ControllerKind) -> (f64, u64) {
    let path = CartesianPath::report_circle(Kinematics::default());
    let q0 = armd::traj::Trajectory::sample(&path, 0.0).unwrap().q;
    let periods = (armd::traj::Trajectory::duration(&path) / cfg.period_s()).round() as u64;
    let mut sim = Simulation::new(cfg, kind, path, q0);
    let start = Instant::now();
    for _ in 0..periods {
        black_box(sim.step().unwrap());
    }
    (start.elapsed().as_secs_f64(), periods)
}

fn bare_plant_once(cfg: &Config, periods: u64) -> f64 {
    let mut plant = SimPlant::new(
        ArmModel::default(),
        &cfg.plant,
        cfg.period_s(),
        Joints::new(0.0, 1.0, 0.2),
    );
    let start = Instant::now();
    for _ in 0..periods {
        plant
            .write(black_box(&Joints::new(0.0, 0.1, -0.1)))
            .unwrap();
    }
    start.elapsed().as_secs_f64()
}

fn main() {
    let cfg = Config::default();
    println!("offline simulator, report circle (11 s with ramps), 1 kHz, {} RK4 substeps, median of {RUNS}", cfg.plant.substeps);
    println!(
        "{:<10} {:>14} {:>16} {:>14}",
        "controller", "ns / period", "sim s / wall s", "× bare plant"
    );
    let periods = circle_once(&cfg, ControllerKind::Off).1;
    let floor = median((0..RUNS).map(|_| bare_plant_once(&cfg, periods)).collect());
    let floor_ns = floor * 1e9 / periods as f64;
    println!(
        "{:<10} {:>14.0} {:>16.0} {:>14.2}",
        "bare plant",
        floor_ns,
        periods as f64 * cfg.period_s() / floor,
        1.0
    );
    for kind in ControllerKind::ALL {
        let wall = median((0..RUNS).map(|_| circle_once(&cfg, kind).0).collect());
        let ns = wall * 1e9 / periods as f64;
        let speed = periods as f64 * cfg.period_s() / wall;
        println!(
            "{:<10} {:>14.0} {:>16.0} {:>14.2}",
            kind.name(),
            ns,
            speed,
            ns / floor_ns
        );
    }
    println!("target: >= 2000 sim s / wall s on one core");
}
