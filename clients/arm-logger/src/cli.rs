//! The command-line interface. Names and flags here are arm-logger's public interface.

use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "arm-logger",
    version,
    about = "Records armd's state to CSV (MATLAB) and MCAP (Foxglove) and reports every lost \
             sample",
    long_about = "Records armd's state to CSV (MATLAB) and MCAP (Foxglove) and reports every \
                  lost sample.\n\n\
                  Files are DIR/BASE-<segment>-<part>.csv and .mcap. A segment is one run of the \
                  daemon: when armd restarts, the logger reconnects and starts the next segment. \
                  A part is one file of a segment (--rotate-mb, --rotate-s). Gaps in the state's \
                  sequence numbers are reported on stderr as they happen and counted in the \
                  summary printed at the end (SIGINT, SIGTERM or --duration).",
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub record: RecordArgs,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Read a log back (MCAP in any encoding and compression, or CSV; a finished file or
    /// the partial file of a killed logger) and print what it holds as one JSON object.
    Inspect(InspectArgs),
}

#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// The MCAP or CSV file.
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// Print every message's JSON, one per line, instead of the summary object.
    #[arg(long)]
    pub messages: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    Csv,
    Mcap,
    Both,
}

/// MCAP message encodings (see `format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EncodingArg {
    /// One JSON object a sample (jsonschema), about 700 bytes.
    Json,
    /// ROS 2's CDR (ros2msg `armd_msgs/msg/State`), 280 bytes.
    Cdr,
}

/// MCAP chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CompressionArg {
    None,
    Zstd,
    Lz4,
}

impl Format {
    pub fn csv(self) -> bool {
        matches!(self, Format::Csv | Format::Both)
    }

    pub fn mcap(self) -> bool {
        matches!(self, Format::Mcap | Format::Both)
    }
}

#[derive(Debug, Clone, clap::Args)]
pub struct RecordArgs {
    /// Service prefix of the daemon ($ARMD_PREFIX sets the default).
    #[arg(long, value_name = "P", default_value_t = armd_client::default_prefix())]
    pub prefix: String,
    /// The same daemon over the network, through arm-zenoh (docs/remote.md).
    #[cfg(feature = "remote")]
    #[command(flatten)]
    pub remote: armd_remote::RemoteArgs,
    /// Directory for the files (created if missing).
    #[arg(long, value_name = "DIR", required = true)]
    pub out: Option<PathBuf>,
    /// File formats to write.
    #[arg(long, value_enum, default_value_t = Format::Both)]
    pub format: Format,
    /// Message encoding of the MCAP file.
    #[arg(long, value_enum, default_value_t = EncodingArg::Json)]
    pub encoding: EncodingArg,
    /// Compression of the MCAP file's chunks.
    #[arg(long, value_enum, default_value_t = CompressionArg::Zstd)]
    pub compression: CompressionArg,
    /// Keep the directory's closed parts plus the open one within this many MB (10^6
    /// bytes), deleting the oldest closed parts this logger (or an earlier one) wrote.
    /// Without --rotate-mb, parts are cut at a twentieth of it.
    #[arg(long, value_name = "N", value_parser = positive)]
    pub max_total_mb: Option<f64>,
    /// Delete closed parts older than this many seconds (by the time they were closed).
    #[arg(long, value_name = "S", value_parser = positive)]
    pub keep_s: Option<f64>,
    /// Record at most this many samples a second (one per 1/HZ s of the daemon's clock),
    /// for long-term logs. Samples left out on purpose are not gaps: gaps are still found
    /// and reported exactly from every sample received.
    #[arg(long, value_name = "HZ", value_parser = positive)]
    pub rate_hz: Option<f64>,
    /// Start a new part when a file reaches this size, MB (10^6 bytes).
    #[arg(long, value_name = "N", value_parser = positive)]
    pub rotate_mb: Option<f64>,
    /// Start a new part after this many seconds of samples.
    #[arg(long, value_name = "S", value_parser = positive)]
    pub rotate_s: Option<f64>,
    /// Stop after this many seconds of recording (counted from the first connection).
    #[arg(long, value_name = "S", value_parser = positive)]
    pub duration: Option<f64>,
    /// Samples the subscriber holds unread (clamped to what the daemon offers: armd's
    /// maximum is 256, a quarter of a second at 1 kHz).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 256,
        value_parser = clap::value_parser!(u64).range(1..)
    )]
    pub buffer: u64,
    /// Base name of the files [default: arm-<UTC start time>, e.g. arm-20250101T120000Z].
    #[arg(long, value_name = "BASE", value_parser = base_name)]
    pub name: Option<String>,
    /// When no daemon runs yet, wait for one instead of failing.
    #[arg(long)]
    pub wait: bool,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// How often the subscriber is drained, ms. The buffer must hold one period's worth
    /// (buffer ≥ poll × rate), or samples are lost (and reported).
    #[arg(
        long,
        value_name = "MS",
        default_value_t = 10,
        value_parser = clap::value_parser!(u64).range(1..=1000)
    )]
    pub poll_ms: u64,
    /// How often the MCAP file's open chunk is closed and written, ms: what a killed logger
    /// may lose of the MCAP file (the CSV file is written at every poll).
    #[arg(
        long,
        value_name = "MS",
        default_value_t = 100,
        value_parser = clap::value_parser!(u64).range(1..=60_000)
    )]
    pub mcap_chunk_ms: u64,
}

use armd_client::args::positive;

fn base_name(s: &str) -> Result<String, String> {
    if s.is_empty() {
        return Err("must not be empty".to_string());
    }
    if s.contains(['/', '\0']) || s == "." || s == ".." {
        return Err("must be a file name, not a path (use --out for the directory)".to_string());
    }
    Ok(s.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_interface_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn recording_needs_out_but_inspect_does_not() {
        assert!(Cli::try_parse_from(["arm-logger"]).is_err());
        let cli = Cli::try_parse_from(["arm-logger", "--out", "d", "--format", "csv"]).unwrap();
        assert!(cli.command.is_none());
        assert_eq!(cli.record.format, Format::Csv);
        assert_eq!(cli.record.buffer, 256);
        let cli = Cli::try_parse_from(["arm-logger", "inspect", "f.mcap"]).unwrap();
        assert!(matches!(cli.command, Some(Command::Inspect(_))));
    }

    #[cfg(feature = "remote")]
    #[test]
    fn remote_options_parse_and_need_remote() {
        let cli = Cli::try_parse_from([
            "arm-logger",
            "--out",
            "d",
            "--remote",
            "tcp/127.0.0.1:7447",
            "--robot",
            "arm1",
        ])
        .unwrap();
        assert_eq!(
            cli.record.remote.remote.as_deref(),
            Some("tcp/127.0.0.1:7447")
        );
        assert_eq!(cli.record.remote.robot.as_deref(), Some("arm1"));
        assert!(Cli::try_parse_from(["arm-logger", "--out", "d", "--robot", "arm1"]).is_err());
        // Global: after `inspect` too, so that `run` can refuse it by name.
        let cli =
            Cli::try_parse_from(["arm-logger", "inspect", "f", "--remote", "tcp/x:1"]).unwrap();
        assert!(cli.record.remote.remote.is_some());
    }

    #[test]
    fn bad_values_are_refused() {
        for args in [
            &["arm-logger", "--out", "d", "--rotate-mb", "0"][..],
            &["arm-logger", "--out", "d", "--rotate-s", "-1"],
            &["arm-logger", "--out", "d", "--duration", "nan"],
            &["arm-logger", "--out", "d", "--buffer", "0"],
            &["arm-logger", "--out", "d", "--name", "a/b"],
            &["arm-logger", "--out", "d", "--poll-ms", "0"],
            &["arm-logger", "--out", "d", "--max-total-mb", "0"],
            &["arm-logger", "--out", "d", "--keep-s", "inf"],
            &["arm-logger", "--out", "d", "--rate-hz", "-5"],
            &["arm-logger", "--out", "d", "--compression", "gzip"],
            &["arm-logger", "--out", "d", "--encoding", "protobuf"],
        ] {
            assert!(Cli::try_parse_from(args).is_err(), "{args:?}");
        }
    }
}
