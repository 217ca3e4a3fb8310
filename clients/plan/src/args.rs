//! The command-line flags of the plans both `arm-traj` and `armctl sim` build (behind the
//! `clap` feature): one definition of each flag, its range and its default, flattened
//! into both command lines. The help texts are arm-traj's, where each kind is a
//! subcommand of its own; armctl words them for its single `--traj` command.

use crate::build::PathSpec;
use armd_client::args::{positive, triple};
use armd_core::traj::ExciteParams;

/// The report's circle and figure-eight (`arm-traj circle|infinity`, `armctl sim --traj
/// circle|infinity`).
#[derive(Debug, Clone, clap::Args)]
#[command(allow_negative_numbers = true)]
pub struct PathArgs {
    /// Centre, inches (default 10,0,8).
    #[arg(long, value_name = "X,Y,Z", value_parser = triple, allow_hyphen_values = true)]
    pub center: Option<[f64; 3]>,
    /// Radius, inches (default 4 for the circle, 6 for infinity).
    #[arg(long, value_name = "IN", value_parser = positive)]
    pub radius: Option<f64>,
    /// Period of one lap, s.
    #[arg(long, value_name = "S", value_parser = positive, default_value_t = 10.0)]
    pub period: f64,
    /// Laps.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 1,
        value_parser = clap::value_parser!(u32).range(1..=100)
    )]
    pub repetitions: u32,
}

impl PathArgs {
    /// The path these flags ask for, as [`crate::build::report_path`] takes it.
    pub fn spec(&self) -> PathSpec {
        PathSpec {
            center: self.center,
            radius: self.radius,
            period_s: self.period,
            repetitions: f64::from(self.repetitions),
        }
    }
}

/// The excitation's options (`arm-traj excite`, `armctl sim --traj excite`).
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct ExciteArgs {
    /// Seed of the coefficient search (the same seed, the same trajectory).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// Period of the Fourier series, s.
    #[arg(long = "period-s", value_name = "S", value_parser = positive, default_value_t = 10.0)]
    pub period_s: f64,
    /// Harmonics per joint.
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = clap::value_parser!(u32).range(2..=20))]
    pub harmonics: u32,
    /// Periods run.
    #[arg(long, value_name = "N", default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub periods: u32,
    /// Scale of the optimised motion, 0 < A ≤ 1 (1: as large as the limits allow; e.g. 0.3
    /// for a first run on a real arm; above 1 is refused by the limits).
    #[arg(long, value_name = "A", value_parser = positive, default_value_t = 1.0)]
    pub amplitude: f64,
}

impl ExciteArgs {
    /// The excitation these flags ask for.
    pub fn params(&self) -> ExciteParams {
        ExciteParams::new(
            self.seed,
            self.period_s,
            self.harmonics,
            self.periods,
            self.amplitude,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Both {
        #[command(flatten)]
        path: PathArgs,
        #[command(flatten)]
        excite: ExciteArgs,
    }

    #[test]
    fn the_defaults_are_the_report_path_and_the_default_excitation() {
        let b = Both::try_parse_from(["t"]).unwrap();
        let s = b.path.spec();
        assert_eq!((s.center, s.radius), (None, None));
        assert_eq!((s.period_s, s.repetitions), (10.0, 1.0));
        assert_eq!(b.excite.params(), ExciteParams::default());
    }

    #[test]
    fn a_centre_may_be_negative_and_the_ranges_hold() {
        let b = Both::try_parse_from(["t", "--center", "-2,0,8", "--repetitions", "3"]).unwrap();
        assert_eq!(b.path.center, Some([-2.0, 0.0, 8.0]));
        assert_eq!(b.path.spec().repetitions, 3.0);
        for bad in [
            &["t", "--repetitions", "0"][..],
            &["t", "--radius", "-1"],
            &["t", "--harmonics", "1"],
            &["t", "--periods", "101"],
        ] {
            assert!(Both::try_parse_from(bad).is_err(), "{bad:?}");
        }
    }
}
