//! Subcommands and the exit-code policy: 0 success, 2 for input that cannot be acted on
//! (bad values, unreachable targets, invalid configuration), 1 for anything else.

mod demo;
mod identify;
mod jog;
mod kin;
mod linear;
mod live;
mod plot_csv;
mod report;
mod sim;
mod sim_output;
mod status;
mod step;
mod timing;
mod tools;
mod watch;

use crate::cli::{Cli, Command, DaemonArgs};
use armd_ipc_types::CommandCode;

pub use armd_client::exit::exit_code;

/// Wraps an error as bad input (exit 2), as this program's error type.
pub fn input_error(e: impl std::fmt::Display) -> anyhow::Error {
    armd_client::exit::input_error(e).into()
}

pub fn run(mut cli: Cli) -> anyhow::Result<()> {
    #[cfg(feature = "remote")]
    remote_options(&cli)?;
    daemon_options(&mut cli)?;
    match cli.command {
        Command::Ik { x, y, z, json } => kin::ik([x, y, z], json),
        Command::Fk { q1, q2, q3, json } => kin::fk([q1, q2, q3], json),
        Command::Sim(args) => sim::run(&args),
        Command::Status { daemon, json } => status::run(&daemon, json),
        Command::Enable { daemon } => live::simple(&daemon, CommandCode::Enable),
        Command::Disable { daemon } => live::simple(&daemon, CommandCode::Disable),
        Command::Estop { daemon } => live::simple(&daemon, CommandCode::EStop),
        Command::Reset { daemon } => live::simple(&daemon, CommandCode::Reset),
        Command::Hold { daemon } => live::simple(&daemon, CommandCode::Hold),
        Command::Move(args) => match (args.linear, args.xyz) {
            (true, Some(p)) => linear::run(&args, p),
            _ => live::move_to(&args),
        },
        Command::Controller { daemon, name } => live::controller(&daemon, name),
        Command::Gains(args) => live::gains(&args),
        Command::Watch(args) => watch::run(&args),
        Command::Step(args) => step::run(&args),
        Command::Jog(args) => jog::run(&args),
        Command::Plot(args) => plot_csv::run(&args),
        Command::Record { args } => tools::record(&args),
        Command::Completions { shell } => tools::completions(shell),
        Command::Man => tools::man(),
        Command::Demo(args) => demo::run(&args),
        Command::Identify(args) => identify::run(&args),
        Command::Report(args) => report::run(&args),
    }
}

/// Hands `--prefix` and `--timeout-ms`, wherever they were given, to the subcommand that
/// talks to a daemon, and refuses them by name where they would be silently ignored.
fn daemon_options(cli: &mut Cli) -> anyhow::Result<()> {
    let flags = cli.daemon.clone();
    // `armctl --prefix P record …` records that daemon: arm-logger takes the same flag.
    if let (Command::Record { args }, Some(prefix), None) =
        (&mut cli.command, &flags.prefix, flags.timeout_ms)
    {
        args.splice(0..0, ["--prefix".to_string(), prefix.clone()]);
        return Ok(());
    }
    match cli.command.daemon_mut() {
        Some(d) => *d = DaemonArgs::from_flags(&flags),
        None if flags.given() => {
            let flag = if flags.prefix.is_some() {
                "--prefix"
            } else {
                "--timeout-ms"
            };
            return Err(input_error(format!(
                "{flag} does not apply to `armctl {}`, which does not talk to a running daemon",
                cli.command.name()
            )));
        }
        None => {}
    }
    Ok(())
}

/// Keeps `--remote` for the subcommands that talk to a running daemon, and refuses it,
/// by name, where it would be silently ignored.
#[cfg(feature = "remote")]
fn remote_options(cli: &Cli) -> anyhow::Result<()> {
    if cli.remote.remote.is_some() {
        // Demo starts a local daemon when none runs: not one over the network.
        let offline = match &cli.command {
            c @ Command::Demo(_) => Some(c.name()),
            c => c.is_offline().then(|| c.name()),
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
