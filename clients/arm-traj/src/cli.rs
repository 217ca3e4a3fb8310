//! The command-line interface. Names and flags here are arm-traj's public interface.

use armd_core::model::Kinematics;
use armd_plan::build::{report_path, Source, SourceError};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "arm-traj",
    version,
    about = "Takes control of armd and sends a trajectory ahead into its buffer",
    long_about = "Takes control of armd and sends a trajectory into the daemon's trajectory \
buffer: points stamped with the daemon-clock time they apply at, --lookahead-s ahead of the \
arm, which the control loop interpolates (quintic) and follows on its own. A stall of this \
client shorter than the look-ahead changes nothing; a longer one empties the buffer, and \
armd brings the arm to rest along the path and holds it (reported as an underrun, exit 1). \
The motion starts from the pose the daemon holds, with a smooth lead-in when the trajectory \
starts elsewhere. The whole trajectory is checked before anything moves (reach, soft joint \
limits, speed limits and, for Cartesian paths, the safe volume), with the daemon's own \
check of each point. Control is released at the end or on Ctrl-C (the arm then comes to \
rest along the path and holds), and the tracking metrics are printed.\n\n\
Exit codes: 0 done, 1 runtime failure (daemon gone, faulted, stream broken), 2 refused \
(bad input, trajectory out of bounds, daemon not enabled, control held by another client), \
130 interrupted."
)]
#[command(
    propagate_version = true,
    subcommand_value_name = "KIND",
    subcommand_help_heading = "Kinds"
)]
pub struct Cli {
    /// Service prefix of the daemon ($ARMD_PREFIX sets the default).
    #[arg(long, value_name = "P", global = true, default_value_t = armd_client::default_prefix())]
    pub prefix: String,
    /// The same daemon over the network, through arm-zenoh (docs/remote.md).
    #[cfg(feature = "remote")]
    #[command(flatten)]
    pub remote: armd_remote::RemoteArgs,
    /// Print the final metrics as one JSON object.
    #[arg(long, global = true)]
    pub json: bool,
    /// No progress bar (it is also off when stdout is not a terminal).
    #[arg(long, global = true)]
    pub no_progress: bool,
    /// The daemon's configuration file (limits, rate, lead-in); the shipped defaults when
    /// absent. Use the file armd runs with, so the checks match the daemon's.
    #[arg(long, value_name = "FILE", global = true)]
    pub config: Option<PathBuf>,
    /// Enable the daemon first if it is disabled (otherwise a disabled daemon is refused).
    #[arg(long, global = true)]
    pub enable: bool,
    /// How long to wait for a reply to a command (and for the first state sample), ms.
    #[arg(
        long,
        value_name = "MS",
        global = true,
        default_value_t = 1000,
        value_parser = clap::value_parser!(u64).range(1..)
    )]
    pub timeout_ms: u64,
    /// Points per second sent to the daemon (at most the loop rate); the loop interpolates
    /// between them with the quintic through q, q̇, q̈, exact for the built-in paths to well
    /// under 1e-9 rad at the default.
    #[arg(long, value_name = "HZ", global = true, value_parser = positive, default_value_t = 100.0)]
    pub point_hz: f64,
    /// How far ahead of the arm points are sent, s: the longest this client may be
    /// descheduled without any effect on the motion. At most the daemon's buffer (4096
    /// points) at --point-hz; a trajectory shorter than this is sent whole before it starts.
    #[arg(long, value_name = "S", global = true, value_parser = positive, default_value_t = 2.0)]
    pub lookahead_s: f64,
    #[command(subcommand)]
    pub kind: Kind,
}

#[derive(Debug, Clone, Subcommand)]
pub enum Kind {
    /// A step of --size rad on one joint (--joint) or all of them, as steep as the speed
    /// limits allow (a rest-to-rest quintic peaking at 80 % of limits.qd_max_rad_s), then a
    /// hold; prints step metrics too. For a true step input use `armctl step`.
    #[command(allow_negative_numbers = true)]
    Step {
        /// Joint to step, 1..3 (default: all joints).
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u8).range(1..=3))]
        joint: Option<u8>,
        /// Step size, rad (relative to the held pose).
        #[arg(long, value_name = "RAD", value_parser = finite, default_value_t = 0.5)]
        size: f64,
        /// Time from the step to the end of the run, s.
        #[arg(long, value_name = "S", value_parser = positive, default_value_t = 2.0)]
        duration: f64,
    },
    /// The report's cubic on every joint: +--amplitude rad at 1 s, back at 2 s.
    #[command(allow_negative_numbers = true)]
    Cubic {
        /// Amplitude, rad (relative to the held pose).
        #[arg(long, value_name = "RAD", value_parser = finite, default_value_t = 0.5)]
        amplitude: f64,
    },
    /// The report's circle in the x–z plane (centre 10,0,8 in, radius 4 in, period 10 s).
    Circle(PathArgs),
    /// The report's figure-eight in the x–z plane (centre 10,0,8 in, radius 6 in, period 10 s).
    Infinity(PathArgs),
    /// An excitation for identifying the dynamics (armctl identify), from the held pose.
    ///
    /// A Fourier series per joint (Swevers et al. 1997) from rest at the held pose back to
    /// rest there, its coefficients searched (deterministically for --seed) for the lowest
    /// condition number of the dynamics regressor (columns scaled to unit norm), each
    /// joint's motion as large as the limits allow (soft joint limits less 0.1 rad, half the
    /// speed limits, limits.qdd_max_rad_s2, 80 % of controller.tau_max_nm by the model's
    /// inverse dynamics, the safe volume), times --amplitude. Everything is checked before
    /// control is taken; the condition number is printed on stderr (and in --json). See
    /// docs/identification.md.
    #[command(
        after_help = "Examples:\n  arm-traj excite --amplitude 0.3 --json   # a first, \
        reduced run on a real arm\n  arm-traj excite --seed 2 --period-s 8    # another \
        excitation, for validation"
    )]
    Excite(ExciteArgs),
    /// Waypoints from a CSV file, interpolated smoothly (quintic; at rest at both ends).
    ///
    /// The header is `t,q1,q2,q3` (joint angles, rad) or `t,x,y,z` (tip positions, in);
    /// without a header the rows are joint angles unless --cartesian is given. Times are
    /// seconds from the first row and must increase. Blank lines and lines starting with `#`
    /// are skipped. Cartesian waypoints are interpolated in Cartesian space and followed
    /// through inverse kinematics.
    File {
        /// The CSV file.
        path: PathBuf,
        /// The rows are tip positions x,y,z in inches.
        #[arg(long)]
        cartesian: bool,
    },
}

impl Kind {
    /// What to build, read and validated (and the file parsed) before the daemon is asked
    /// anything.
    pub fn source(&self, kin: Kinematics) -> Result<Source, SourceError> {
        Ok(match self {
            Kind::Step {
                joint,
                size,
                duration,
            } => Source::Step {
                joints: match joint {
                    Some(j) => std::array::from_fn(|i| i + 1 == usize::from(*j)),
                    None => [true; 3],
                },
                size: *size,
                duration: *duration,
            },
            Kind::Cubic { amplitude } => Source::Cubic {
                amplitude: *amplitude,
            },
            Kind::Circle(p) | Kind::Infinity(p) => {
                let infinity = matches!(self, Kind::Infinity(_));
                Source::Path {
                    infinity,
                    path: report_path(infinity, &p.spec(), kin)?,
                }
            }
            Kind::Excite(e) => Source::excite(e.params())?,
            Kind::File { path, cartesian } => Source::file(path, *cartesian)?,
        })
    }
}

pub use armd_client::args::{finite, positive};
pub use armd_plan::args::{ExciteArgs, PathArgs};

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_interface_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn global_flags_go_before_or_after_the_kind() {
        let a = Cli::try_parse_from(["arm-traj", "--json", "circle", "--center", "-2,0,8"]);
        let a = a.unwrap();
        assert!(a.json);
        match a.kind {
            Kind::Circle(p) => assert_eq!(p.center, Some([-2.0, 0.0, 8.0])),
            other => panic!("{other:?}"),
        }
        let b = Cli::try_parse_from([
            "arm-traj", "step", "--joint", "2", "--size", "-0.3", "--json",
        ])
        .unwrap();
        assert!(b.json);
        assert!(matches!(b.kind, Kind::Step { joint: Some(2), size, .. } if size == -0.3));
        assert!(Cli::try_parse_from(["arm-traj", "step", "--joint", "4"]).is_err());
        assert!(Cli::try_parse_from(["arm-traj", "circle", "--radius", "nan"]).is_err());
        assert!(Cli::try_parse_from(["arm-traj", "circle", "--center", "1,2"]).is_err());
    }
}
