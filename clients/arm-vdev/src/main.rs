//! `arm-vdev`: a virtual motor board. It opens a pseudo-terminal, prints the path armd
//! should open (the first line of stdout), and runs the simulated arm behind the device
//! side of the serial protocol (docs/serial-protocol.md), with fault injection.
//!
//! ```sh
//! arm-vdev                                   # → /dev/pts/7
//! armd --plant serial --port /dev/pts/7      # in another terminal
//! ```
//!
//! Later stdout lines are JSON events (`stall_begin`, `stall_end`, `watchdog`, `closed`) and,
//! at exit (SIGTERM, SIGINT, or after `--close-after-s`), one `stats` line.

mod device;
mod inject;
mod pty;

use armd::model::ArmModel;
use armd::plant::SimPlant;
use armd::Joints;
use armd_config::Config;
use clap::Parser;
use device::{Device, Spec};
use inject::Injector;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A virtual motor board behind a pseudo-terminal, for armd's serial plant.
#[derive(Debug, Parser)]
// `--version` is the protocol version to announce (fault injection), not the program's.
#[command(name = "arm-vdev", about, disable_version_flag = true)]
struct Args {
    /// armd configuration file: the arm model and [serial] encoder and torque scales.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Device rate announced in Info and used for the arm's clock, Hz (default loop.rate_hz).
    #[arg(long, value_name = "HZ")]
    rate: Option<u16>,
    /// Device id announced in Info.
    #[arg(long, default_value_t = 1)]
    device_id: u32,
    /// The device's command watchdog: zero torque when torque frames stop for longer, ms.
    #[arg(long, value_name = "MS", default_value_t = 50)]
    watchdog_ms: u16,
    /// Announce this protocol version (a wrong one makes armd refuse the device).
    #[arg(long, value_name = "V", default_value_t = device::VERSION)]
    version: u16,
    /// Fraction of frames (each direction) with one byte flipped on the wire.
    #[arg(long, value_name = "FRACTION", default_value_t = 0.0)]
    corrupt: f64,
    /// Fraction of frames (each direction) lost on the wire.
    #[arg(long, value_name = "FRACTION", default_value_t = 0.0)]
    drop: f64,
    /// Stall (read nothing, send nothing) for this long, once, ms...
    #[arg(long, value_name = "MS")]
    stall_ms: Option<u64>,
    /// ...this many seconds after the start (default 1).
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    stall_after_s: f64,
    /// Close the port (as if unplugged) and exit after this many seconds.
    #[arg(long, value_name = "S")]
    close_after_s: Option<f64>,
    /// Seed of the fault injection (default: from the clock).
    #[arg(long)]
    seed: Option<u64>,
}

fn now_ns() -> u64 {
    armd::rt::now_ns()
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("arm-vdev: {e}");
            ExitCode::from(2)
        }
    }
}

fn fraction(name: &str, v: f64) -> Result<f64, String> {
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("--{name} must be between 0 and 1, got {v}"))
    }
}

fn run(args: &Args) -> Result<(), String> {
    let cfg = match &args.config {
        Some(p) => Config::from_file(p).map_err(|e| e.to_string())?,
        None => Config::default(),
    };
    let rate = args
        .rate
        .unwrap_or_else(|| u16::try_from(cfg.loop_.rate_hz).unwrap_or(1000));
    let spec = Spec {
        version: args.version,
        device_id: args.device_id,
        counts_per_rev: cfg.serial.encoder_counts_per_rev,
        offset_rad: cfg.serial.encoder_offset_rad,
        nm_per_count: cfg.serial.torque_nm_per_count,
        rate_hz: rate,
        watchdog_ms: args.watchdog_ms,
    };
    let q0 = Joints::from(cfg.plant.initial_q_rad);
    let period_s = 1.0 / f64::from(rate.max(1));
    let plant = SimPlant::new(ArmModel::from_config(&cfg.model), &cfg.plant, period_s, q0);
    let seed = args.seed.unwrap_or_else(now_ns);
    let mut inj = Injector::new(
        seed,
        fraction("corrupt", args.corrupt)?,
        fraction("drop", args.drop)?,
    );
    let term = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, Arc::clone(&term)).map_err(|e| e.to_string())?;
    }
    let pty = pty::Pty::open().map_err(|e| format!("cannot open a pseudo-terminal: {e}"))?;
    println!("{}", pty.path);
    eprintln!(
        "arm-vdev: virtual device on {} (protocol v{}, {} Hz, watchdog {} ms); run: armd --plant serial --port {}",
        pty.path, spec.version, rate, spec.watchdog_ms, pty.path
    );
    let start = now_ns();
    let secs = |s: f64| start + (s * 1e9) as u64;
    let mut stall_at = args.stall_ms.map(|ms| (secs(args.stall_after_s), ms));
    let close_at = args.close_after_s.map(secs);
    let mut dev = Device::new(spec, plant, start);
    let mut buf = [0u8; 4096];
    while !term.load(Ordering::Relaxed) {
        let now = now_ns();
        if close_at.is_some_and(|t| now >= t) {
            drop(pty);
            event("closed", now);
            break;
        }
        if let Some((t, ms)) = stall_at.filter(|(t, _)| now >= *t) {
            let _ = t;
            stall_at = None;
            event("stall_begin", now);
            std::thread::sleep(std::time::Duration::from_millis(ms));
            event("stall_end", now_ns());
            continue;
        }
        let wait = dev.next_tick_ns().saturating_sub(now).min(1_000_000);
        if pty.wait(wait) {
            let n = pty.read(&mut buf);
            for &b in &buf[..n] {
                inj.receive(b, |m, rx_errors| {
                    let t = now_ns();
                    dev.on_frame(m, t, rx_errors)
                })
                .into_iter()
                .for_each(|reply| inj.send(&pty, &reply));
            }
        }
        if dev.on_clock(now_ns()) {
            event("watchdog", now_ns());
        }
    }
    stats(&dev, &inj);
    Ok(())
}

fn event(name: &str, t_ns: u64) {
    println!("{{\"event\":\"{name}\",\"t_ns\":{t_ns}}}");
}

fn stats(dev: &Device, inj: &Injector) {
    let c = dev.counts;
    let r = inj.counts();
    println!(
        "{{\"event\":\"stats\",\"torque_frames\":{},\"torque_ignored\":{},\"hellos\":{},\
         \"watchdog_trips\":{},\"rx_rejected\":{},\"rx_crc_errors\":{},\"rx_corrupted\":{},\
         \"rx_dropped\":{},\"corrupt_accepted\":{},\"sensor_sent\":{},\"tx_corrupted\":{},\
         \"tx_dropped\":{},\"tx_full\":{}}}",
        c.torque_frames,
        c.torque_ignored,
        c.hellos,
        c.watchdog_trips,
        r.rx_rejected,
        r.rx_crc_errors,
        r.rx_corrupted,
        r.rx_dropped,
        r.corrupt_accepted,
        r.sent,
        r.tx_corrupted,
        r.tx_dropped,
        r.tx_full
    );
}
