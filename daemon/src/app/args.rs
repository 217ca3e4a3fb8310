//! Command-line arguments of `armd`.

use armd_config::PlantKind;
use clap::Parser;
use std::path::PathBuf;

/// armd: the real-time control daemon of the arm.
#[derive(Debug, Parser)]
#[command(name = "armd", version, about)]
pub struct Args {
    /// Configuration file (TOML); the shipped defaults when absent.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Validate a configuration file and exit (0: valid; 2: the error names key and reason).
    #[arg(long, value_name = "FILE")]
    pub check_config: Option<PathBuf>,
    /// Service-name prefix (overrides daemon.service_prefix), e.g. `arm/`.
    #[arg(long, value_name = "PREFIX")]
    pub prefix: Option<String>,
    /// Control rate, Hz (overrides loop.rate_hz).
    #[arg(long, value_name = "HZ")]
    pub rate: Option<u32>,
    /// SCHED_FIFO priority, 0 for normal scheduling (overrides rt.priority).
    #[arg(long, value_name = "N")]
    pub priority: Option<u8>,
    /// CPU to pin the loop to, -1 for none (overrides rt.cpu).
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub cpu: Option<i32>,
    /// Do not lock memory (overrides rt.lock_memory).
    #[arg(long)]
    pub no_mlock: bool,
    /// The plant: `sim` (in-process simulation) or `serial` (overrides plant.kind).
    #[arg(long, value_name = "sim|serial")]
    pub plant: Option<PlantKind>,
    /// Serial device, e.g. /dev/ttyUSB0 or arm-vdev's /dev/pts/N (overrides serial.port).
    #[arg(long, value_name = "PATH")]
    pub port: Option<String>,
}
