//! `arm-logger`: records armd's state to CSV and MCAP. The program is the library's
//! `run`; `armctl plot` reads the files through the library's `read`. Here, at the edge,
//! an error becomes the exit code and one line on stderr: what failed, then why (its
//! sources), as anyhow prints a chain.

use std::process::ExitCode;

fn main() -> ExitCode {
    let Err(e) = arm_logger::run() else {
        return ExitCode::SUCCESS;
    };
    let code = e.exit_code();
    let e = anyhow::Error::new(e);
    // The reader of stdout went away: a quiet, successful end (see `armd_client::out`).
    if armd_client::out::closed(&e) {
        return ExitCode::SUCCESS;
    }
    if code == 2 {
        // Bad arguments say all in one sentence, as clap's own refusals do.
        eprintln!("arm-logger: {e}");
    } else {
        eprintln!("arm-logger: {}", armd_client::exit::describe(&e));
    }
    ExitCode::from(code)
}
