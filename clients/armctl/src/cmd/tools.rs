//! `armctl record`, `completions` and `man`.

use crate::cli::Cli;
use anyhow::Context;
use clap::CommandFactory;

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
    clap_complete::generate(shell, &mut Cli::command(), "armctl", &mut std::io::stdout());
    Ok(())
}

pub fn man() -> anyhow::Result<()> {
    clap_mangen::Man::new(Cli::command()).render(&mut std::io::stdout())?;
    Ok(())
}
