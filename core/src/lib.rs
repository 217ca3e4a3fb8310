//! `armd-core`: the math of a CRS-style arm (base yaw θ1, planar links θ2, θ3) that armd
//! runs, with no I/O: no shared memory, serial port, signals or scheduling. The daemon
//! (`armd`) is the process around it; clients use it for kinematics, trajectories,
//! offline simulation and identification.
//!
//! The layers, bottom up:
//! - [`model`]: kinematics (inches) and dynamics (SI) in the report's motor angles. Pure.
//! - [`control`]: velocity filter, controllers, saturation, and [`control::ControlCore`],
//!   the per-cycle read → estimate → control step.
//! - [`traj`]: trajectories that yield desired q, q̇, q̈ at any time.
//! - [`supervisor`]: modes, limits, setpoint and trajectory checks, events.
//! - [`cycle`]: the control cycle itself ([`cycle::ControlLoop`]) over a [`cycle::Bus`] of
//!   ports and a [`cycle::Host`]; the daemon runs it over iceoryx2, tests and tools in memory.
//! - [`plant`]: what the loop drives; [`plant::SimPlant`] integrates the arm as it really
//!   is (`[plant.truth]`, else the model).
//! - [`sim`]: the offline simulator: the cycle against the simulated plant, in lockstep.
//! - [`metrics`], [`timing`]: step-response and tracking metrics, latency histograms.
//! - [`ident`]: identification of the model's parameters from logged motion.
//!
//! Conventions follow `DESIGN.md`: θ2 from vertical-up, θ3 from horizontal positive
//! downward, hanging at rest is (θ2, θ3) = (π, π/2); Cartesian positions are inches with the
//! origin at the shoulder axis and z up.

#![deny(missing_docs)]

pub mod control;
pub mod cycle;
pub mod ident;
pub mod metrics;
pub mod model;
pub mod plant;
pub mod sim;
pub mod supervisor;
pub mod timing;
pub mod traj;

/// Joint-space vector: one value per joint, θ1..θ3.
pub type Joints = nalgebra::Vector3<f64>;
/// Cartesian vector in inches: x, y, z.
pub type Cartesian = nalgebra::Vector3<f64>;

#[cfg(test)]
mod tests {
    /// What core/README.md promises: no daemon and no iceoryx2 among the dependencies
    /// (armd-ipc-types only without its default `iceoryx2` feature).
    #[test]
    fn the_core_depends_on_neither_the_daemon_nor_iceoryx2() {
        let manifest = include_str!("../Cargo.toml");
        let deps = manifest
            .split("[dependencies]")
            .nth(1)
            .and_then(|rest| rest.split("\n[").next())
            .expect("a [dependencies] table");
        let names: Vec<&str> = deps
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
            .filter_map(|l| l.split(['=', '.', ' ']).next())
            .collect();
        for banned in ["armd", "iceoryx2"] {
            assert!(!names.contains(&banned), "{banned} in {names:?}");
        }
        let ipc = deps
            .lines()
            .find(|l| l.starts_with("armd-ipc-types"))
            .expect("armd-ipc-types");
        assert!(ipc.contains("default-features = false"), "{ipc}");
    }
}
