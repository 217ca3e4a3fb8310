//! `armd`: the control daemon of a CRS-style arm (base yaw θ1, planar links θ2, θ3), and
//! the math it runs on.
//!
//! The layers, bottom up:
//! - [`model`]: kinematics (inches) and dynamics (SI) in the report's motor angles. Pure.
//! - [`control`]: velocity filter, controllers behind one [`control::Controller`] trait,
//!   saturation, and [`control::ControlCore`], the per-cycle read → estimate → control step.
//! - [`traj`]: trajectories that yield desired q, q̇, q̈ at any time.
//! - [`plant`]: what the loop drives; [`plant::SimPlant`] integrates the arm as it really is (`[plant.truth]`, else the model).
//! - [`sim`]: the offline lockstep simulator, which runs the same `ControlCore` as the daemon.
//! - [`metrics`]: step-response and tracking metrics.
//! - [`ident`]: identification of the model's parameters from logged motion.
//!
//! Conventions follow `DESIGN.md`: θ2 from vertical-up, θ3 from horizontal positive
//! downward, hanging at rest is (θ2, θ3) = (π, π/2); Cartesian positions are inches with the
//! origin at the shoulder axis and z up.

pub mod app;
pub mod control;
pub mod ident;
pub mod metrics;
pub mod model;
pub mod plant;
pub mod rt;
pub mod runloop;
pub mod services;
pub mod sim;
pub mod supervisor;
pub mod timing;
pub mod traj;

/// Joint-space vector: one value per joint, θ1..θ3.
pub type Joints = nalgebra::Vector3<f64>;
/// Cartesian vector in inches: x, y, z.
pub type Cartesian = nalgebra::Vector3<f64>;
