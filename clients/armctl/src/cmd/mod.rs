//! Subcommands and the exit-code policy: 0 success, 2 for input that cannot be acted on
//! (bad values, unreachable targets, invalid configuration), 1 for anything else.

mod demo;
mod kin;
mod live;
mod plot_csv;
mod sim;
mod sim_output;
mod step;
mod tools;
mod watch;

use crate::cli::{Cli, Command};
use armd_ipc_types::CommandCode;

/// An error caused by the user's input; exits with code 2.
#[derive(Debug)]
pub struct InputError(pub String);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}

/// Wraps an error as bad input.
pub fn input_error(e: impl std::fmt::Display) -> anyhow::Error {
    InputError(e.to_string()).into()
}

pub fn exit_code(e: &anyhow::Error) -> u8 {
    if e.downcast_ref::<InputError>().is_some() {
        2
    } else {
        1
    }
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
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
    }
}
