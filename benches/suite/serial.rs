//! The serial path against the built-in simulator: armd on the pseudo-terminal of the
//! virtual device `arm-vdev` (a fresh one per round), alternated with armd on its own
//! simulated plant.

use crate::armd_round::{Monitors, Plant};
use crate::procs::{self, Proc};
use crate::report::{self, Row};
use crate::stats::{Pool, Summary};
use std::io::{BufRead, BufReader, Read};
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::mpsc::{self, Receiver};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// arm-vdev prints its pty path at once; this much allows for a slow start.
const PATH_TIMEOUT: Duration = Duration::from_secs(5);

/// Rounds per side and their length.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub rounds: usize,
    pub secs: u64,
}

/// Alternated rounds (sim, serial, sim, serial, …) and their table rows; on failure a
/// warning in `ctx` and no rows, so that a full run keeps the phases before it.
pub fn compare(prefix: &str, s: Settings, ctx: &mut Vec<String>) -> Vec<Row> {
    let Some(bin) = vdev_binary() else {
        ctx.push("serial: not measured: no arm-vdev binary".into());
        return Vec::new();
    };
    let mut lines = Vec::new();
    let result = panic::catch_unwind(AssertUnwindSafe(|| run(prefix, s, &bin, &mut lines)));
    ctx.extend(lines);
    match result {
        Ok(rows) => rows,
        Err(e) => {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|m| m.to_string()))
                .unwrap_or_else(|| "panic".into());
            ctx.push(format!("WARNING serial: comparison aborted: {msg}"));
            Vec::new()
        }
    }
}

fn run(prefix: &str, s: Settings, bin: &Path, ctx: &mut Vec<String>) -> Vec<Row> {
    let Settings { rounds, secs } = s;
    ctx.push(format!(
        "serial: {rounds}× alternated rounds of {secs} s: armd --priority 80 --cpu 1 (mlock \
         on) on the built-in simulator, then the same with --plant serial --port <pty> on a \
         fresh arm-vdev (defaults)"
    ));
    let (mut sim, mut serial) = (Pool::default(), Pool::default());
    let mut vdev = VdevTotals::default();
    let (sim_case, serial_case) = ("serial, sim (built-in)", "serial, serial (pty)");
    for i in 0..rounds {
        eprintln!(
            "serial: round {}/{rounds}: armd, built-in simulator, {secs} s",
            i + 1
        );
        sim.add(crate::latency::armd_round_logged(
            prefix,
            &Monitors::One,
            &Plant::Sim,
            secs,
            sim_case,
            ctx,
            i == 0,
        ));
        eprintln!(
            "serial: round {}/{rounds}: armd on arm-vdev's pseudo-terminal, {secs} s",
            i + 1
        );
        let dev = Vdev::start(bin);
        if i == 0 {
            ctx.push(format!(
                "serial: arm-vdev {} on {}",
                procs::describe_task(&format!("/proc/{0}/task/{0}", dev.proc.pid())),
                dev.path
            ));
        }
        let plant = Plant::Serial {
            port: dev.path.clone(),
        };
        let pool = crate::latency::armd_round_logged(
            prefix,
            &Monitors::One,
            &plant,
            secs,
            serial_case,
            ctx,
            i == 0,
        );
        // armd first (it sends its last torque frame with ENABLE clear), then the device.
        vdev.add(dev.stop());
        serial.add(pool);
    }
    let (sim, serial) = (sim.summary(), serial.summary());
    summarise(&sim, &serial, &vdev, ctx);
    report::serial_rows(&serial, &sim)
}

fn summarise(sim: &Summary, serial: &Summary, vdev: &VdevTotals, ctx: &mut Vec<String>) {
    ctx.push(crate::latency::pool_line(
        "serial, sim (built-in)",
        "armd",
        sim,
    ));
    ctx.push(crate::latency::pool_line(
        "serial, serial (pty)",
        "armd",
        serial,
    ));
    ctx.push(format!(
        "serial: cycle time serial − sim: p50 {}, p99 {}, max {} (inside the cycle the \
         serial plant reads and writes the pty, encoding and decoding frames, where the \
         built-in plant takes its RK4 step; arm-vdev integrates the arm in its own process)",
        report::fmt_delta(serial.cycle_p50, sim.cycle_p50),
        report::fmt_delta(serial.cycle_p99, sim.cycle_p99),
        report::fmt_delta(serial.cycle_max, sim.cycle_max),
    ));
    ctx.push(format!(
        "serial: CPU share: armd on sim {:.2} %, armd on serial {:.2} %, arm-vdev {:.2} %",
        sim.cpu_percent,
        serial.cpu_percent,
        vdev.cpu_percent()
    ));
    let faults = |f: u32| {
        if f == 0 {
            "none".to_string()
        } else {
            format!("{f:#x}")
        }
    };
    ctx.push(format!(
        "serial: fault bits seen while measuring: sim {}, serial {}",
        faults(sim.faults),
        faults(serial.faults)
    ));
    ctx.push(vdev.line());
    if serial.faults != 0 || vdev.watchdog_trips > 0 || !vdev.events.is_empty() {
        ctx.push(format!(
            "WARNING serial: the link was disturbed (faults {}, device watchdog trips {}, \
             events {:?})",
            faults(serial.faults),
            vdev.watchdog_trips,
            vdev.events
        ));
    }
}

/// `target/release/arm-vdev`, built if missing, not runnable or older than the daemon
/// (it shares the daemon's library and the protocol).
pub fn vdev_binary() -> Option<PathBuf> {
    let armd = crate::release_bin("armd");
    let path = armd.with_file_name("arm-vdev");
    let mtime = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let stale = match (mtime(&path), mtime(&armd)) {
        (Some(v), Some(a)) => v < a,
        _ => true,
    };
    if stale || !procs::succeeds(&path, &["--help"]) {
        eprintln!("building arm-vdev: cargo build --release -p arm-vdev");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let _ = Command::new(cargo)
            .args(["build", "--release", "-p", "arm-vdev"])
            .status();
    }
    if procs::succeeds(&path, &["--help"]) {
        Some(path)
    } else {
        println!(
            "no {}: build it with `cargo build --release -p arm-vdev`",
            path.display()
        );
        None
    }
}

/// One running arm-vdev.
pub struct Vdev {
    pub proc: Proc,
    pub path: String,
    /// stdout after the path: JSON event lines.
    lines: Receiver<String>,
    stdout: JoinHandle<()>,
    stderr: JoinHandle<String>,
    started: Instant,
}

impl Vdev {
    /// Starts the device with its defaults and waits for the pty path, its first line.
    pub fn start(bin: &Path) -> Self {
        Self::start_with(bin, &[])
    }

    /// The same with `args`.
    pub fn start_with(bin: &Path, args: &[&str]) -> Self {
        let mut proc = procs::spawn_vdev(bin, args);
        let started = Instant::now();
        let out = proc.take_stdout().expect("arm-vdev stdout");
        let mut err = proc.take_stderr().expect("arm-vdev stderr");
        let (tx, lines) = mpsc::channel();
        let stdout = std::thread::spawn(move || {
            for line in BufReader::new(out).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        // Read to the end at once, so that the device never blocks on a full pipe.
        let stderr = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = err.read_to_string(&mut s);
            s
        });
        let Ok(path) = lines.recv_timeout(PATH_TIMEOUT) else {
            let code = proc.terminate(Duration::from_secs(1));
            let text = stderr.join().unwrap_or_default();
            panic!(
                "arm-vdev printed no pty path (exit {code:?}): {}",
                text.trim()
            );
        };
        assert!(
            path.starts_with("/dev/"),
            "arm-vdev's first line is not a device path: {path:?}"
        );
        Self {
            proc,
            path,
            lines,
            stdout,
            stderr,
            started,
        }
    }

    /// SIGTERM; the counters of its `stats` line and the other events it reported.
    pub fn stop(self) -> VdevRound {
        let ticks = procs::cpu_ticks(self.proc.pid()).unwrap_or(0);
        let wall = self.started.elapsed();
        let code = self.proc.terminate(Duration::from_secs(2));
        let _ = self.stdout.join();
        let text = self.stderr.join().unwrap_or_default();
        if code != Some(0) {
            eprintln!("arm-vdev exited with {code:?}: {}", text.trim());
        }
        let mut round = VdevRound {
            cpu_ticks: ticks,
            wall,
            ..VdevRound::default()
        };
        for line in self.lines.try_iter() {
            if line.contains("\"event\":\"stats\"") {
                round.stats = Some(line);
            } else {
                round.events.push(line);
            }
        }
        round
    }
}

#[derive(Debug, Default)]
pub struct VdevRound {
    /// The device's final `stats` line (JSON).
    pub stats: Option<String>,
    /// Its other event lines (JSON).
    pub events: Vec<String>,
    cpu_ticks: u64,
    wall: Duration,
}

/// The devices' counters summed over the rounds.
#[derive(Debug, Default)]
struct VdevTotals {
    rounds: u32,
    /// Rounds that ended without a `stats` line.
    no_stats: u32,
    torque_frames: u64,
    torque_ignored: u64,
    hellos: u64,
    sensor_sent: u64,
    watchdog_trips: u64,
    rx_rejected: u64,
    rx_crc_errors: u64,
    tx_full: u64,
    events: Vec<String>,
    cpu_ticks: u64,
    wall: Duration,
}

impl VdevTotals {
    fn add(&mut self, r: VdevRound) {
        self.rounds += 1;
        self.cpu_ticks += r.cpu_ticks;
        self.wall += r.wall;
        self.events.extend(r.events);
        let Some(s) = r.stats else {
            self.no_stats += 1;
            return;
        };
        let f = |key: &str| json_u64(&s, key);
        self.torque_frames += f("torque_frames");
        self.torque_ignored += f("torque_ignored");
        self.hellos += f("hellos");
        self.sensor_sent += f("sensor_sent");
        self.watchdog_trips += f("watchdog_trips");
        self.rx_rejected += f("rx_rejected");
        self.rx_crc_errors += f("rx_crc_errors");
        self.tx_full += f("tx_full");
    }

    /// Share of one core over the devices' lifetimes, %.
    fn cpu_percent(&self) -> f64 {
        let secs = self.cpu_ticks as f64 / procs::clock_ticks_per_s() as f64;
        100.0 * secs / self.wall.as_secs_f64().max(1e-9)
    }

    fn line(&self) -> String {
        let missing = if self.no_stats > 0 {
            format!(" ({} rounds without a stats line)", self.no_stats)
        } else {
            String::new()
        };
        format!(
            "serial: arm-vdev over {} rounds: {} torque frames handled, {} ignored, {} hellos, \
             {} sensor frames sent, {} rejected ({} CRC), {} output-full, {} watchdog \
             trips{missing}",
            self.rounds,
            self.torque_frames,
            self.torque_ignored,
            self.hellos,
            self.sensor_sent,
            self.rx_rejected,
            self.rx_crc_errors,
            self.tx_full,
            self.watchdog_trips
        )
    }
}

/// The unsigned integer after `"key":` in a flat JSON line (0 if absent).
pub fn json_u64(line: &str, key: &str) -> u64 {
    let pat = format!("\"{key}\":");
    line.find(&pat)
        .and_then(|i| {
            let rest = &line[i + pat.len()..];
            let end = rest
                .find(|c: char| !c.is_ascii_digit())
                .unwrap_or(rest.len());
            rest[..end].parse().ok()
        })
        .unwrap_or(0)
}
