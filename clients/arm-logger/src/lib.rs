//! arm-logger records armd's state to CSV and MCAP (see README.md). The binary is
//! [`run`]; the recording loop is `record`, the files `output` (`csv`, `mcap_out`,
//! `retention`), the message encodings `format`, the end report `summary`, the read-back
//! `inspect`. [`read`] is for other programs (`armctl plot`): every format the logger
//! writes, back as samples.
//!
//! Exit codes: 0 after a recording ended by SIGINT/SIGTERM or `--duration`; 1 when no
//! daemon runs (without `--wait`) or on any failure; 2 for bad arguments.
//!
//! With `--remote ENDPOINT [--robot NAME] [--zenoh-config FILE]` (feature `remote`, on by
//! default) the daemon is the one arm-zenoh serves there, recorded the same way.

mod cli;
mod csv;
mod disk_full;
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
use std::process::ExitCode;

/// Whether `--remote` was given (refused where it would be silently ignored).
fn remote_given(cli: &cli::Cli) -> bool {
    #[cfg(feature = "remote")]
    if cli.record.remote.remote.is_some() {
        return true;
    }
    let _ = cli;
    false
}

/// The `arm-logger` program.
pub fn run() -> ExitCode {
    let cli = cli::Cli::parse();
    let result = match &cli.command {
        Some(cli::Command::Inspect(_)) if remote_given(&cli) => Err(record::BadArguments(
            "--remote does not apply to `arm-logger inspect`, which reads a file and does not \
             talk to a running daemon"
                .to_string(),
        )
        .into()),
        Some(cli::Command::Inspect(args)) => inspect::run(args),
        None => record::run(&cli.record),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of stdout went away: a quiet, successful end (see `armd_client::out`).
        Err(e) if armd_client::out::closed(&e) => ExitCode::SUCCESS,
        Err(e) if e.is::<record::BadArguments>() => {
            eprintln!("arm-logger: {e}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("arm-logger: {e:#}");
            ExitCode::FAILURE
        }
    }
}
