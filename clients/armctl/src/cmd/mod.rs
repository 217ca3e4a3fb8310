//! Subcommands and the exit-code policy: 0 success, 2 for input that cannot be acted on
//! (bad values, unreachable targets, invalid configuration), 1 for anything else.

mod demo;
mod identify;
mod kin;
mod live;
mod plot_csv;
mod sim;
mod sim_output;
mod step;
mod timing;
mod tools;
mod watch;

use crate::cli::{Cli, Command};
use armd_ipc_types::CommandCode;

pub use armd_client::exit::exit_code;

/// Wraps an error as bad input (exit 2), as this program's error type.
pub fn input_error(e: impl std::fmt::Display) -> anyhow::Error {
    armd_client::exit::input_error(e).into()
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    #[cfg(feature = "remote")]
    remote_options(&cli)?;
    match cli.command {
        Command::Ik { x, y, z, json } => kin::ik([x, y, z], json),
        Command::Fk { q1, q2, q3, json } => kin::fk([q1, q2, q3], json),
        Command::Sim(args) => sim::run(&args),
        Command::Status { daemon, json } => live::status(&daemon, json),
        Command::Enable { daemon } => live::simple(&daemon, CommandCode::Enable),
        Command::Disable { daemon } => live::simple(&daemon, CommandCode::Disable),
        Command::Estop { daemon } => live::simple(&daemon, CommandCode::EStop),
        Command::Reset { daemon } => live::simple(&daemon, CommandCode::Reset),
        Command::Hold { daemon } => live::simple(&daemon, CommandCode::Hold),
        Command::Move(args) => live::move_to(&args),
        Command::Controller { daemon, name } => live::controller(&daemon, name),
        Command::Gains(args) => live::gains(&args),
        Command::Watch(args) => watch::run(&args),
        Command::Step(args) => step::run(&args),
        Command::Plot(args) => plot_csv::run(&args),
        Command::Record { args } => tools::record(&args),
        Command::Completions { shell } => tools::completions(shell),
        Command::Man => tools::man(),
        Command::Demo(args) => demo::run(&args),
        Command::Identify(args) => identify::run(&args),
    }
}

/// Keeps `--remote` for the subcommands that talk to a running daemon, and refuses it,
/// by name, where it would be silently ignored.
#[cfg(feature = "remote")]
fn remote_options(cli: &Cli) -> anyhow::Result<()> {
    if cli.remote.remote.is_some() {
        let offline = match &cli.command {
            Command::Ik { .. } => Some("ik"),
            Command::Fk { .. } => Some("fk"),
            Command::Sim(_) => Some("sim"),
            Command::Plot(_) => Some("plot"),
            Command::Record { .. } => Some("record"),
            Command::Completions { .. } => Some("completions"),
            Command::Man => Some("man"),
            Command::Demo(_) => Some("demo"),
            Command::Identify(_) => Some("identify"),
            _ => None,
        };
        if let Some(name) = offline {
            return Err(input_error(format!(
                "--remote does not apply to `armctl {name}`, which does not talk to a running \
                 daemon"
            )));
        }
    }
    let _ = live::REMOTE.set(cli.remote.clone());
    Ok(())
}
