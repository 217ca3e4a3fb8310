//! Confirmation before each motion: a line from stdin, read so that Ctrl-C still ends the
//! session (and gives control back) while it waits.

use crate::cmd::input_error;
use std::io::{BufRead, IsTerminal, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

/// Without `--yes` the report asks before each motion: a script's stdin (not a terminal)
/// would never answer, so it is refused before anything connects or moves.
pub(in crate::cmd::report) fn refuse_unattended(yes: bool) -> anyhow::Result<()> {
    if yes || std::io::stdin().is_terminal() {
        return Ok(());
    }
    Err(input_error(
        "--live asks before each motion, and stdin is not a terminal: pass --yes to run \
         every experiment without asking",
    ))
}

/// Prints `what` and asks; true on "y" or "yes". Ends with an error on Ctrl-C or end of
/// input.
pub(super) fn confirm(what: &str, stop: &AtomicBool) -> anyhow::Result<bool> {
    eprint!("{what}\nRun it? [y/N] ");
    std::io::stderr().flush()?;
    let (tx, rx) = mpsc::channel();
    // A blocked read does not see Ctrl-C: it runs on a thread of its own, left behind if
    // the session ends first.
    std::thread::spawn(move || {
        let mut line = String::new();
        let read = std::io::stdin().lock().read_line(&mut line);
        let _ = tx.send(read.map(|n| (n, line)));
    });
    loop {
        if stop.load(Ordering::Relaxed) {
            anyhow::bail!("interrupted at the prompt: nothing moved");
        }
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(Ok((0, _))) => anyhow::bail!("stdin ended at the prompt: nothing moved"),
            Ok(Ok((_, line))) => {
                let answer = line.trim().to_ascii_lowercase();
                return Ok(answer == "y" || answer == "yes");
            }
            Ok(Err(e)) => return Err(anyhow::Error::new(e).context("cannot read the answer")),
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => anyhow::bail!("the prompt ended"),
        }
    }
}
