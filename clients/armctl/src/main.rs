//! `armctl`: the command line of armd. `main` only parses and hands off; each subcommand
//! lives in `cmd/`.

mod cli;
mod cmd;
mod plot;

use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = cli::parse();
    match cmd::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of stdout went away (`armctl … | head`): a quiet, successful end, after
        // everything on the way out was dropped or released (see `armd_client::out`).
        Err(e) if armd_client::out::closed(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("armctl: {}", armd_client::exit::describe(&e));
            ExitCode::from(cmd::exit_code(&e))
        }
    }
}
