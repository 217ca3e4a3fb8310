//! `arm-logger`: records armd's state to CSV and MCAP. `main` only parses and hands off:
//! the recording loop is `record`, the files `output` (`csv`, `mcap_out`), the end report
//! `summary`, the MCAP read-back `inspect`.
//!
//! Exit codes: 0 after a recording ended by SIGINT/SIGTERM or `--duration`; 1 when no
//! daemon runs (without `--wait`) or on any failure; 2 for bad arguments.

mod cli;
mod csv;
mod inspect;
mod mcap_out;
mod output;
mod record;
mod spread;
mod summary;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    let result = match &cli.command {
        Some(cli::Command::Inspect(args)) => inspect::run(args),
        None => record::run(&cli.record),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("arm-logger: {e:#}");
            ExitCode::FAILURE
        }
    }
}
