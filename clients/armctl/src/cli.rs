//! The command-line interface. Names and flags here are armctl's public interface.

use crate::args;
use armd_config::ControllerKind;
use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "armctl",
    version,
    about = "Command line of armd, the robot-arm control daemon"
)]
#[command(propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Inverse kinematics: joint angles (rad) for a tip position (inches).
    #[command(allow_negative_numbers = true)]
    Ik {
        #[arg(value_parser = args::finite, allow_hyphen_values = true)]
        x: f64,
        #[arg(value_parser = args::finite, allow_hyphen_values = true)]
        y: f64,
        #[arg(value_parser = args::finite, allow_hyphen_values = true)]
        z: f64,
        /// Print {"q":[θ1,θ2,θ3]}.
        #[arg(long)]
        json: bool,
    },
    /// Forward kinematics: tip position (inches) for joint angles (rad).
    #[command(allow_negative_numbers = true)]
    Fk {
        #[arg(value_parser = args::finite, allow_hyphen_values = true)]
        q1: f64,
        #[arg(value_parser = args::finite, allow_hyphen_values = true)]
        q2: f64,
        #[arg(value_parser = args::finite, allow_hyphen_values = true)]
        q3: f64,
        /// Print {"x":..,"y":..,"z":..}.
        #[arg(long)]
        json: bool,
    },
    /// Offline simulation: the daemon's control code against the simulated arm, in
    /// lockstep and faster than real time.
    Sim(Box<SimArgs>),
}

/// Trajectory kinds of `armctl sim`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TrajKind {
    /// Hold the initial pose.
    Hold,
    /// Step every joint by --step rad at t = 0.
    Step,
    /// The report's cubic: +--step rad at 1 s, back at 2 s.
    Cubic,
    /// The report's circle in the x–z plane.
    Circle,
    /// The report's figure-eight in the x–z plane.
    Infinity,
}

#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct SimArgs {
    /// Configuration file (TOML); the shipped defaults when absent.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Control law.
    #[arg(long, value_name = "NAME", value_parser = parse_controller)]
    pub controller: ControllerKind,
    /// Proportional gain: one value for all joints or three separated by commas
    /// (ctc: outer-loop gain in 1/s²).
    #[arg(long, value_name = "K", value_parser = args::gains)]
    pub kp: Option<[f64; 3]>,
    /// Derivative gain (ctc: outer-loop gain in 1/s).
    #[arg(long, value_name = "K", value_parser = args::gains)]
    pub kd: Option<[f64; 3]>,
    /// Integral gain (not used by ctc).
    #[arg(long, value_name = "K", value_parser = args::gains)]
    pub ki: Option<[f64; 3]>,
    /// Trajectory.
    #[arg(long, value_enum)]
    pub traj: TrajKind,
    /// Step size (step) or amplitude (cubic), rad.
    #[arg(long, value_name = "RAD", value_parser = args::finite, default_value_t = 0.5)]
    pub step: f64,
    /// Initial joint angles, rad (default: the trajectory's start pose, or the config's
    /// plant.initial_q_rad for hold, step and cubic). The arm starts at rest.
    #[arg(long, value_name = "A,B,C", value_parser = args::triple)]
    pub q0: Option<[f64; 3]>,
    /// Centre of circle or infinity, inches.
    #[arg(long, value_name = "X,Y,Z", value_parser = args::triple)]
    pub center: Option<[f64; 3]>,
    /// Radius of circle or infinity, inches (default 4 for the circle, 6 for infinity).
    #[arg(long, value_name = "IN", value_parser = args::positive)]
    pub radius: Option<f64>,
    /// Period of circle or infinity, s.
    #[arg(long, value_name = "S", value_parser = args::positive, default_value_t = 10.0)]
    pub period: f64,
    /// Simulated time, s (default: the trajectory's length plus 1 s; 2 s for a step).
    #[arg(long, value_name = "S", value_parser = args::positive)]
    pub duration: Option<f64>,
    /// Control rate, Hz (overrides loop.rate_hz).
    #[arg(long, value_name = "HZ")]
    pub rate: Option<u32>,
    /// Write one CSV row per control period.
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// Print step metrics (step) or tracking metrics (other trajectories).
    #[arg(long)]
    pub metrics: bool,
    /// Print metrics as JSON.
    #[arg(long)]
    pub json: bool,
    /// Plot the step response or the x–z path.
    #[arg(long, value_name = "FILE.png|svg")]
    pub plot: Option<PathBuf>,
}

fn parse_controller(s: &str) -> Result<ControllerKind, String> {
    s.parse()
}
