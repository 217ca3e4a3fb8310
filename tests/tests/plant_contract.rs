//! The `Plant` contract, checked once against every plant: the simulated one (in process)
//! and the serial link (the daemon's `SerialPlant` to arm-vdev behind a real pty).
//!
//! What the loop relies on, and what is checked here against the closed form of the base
//! joint (yaw: no gravity, decoupled from the planar links; J1·θ̈ = τ − b1·θ̇):
//! - `write(τ, true)` applies τ for the coming period and holds it: from rest, a constant
//!   τ turns the base as θ(t) = θ0 + (τ/b)(t − (J/b)(1 − e^(−bt/J)));
//! - `write(τ, false)` applies zero torque whatever τ says: the base coasts,
//!   θ̇(t) = θ̇e·e^(−bt/J);
//! - `read` gives the newest measurement and the time since the previous one
//!   (`periods`: the plant's own clock, or `None` on the loop's grid), never a wrong one.

use armd::plant::SerialPlant;
use armd_config::Config;
use armd_core::model::ArmModel;
use armd_core::plant::{Plant, SimPlant};
use armd_core::Joints;
use armd_tests::vdev::Vdev;
use std::time::{Duration, Instant};

/// Torque on the base, N·m: 250 DAC counts exactly (0.0002 N·m each), far from saturation.
const TAU: f64 = 0.05;
/// Periods with torque, then coasting.
const DRIVEN: u32 = 300;
const COASTING: u32 = 300;

/// The base joint's angle from rest under TAU for `t` s, then coasting for `c` s.
fn closed_form(cfg: &Config, q0: f64, t: f64, c: f64) -> f64 {
    let (j, b) = (cfg.model.j1_kg_m2, cfg.model.viscous_friction[0]);
    let k = b / j;
    let driven = q0 + TAU / b * (t - (1.0 - (-k * t).exp()) / k);
    let speed = TAU / b * (1.0 - (-k * t).exp());
    driven + speed / k * (1.0 - (-k * c).exp())
}

/// One control period as the loop runs it: write, wait for the period's end (on an
/// absolute grid, as the daemon's ticker does), read. Returns the reading and its interval
/// in periods: 0 when nothing new came (a late answer on a loaded machine; the device
/// holds the torque meanwhile, and the next reading carries the time that passed).
fn period(p: &mut impl Plant, tau: &Joints, enable: bool, grid: &mut Instant) -> (Joints, f64) {
    p.write(tau, enable).expect("write");
    *grid += Duration::from_millis(1);
    if let Some(wait) = grid.checked_duration_since(Instant::now()) {
        std::thread::sleep(wait);
    }
    let r = p.read().expect("read");
    let periods = r.periods.unwrap_or(1.0);
    assert!(periods >= 0.0 && periods.is_finite(), "{r:?}");
    (r.q, periods)
}

/// Drives the base from rest, lets it coast, and holds each measurement to the closed
/// form at the plant's own time; `tol` in rad (the encoder's resolution on the link).
fn check(p: &mut impl Plant, cfg: &Config, q0: Joints, tol: f64) {
    let dt = cfg.period_s();
    let drive = Joints::new(TAU, 0.0, 0.0);
    let mut t = 0.0;
    let mut worst: f64 = 0.0;
    let mut grid = Instant::now();
    for _ in 0..DRIVEN {
        let (q, periods) = period(p, &drive, true, &mut grid);
        t += periods * dt;
        worst = worst.max((q[0] - closed_form(cfg, q0[0], t, 0.0)).abs());
    }
    let driven_s = t;
    // ENABLE clear with a torque argument: the plant must apply none.
    let mut c = 0.0;
    for _ in 0..COASTING {
        let (q, periods) = period(p, &(drive * 20.0), false, &mut grid);
        c += periods * dt;
        worst = worst.max((q[0] - closed_form(cfg, q0[0], driven_s, c)).abs());
    }
    let moved = closed_form(cfg, q0[0], driven_s, c) - q0[0];
    eprintln!(
        "base moved {moved:.6} rad over {:.3} s; worst error {worst:e} rad",
        t + c
    );
    assert!(moved > 0.1, "the test must move the base: {moved}");
    assert!(worst <= tol, "worst error {worst:e} rad > {tol:e}");
}

#[test]
fn the_simulated_plant_keeps_the_contract() {
    let cfg = Config::default();
    let q0 = Joints::from(cfg.plant.initial_q_rad);
    let model = ArmModel::from_config(&cfg.model);
    let mut p = SimPlant::new(model, &cfg.plant, cfg.period_s(), q0);
    // RK4 at 2 substeps against the exact solution.
    check(&mut p, &cfg, q0, 1e-9);
}

#[test]
fn the_serial_plant_keeps_the_contract_through_arm_vdev() {
    // A patient device and link: this is about the contract, not the watchdogs (a
    // loaded machine stalls either side for tens of ms).
    let mut vdev = Vdev::start(&["--watchdog-ms", "1000"]);
    let mut cfg = Config::default();
    cfg.serial.port = vdev.path.clone();
    cfg.serial.link_timeout_periods = 10_000;
    cfg.serial.device_watchdog_max_ms = 1000;
    let mut p = SerialPlant::open(&cfg.serial, cfg.period_s()).expect("open the link");
    let q0 = p.q();
    // Two encoder counts (2^20 per turn): the device rounds the angle to the nearest count.
    let count = std::f64::consts::TAU / f64::from(cfg.serial.encoder_counts_per_rev[0]);
    check(&mut p, &cfg, q0, 2.0 * count);
    drop(p);
    let stats = vdev.stop();
    assert_eq!(stats["watchdog_trips"].as_u64(), Some(0), "{stats}");
}
