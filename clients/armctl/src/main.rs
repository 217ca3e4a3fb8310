//! `armctl`: the command line of armd. `main` only parses and hands off; each subcommand
//! lives in `cmd/`.

mod cli;
mod cmd;
mod plot;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    match cmd::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("armctl: {e:#}");
            ExitCode::from(cmd::exit_code(&e))
        }
    }
}
