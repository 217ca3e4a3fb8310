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
