//! arm-logger records armd's state to CSV and MCAP (see README.md). The program is
//! [`run`] (the binary adds the exit code and the message, see [`Error`]); the recording
//! loop is `record`, the files `output` (`csv`, `mcap_out`, `retention`, `disk_full`), the
//! message encodings `format` (every format's fields from one table, `format::fields`),
//! the end report `summary`, the read-back `inspect`. [`read`] is for other programs
//! (`armctl plot`): every format the logger writes, back as samples.
//!
//! Exit codes: 0 after a recording ended by SIGINT/SIGTERM or `--duration`; 1 when no
//! daemon runs (without `--wait`) or on any failure; 2 for bad arguments
//! ([`Error::exit_code`]).
//!
//! With `--remote ENDPOINT [--robot NAME] [--zenoh-config FILE]` (feature `remote`, on by
//! default) the daemon is the one arm-zenoh serves there, recorded the same way.

#![deny(missing_docs)]

mod cli;
mod csv;
mod disk_full;
mod error;
mod format;
mod inspect;
mod mcap_out;
mod output;
pub mod read;
mod record;
mod retention;
mod spread;
mod summary;

use clap::Parser;
pub use error::Error;

/// Whether `--remote` was given (refused where it would be silently ignored).
fn remote_given(cli: &cli::Cli) -> bool {
    #[cfg(feature = "remote")]
    if cli.record.remote.remote.is_some() {
        return true;
    }
    let _ = cli;
    false
}

/// The `arm-logger` program: parses the command line, then records or inspects. Ok
/// after a recording ended by a signal or `--duration`, or an inspection printed; an
/// error whose standard output was closed by its reader is a quiet end
/// (`armd_client::out::closed`).
pub fn run() -> Result<(), Error> {
    let cli = cli::Cli::parse();
    match &cli.command {
        Some(cli::Command::Inspect(_)) if remote_given(&cli) => Err(Error::BadArguments(
            "--remote does not apply to `arm-logger inspect`, which reads a file and does not \
             talk to a running daemon"
                .to_string(),
        )),
        Some(cli::Command::Inspect(args)) => inspect::run(args),
        None => record::run(&cli.record),
    }
}
