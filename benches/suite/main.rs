//! armd's benchmark suite: the figures of `BENCHMARKS.md` in one run, each beside a
//! reference measured in the same run, with its ratio and, where there is one, its target.
//! The file's sections after Context come from benches of their own (remote, ROS 2,
//! `armctl report`); a run keeps them (`armd_benches::document`).
//!
//! Run as root on Linux: `cargo bench -p armd-benches --bench suite` (about 26 minutes on a
//! 2-vCPU VM; writes `BENCHMARKS.md` at the repository root), `-- --quick` (a smoke run of about 5 minutes;
//! writes `target/BENCHMARKS-quick.md`), `-- --only
//! sim,cycle,codec,delivery,latency,serial,robustness,logger,identify` for some sections, `-- --out
//! PATH` for another report path. Installs rt-tests (cyclictest) with apt-get if missing;
//! builds `armctl`, `arm-vdev`, `arm-traj` and `arm-logger` (release) first.

mod armd_round;
mod context;
mod cycle;
mod cyclic;
mod delivery;
mod identify;
mod latency;
mod logger;
mod misses;
mod procs;
mod report;
mod robustness;
mod serial;
mod sim;
mod stats;

// The no-allocation tests' counting allocator, as this bench's global allocator: it counts
// only inside `counted`, on the calling thread.
use armd_alloc_count as alloc_count;
// The serial codec bench's frames and timing.
use armd_benches::codec::frames as codec;
use armd_benches::document::keep_sections;

use report::Row;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const SECTIONS: [&str; 9] = [
    "latency",
    "cycle",
    "delivery",
    "sim",
    "codec",
    "serial",
    "robustness",
    "logger",
    "identify",
];

/// How much each section measures.
struct Opts {
    quick: bool,
    only: Vec<String>,
    out: Option<PathBuf>,
    sim_runs: usize,
    cycles: usize,
    codec_runs: usize,
    delivery: delivery::Settings,
    live: latency::Settings,
    serial: serial::Settings,
    robustness: robustness::Settings,
    logger: logger::Settings,
    identify: identify::Settings,
}

impl Opts {
    fn parse(args: &[String]) -> Self {
        let quick = args.iter().any(|a| a == "--quick");
        let mut o = if quick {
            Opts {
                quick,
                only: Vec::new(),
                out: None,
                sim_runs: 3,
                cycles: 2000,
                codec_runs: 9,
                delivery: delivery::Settings {
                    rounds: 1,
                    samples: 1000,
                    iterations: 5000,
                },
                live: latency::Settings {
                    round_s: 2,
                    resource_s: 20,
                },
                serial: serial::Settings { rounds: 2, secs: 3 },
                robustness: robustness::Settings {
                    runs: 3,
                    stall_runs: 1,
                    moves: 4,
                },
                logger: logger::Settings { rounds: 1, secs: 3 },
                identify: identify::Settings {
                    period_s: 5,
                    periods: 2,
                },
            }
        } else {
            Opts {
                quick,
                only: Vec::new(),
                out: None,
                sim_runs: 7,
                cycles: 5000,
                codec_runs: 31,
                delivery: delivery::Settings {
                    rounds: 3,
                    samples: 3000,
                    iterations: 20_000,
                },
                live: latency::Settings {
                    round_s: 10,
                    resource_s: 60,
                },
                serial: serial::Settings {
                    rounds: 3,
                    secs: 10,
                },
                robustness: robustness::Settings {
                    runs: 20,
                    stall_runs: 3,
                    moves: 10,
                },
                logger: logger::Settings {
                    rounds: 3,
                    secs: 10,
                },
                identify: identify::Settings {
                    period_s: 10,
                    periods: 3,
                },
            }
        };
        let mut it = args.iter();
        while let Some(a) = it.next() {
            match a.as_str() {
                "--only" => {
                    let list = it.next().map(String::as_str).unwrap_or_default();
                    o.only = list.split(',').map(str::to_string).collect();
                    if let Some(bad) = o.only.iter().find(|s| !SECTIONS.contains(&s.as_str())) {
                        eprintln!("unknown section `{bad}`; sections: {}", SECTIONS.join(","));
                        std::process::exit(2);
                    }
                }
                "--out" => o.out = it.next().map(PathBuf::from),
                _ => {} // `cargo bench` passes `--bench`; `--quick` is read above
            }
        }
        o
    }

    fn runs(&self, section: &str) -> bool {
        self.only.is_empty() || self.only.iter().any(|s| s == section)
    }

    /// BENCHMARKS.md at the repository root for a full run of every section, else a file
    /// in the target directory, so that a smoke run never replaces the committed report.
    fn out_path(&self) -> PathBuf {
        if let Some(p) = &self.out {
            return p.clone();
        }
        if !self.quick && self.only.is_empty() {
            return Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join("BENCHMARKS.md");
        }
        let name = if self.quick {
            "BENCHMARKS-quick.md"
        } else {
            "BENCHMARKS-partial.md"
        };
        target_dir().join(name)
    }
}

/// A release binary the suite runs (built first, in `main`): in the directory above this
/// bench's own executable (target/release/deps/suite-… → target/release).
pub fn release_bin(name: &str) -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent()?.parent().map(|d| d.join(name)))
        .unwrap_or_else(|| PathBuf::from("target/release").join(name))
}

/// The cargo target directory this bench was built in.
pub fn target_dir() -> PathBuf {
    release_bin("armd")
        .parent()
        .and_then(Path::parent)
        .map_or_else(|| PathBuf::from("target"), Path::to_path_buf)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(i) = args.iter().position(|a| a == delivery::CHILD_ARG) {
        delivery::child_main(&args[i + 1..]);
    }
    if !cfg!(target_os = "linux") {
        println!("the suite measures Linux real-time scheduling: nothing to do here");
        return;
    }
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!(
            "the suite must run as root (SCHED_FIFO, mlockall, cyclictest): \
             sudo -E cargo bench -p armd-benches --bench suite"
        );
        std::process::exit(1);
    }
    let started = Instant::now();
    let opts = Opts::parse(&args);
    let command = command_line(&opts);
    eprintln!("{command}");
    let mut ctx = context::header(&settings(&opts));
    prepare(&opts, &mut ctx);
    let prepared = started.elapsed();
    let prefix = format!("bench_{}/", std::process::id());
    let rows = run(&opts, &prefix, &mut ctx);
    ctx.push(format!("load average at end: {}", context::load_average()));
    let took = format!(
        "{}, of which {} installing and building before measuring",
        min_s(started.elapsed().as_secs()),
        min_s(prepared.as_secs())
    );
    println!("\n{}", report::text(&rows));
    for l in &ctx {
        println!("{l}");
    }
    let path = opts.out_path();
    // The sections other benches wrote (Remote, ROS 2, …) stay; the suite's are replaced.
    let before = std::fs::read_to_string(&path).unwrap_or_default();
    let md = keep_sections(&misses::document(&command, &took, &rows, &ctx), &before);
    match std::fs::write(&path, md) {
        Ok(()) => println!("\nwritten to {}", path.display()),
        Err(e) => eprintln!("cannot write {}: {e}", path.display()),
    }
    println!("the run took {took}");
}

fn min_s(secs: u64) -> String {
    format!("{} min {:02} s", secs / 60, secs % 60)
}

/// The command that reproduces this run.
fn command_line(o: &Opts) -> String {
    let mut extra = Vec::new();
    if o.quick {
        extra.push("--quick".to_string());
    }
    if !o.only.is_empty() {
        extra.push(format!("--only {}", o.only.join(",")));
    }
    let tail = if extra.is_empty() {
        String::new()
    } else {
        format!(" -- {}", extra.join(" "))
    };
    format!("cargo bench -p armd-benches --bench suite{tail}")
}

fn settings(o: &Opts) -> String {
    let l = &o.live;
    let r = &o.robustness;
    format!(
        "{} run: live rounds of {} s (A/B alternated {}×), CPU/RSS over {} s, serial {}× {} \
         s per side, robustness {} circles per load, {} per stall, {} serial moves, logger \
         {}× {} s per case",
        if o.quick { "quick" } else { "full" },
        l.round_s,
        latency::ROUNDS,
        l.resource_s,
        o.serial.rounds,
        o.serial.secs,
        r.runs,
        r.stall_runs,
        r.moves,
        o.logger.rounds,
        o.logger.secs
    )
}

/// cyclictest (installed with apt-get if missing), the client binaries, the recorder's
/// priority: before anything is measured, so no build runs beside a measurement.
fn prepare(o: &Opts, ctx: &mut Vec<String>) {
    if o.runs("latency") && !procs::have("cyclictest") {
        eprintln!("installing rt-tests (cyclictest): apt-get install -y rt-tests");
        let ok = Command::new("apt-get")
            .args(["install", "-y", "-q", "rt-tests"])
            .env("DEBIAN_FRONTEND", "noninteractive")
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            let _ = Command::new("apt-get").args(["update", "-q"]).status();
            let _ = Command::new("apt-get")
                .args(["install", "-y", "-q", "rt-tests"])
                .env("DEBIAN_FRONTEND", "noninteractive")
                .status();
        }
    }
    if ["latency", "serial", "robustness", "logger", "identify"]
        .iter()
        .any(|s| o.runs(s))
    {
        eprintln!(
            "building the binaries: cargo build --release -p armd -p armctl -p arm-vdev \
             -p arm-traj -p arm-logger"
        );
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let _ = Command::new(cargo)
            .args([
                "build",
                "--release",
                "-p",
                "armd",
                "-p",
                "armctl",
                "-p",
                "arm-vdev",
            ])
            .args(["-p", "arm-traj", "-p", "arm-logger"])
            .status();
    }
    ctx.push(if procs::recorder_priority(latency::RECORDER_PRIORITY) {
        format!(
            "recorder (this bench, drains every 5 ms): SCHED_FIFO {}, children start at \
             SCHED_OTHER",
            latency::RECORDER_PRIORITY
        )
    } else {
        "recorder (this bench): SCHED_OTHER (SCHED_FIFO refused)".into()
    });
}

/// Every section asked for, in the table's order; a section that fails leaves a warning
/// and the others' rows.
fn run(o: &Opts, prefix: &str, ctx: &mut Vec<String>) -> Vec<Row> {
    let mut rows = Vec::new();
    let mut scaling = Vec::new();
    let mut allocs = None;
    let section = |name: &str, ctx: &mut Vec<String>, f: &mut dyn FnMut(&mut Vec<String>)| {
        if !o.runs(name) {
            return;
        }
        eprintln!("== {name}");
        let t = Instant::now();
        if let Err(e) = panic::catch_unwind(AssertUnwindSafe(|| f(ctx))) {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|m| m.to_string()))
                .unwrap_or_else(|| "panic".into());
            ctx.push(format!("WARNING {name}: section aborted: {msg}"));
        }
        eprintln!("== {name}: {:.0} s", t.elapsed().as_secs_f64());
    };
    let mut live = Vec::new();
    section("latency", ctx, &mut |ctx| {
        let cyclictest = procs::have("cyclictest");
        if !cyclictest {
            ctx.push("WARNING: no cyclictest (apt-get install rt-tests): no reference".into());
        }
        ctx.push(context::INVOCATION.into());
        live = latency::rows(&o.live, prefix, cyclictest, ctx);
    });
    // The live rows come as idle, busy, scaling, resources: the table groups by topic.
    let (lat, rest): (Vec<Row>, Vec<Row>) = live
        .into_iter()
        .partition(|r| r.case == "idle" || r.case == "CPU 0 busy");
    let (live_scaling, resources): (Vec<Row>, Vec<Row>) =
        rest.into_iter().partition(|r| r.case.contains("monitor"));
    rows.extend(lat);
    section("cycle", ctx, &mut |ctx| {
        let c = cycle::measure(o.cycles, ctx);
        rows.extend(c.rows.iter().cloned());
        scaling.extend(c.scaling.iter().cloned());
        allocs = Some(cycle::alloc_row(&c));
    });
    section("delivery", ctx, &mut |ctx| {
        rows.extend(delivery::rows(prefix, o.delivery, ctx));
    });
    rows.extend(live_scaling);
    rows.append(&mut scaling);
    section("sim", ctx, &mut |ctx| {
        rows.extend(sim::rows(o.sim_runs, ctx))
    });
    rows.extend(resources);
    rows.extend(allocs);
    section("codec", ctx, &mut |_| rows.extend(codec_rows(o.codec_runs)));
    section("serial", ctx, &mut |ctx| {
        rows.extend(serial::compare(prefix, o.serial, ctx));
    });
    section("robustness", ctx, &mut |ctx| {
        rows.extend(robustness::rows(prefix, o.robustness, ctx));
    });
    section("logger", ctx, &mut |ctx| {
        rows.extend(logger::rows(prefix, o.logger, ctx));
    });
    section("identify", ctx, &mut |ctx| {
        rows.extend(identify::rows(prefix, o.identify, ctx));
    });
    rows
}

/// Builds the frame with a sequence number.
type MakeFrame = fn(u16) -> armd_serial_proto::Message;

/// Encode + decode per frame against the frame's time on the wire at the default baud.
fn codec_rows(runs: usize) -> Vec<Row> {
    let baud = armd_config::Config::default().serial.baud;
    let frames: [(&str, MakeFrame); 2] = [
        ("sensor frame", codec::sensor),
        ("torque frame", codec::torque),
    ];
    frames
        .into_iter()
        .map(|(what, make)| {
            let ns = codec::ns_per_frame(make, runs);
            let bytes = codec::wire_len(&make(0));
            // 8N1: ten bit times per byte.
            let wire_ns = bytes as f64 * 10.0 * 1e9 / f64::from(baud);
            Row {
                case: "serial codec".into(),
                metric: format!("{what} ({bytes} B) encode + decode"),
                ours: format!("{ns:.0} ns"),
                reference: format!(
                    "{} (on the wire at {baud} baud)",
                    report::fmt_ns(wire_ns as u64)
                ),
                ratio: report::ratio(ns, wire_ns),
                target: String::new(),
            }
        })
        .collect()
}
