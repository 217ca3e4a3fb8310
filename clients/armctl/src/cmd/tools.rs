//! `armctl record`, `completions` and `man`.

use crate::cli;
use anyhow::Context;
use armd_client::out;
use clap_mangen::roff::{bold, roman, Roff};
use std::io::Write;

/// A binary installed beside `armctl` (the workspace builds them into one directory).
pub fn sibling(name: &str) -> std::path::PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(|d| d.join(name)))
        .filter(|p| p.exists())
        .unwrap_or_else(|| name.into())
}

/// Runs `arm-logger` with the given arguments and passes its exit status on.
pub fn record(args: &[String]) -> anyhow::Result<()> {
    let logger = sibling("arm-logger");
    let status = std::process::Command::new(&logger)
        .args(args)
        .status()
        .with_context(|| format!("cannot run {}", logger.display()))?;
    if status.success() {
        Ok(())
    } else {
        std::process::exit(status.code().unwrap_or(1))
    }
}

pub fn completions(shell: clap_complete::Shell) -> anyhow::Result<()> {
    // Into memory first: `generate` panics when its writer fails (a closed stdout).
    let mut script = Vec::new();
    clap_complete::generate(shell, &mut cli::command(), "armctl", &mut script);
    out::stdout().write_all(&script)?;
    Ok(())
}

/// The man page: clap_mangen's sections with the examples as an EXAMPLES section of their
/// own (one tagged paragraph each) instead of the help's text in EXTRA.
pub fn man() -> anyhow::Result<()> {
    let mut page = Vec::new();
    clap_mangen::Man::new(cli::command().after_help(None::<&str>)).render(&mut page)?;
    let mut page = String::from_utf8(page)?;
    let mut examples = Roff::new();
    examples.control("SH", ["EXAMPLES"]);
    for (_, example, what) in cli::EXAMPLES {
        examples.control("TP", []);
        examples.text([bold(*example)]);
        examples.text([roman(*what)]);
    }
    let at = page.find("\n.SH VERSION").map_or(page.len(), |i| i + 1);
    page.insert_str(at, &examples.to_roff());
    out::stdout().write_all(page.as_bytes())?;
    Ok(())
}
