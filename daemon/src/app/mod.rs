//! The `armd` process: configuration, the real-time thread, systemd notification and
//! shutdown. `bin/armd.rs` only calls [`main`].
//!
//! Exit codes: 0 clean shutdown (SIGTERM/SIGINT), 1 runtime failure (including a serial
//! device that cannot be opened or does not answer), 2 bad configuration or arguments
//! (including a serial device of another protocol version or encoder resolution: retrying
//! cannot fix it), 3 another daemon already runs on the prefix.

mod args;
mod control_thread;
mod housekeeping;

pub use args::Args;

use crate::rt::{signals, Notifier};
use armd_config::{Config, PlantKind};
use clap::Parser;
use std::process::ExitCode;

/// Why the daemon stopped, with its exit code.
#[derive(Debug)]
pub enum Failure {
    /// A configuration that cannot be used (exit 2).
    Config(String),
    /// Another daemon runs on the prefix (exit 3).
    AlreadyRunning(String),
    /// Anything else (exit 1).
    Runtime(String),
}

impl Failure {
    fn code(&self) -> u8 {
        match self {
            Failure::Config(_) => 2,
            Failure::AlreadyRunning(_) => 3,
            Failure::Runtime(_) => 1,
        }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Config(m) | Failure::AlreadyRunning(m) | Failure::Runtime(m) => f.write_str(m),
        }
    }
}

/// The `armd` binary: parses the arguments, runs the daemon and says why it stopped.
pub fn main() -> ExitCode {
    let args = Args::parse();
    init_logging();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("armd: {e}");
            ExitCode::from(e.code())
        }
    }
}

/// Logs to stderr; under systemd (JOURNAL_STREAM set) without colour or timestamps, which
/// the journal adds itself.
fn init_logging() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_env("ARMD_LOG")
        .unwrap_or_else(|_| EnvFilter::new("info,iceoryx2=error"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    if std::env::var_os("JOURNAL_STREAM").is_some() {
        builder
            .with_ansi(false)
            .without_time()
            .with_target(false)
            .init();
    } else {
        builder.with_ansi(false).with_target(false).init();
    }
}

fn load_config(args: &Args) -> Result<Config, Failure> {
    let mut cfg = match &args.config {
        Some(path) => Config::from_file(path).map_err(|e| Failure::Config(e.to_string()))?,
        None => Config::default(),
    };
    if let Some(prefix) = &args.prefix {
        cfg.daemon.service_prefix = prefix.clone();
    }
    if let Some(rate) = args.rate {
        cfg.loop_.rate_hz = rate;
    }
    if let Some(priority) = args.priority {
        cfg.rt.priority = priority;
    }
    if let Some(cpu) = args.cpu {
        cfg.rt.cpu = cpu;
    }
    if args.no_mlock {
        cfg.rt.lock_memory = false;
    }
    if let Some(kind) = args.plant {
        cfg.plant.kind = kind;
    }
    if let Some(port) = &args.port {
        cfg.serial.port = port.clone();
    }
    let origin = origin(args);
    cfg.validate()
        .map_err(|e| Failure::Config(format!("{origin}: {e}")))?;
    Ok(cfg)
}

/// Where the configuration came from, for error messages.
fn origin(args: &Args) -> String {
    args.config
        .as_ref()
        .map_or("command line".to_string(), |p| p.display().to_string())
}

/// A serial port that does not exist fails before anything starts, naming the key and the
/// file it came from (opening it later still reports every other failure).
fn check_serial_port(cfg: &Config, args: &Args) -> Result<(), Failure> {
    if cfg.plant.kind != PlantKind::Serial {
        return Ok(());
    }
    let port = &cfg.serial.port;
    std::fs::metadata(port).map(|_| ()).map_err(|e| {
        let from = match &args.port {
            Some(_) => "--port".to_string(),
            None => origin(args),
        };
        Failure::Runtime(format!("{from}: `serial.port`: cannot open {port}: {e}"))
    })
}

/// Runs the daemon until SIGTERM or SIGINT.
pub fn run(args: &Args) -> Result<(), Failure> {
    if let Some(path) = &args.check_config {
        Config::from_file(path).map_err(|e| Failure::Config(e.to_string()))?;
        println!("{}: ok", path.display());
        return Ok(());
    }
    let cfg = load_config(args)?;
    check_serial_port(&cfg, args)?;
    let shutdown = signals::install()
        .map_err(|e| Failure::Runtime(format!("cannot install signal handlers: {e}")))?;
    let notifier = Notifier::from_env();
    let handle = control_thread::spawn(cfg.clone(), shutdown.clone())?;
    let plant = match cfg.plant.kind {
        PlantKind::Sim => "the simulated plant".to_string(),
        PlantKind::Serial => format!("the serial device on {}", cfg.serial.port),
    };
    tracing::info!(
        prefix = %cfg.daemon.service_prefix,
        rate_hz = cfg.loop_.rate_hz,
        controller = %cfg.controller.kind,
        "armd {} running on {plant}",
        env!("CARGO_PKG_VERSION")
    );
    notifier.ready();
    housekeeping::run(&cfg, &notifier, &shutdown, &handle);
    notifier.stopping();
    handle.join()
}
