//! Wake-up latency of the real `armd` at 1 kHz against cyclictest, alternated in short rounds
//! (idle, and with the other CPU busy); compute time per cycle; the cost of 16 monitors and
//! of one monitor that never reads; the daemon's CPU share and memory. One table, printed
//! and written to `target/loop_latency.md`.
//!
//! Run as root on Linux: `cargo bench -p armd --bench loop_latency` (about 4 minutes),
//! `-- --quick` (about 1.5 minutes), `-- --seconds N` per round. Needs cyclictest
//! (`apt-get install rt-tests`) for the comparison rows and `target/release/armctl` for the
//! 16-monitor rows (built if missing).

#[path = "loop_latency/armd_round.rs"]
mod armd_round;
#[path = "loop_latency/cyclic.rs"]
mod cyclic;
#[path = "loop_latency/procs.rs"]
mod procs;
#[path = "loop_latency/report.rs"]
mod report;
#[path = "loop_latency/stats.rs"]
mod stats;

use armd_round::{Monitors, RoundInfo};
use report::Row;
use stats::{Pool, Summary};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// Rounds per side in each A/B comparison.
const ROUNDS: usize = 3;
/// Monitors in the scaling case: the bench's subscriber plus this many `armctl watch`.
const WATCHERS: usize = 15;

struct Opts {
    round_s: u64,
    resource_s: u64,
}

impl Opts {
    fn parse() -> Self {
        let mut o = Opts {
            round_s: 10,
            resource_s: 60,
        };
        let mut seconds = None;
        let mut args = std::env::args().skip(1);
        while let Some(a) = args.next() {
            match a.as_str() {
                "--quick" => (o.round_s, o.resource_s) = (2, 30),
                "--seconds" => seconds = args.next().and_then(|s| s.parse().ok()),
                _ => {} // `cargo bench` passes `--bench`
            }
        }
        if let Some(s) = seconds.filter(|&s| s > 0) {
            o.round_s = s;
        }
        o
    }
}

fn main() {
    if !cfg!(target_os = "linux") {
        println!("loop_latency measures Linux real-time scheduling: nothing to do here");
        return;
    }
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!(
            "loop_latency must run as root (SCHED_FIFO 80, mlockall): \
             sudo -E cargo bench -p armd --bench loop_latency"
        );
        std::process::exit(1);
    }
    let opts = Opts::parse();
    let cyclictest = procs::have("cyclictest");
    if !cyclictest {
        println!("install rt-tests (apt-get install rt-tests)");
    }
    let mut ctx = context_header(&opts);
    let prefix = format!("bench_lat_{}/", std::process::id());
    let rows = run_all(&opts, &prefix, cyclictest, &mut ctx);
    let table = report::text(&rows);
    println!("\n{table}");
    for l in &ctx {
        println!("{l}");
    }
    write_markdown(&rows, &ctx);
}

fn run_all(opts: &Opts, prefix: &str, cyclictest: bool, ctx: &mut Vec<String>) -> Vec<Row> {
    let secs = opts.round_s;
    let (idle_armd, idle_cyc) = compare(prefix, secs, cyclictest, "idle", ctx);
    let (busy_armd, busy_cyc) = {
        let _busy = procs::spawn_busy_loop();
        compare(prefix, secs, cyclictest, "CPU 0 busy", ctx)
    };
    let mut rows = report::latency_rows("idle", &idle_armd, idle_cyc.as_ref());
    rows.extend(report::latency_rows(
        "CPU 0 busy",
        &busy_armd,
        busy_cyc.as_ref(),
    ));
    rows.extend(scaling(prefix, secs, &idle_armd, ctx));
    rows.extend(resources(prefix, opts.resource_s, ctx));
    rows
}

/// A/B rounds of armd (one monitor) and cyclictest under the current load.
fn compare(
    prefix: &str,
    secs: u64,
    cyclictest: bool,
    case: &str,
    ctx: &mut Vec<String>,
) -> (Summary, Option<Summary>) {
    let (mut armd, mut cyc) = (Pool::default(), Pool::default());
    let mut note = None;
    for i in 0..ROUNDS {
        eprintln!("{case}: round {}/{ROUNDS}: armd {secs} s", i + 1);
        armd.add(armd_round_logged(
            prefix,
            &Monitors::One,
            secs,
            case,
            ctx,
            i == 0,
        ));
        if cyclictest {
            eprintln!("{case}: round {}/{ROUNDS}: cyclictest {secs} s", i + 1);
            let (p, n) = cyclic::round(secs);
            cyc.add(p);
            note = note.or(n);
        }
    }
    let (a, c) = (armd.summary(), cyclictest.then(|| cyc.summary()));
    ctx.push(pool_line(case, "armd", &a));
    if let Some(c) = &c {
        ctx.push(pool_line(case, "cyclictest", c));
    }
    if let Some(n) = note.filter(|_| case == "idle") {
        ctx.push(format!(
            "cyclictest: {n} while it runs (armd does not touch it)"
        ));
    }
    (a, c)
}

/// One armd round; the first of a case records how the kernel schedules `armd-rt`.
fn armd_round_logged(
    prefix: &str,
    monitors: &Monitors,
    secs: u64,
    case: &str,
    ctx: &mut Vec<String>,
    first: bool,
) -> Pool {
    let (pool, info) = armd_round::round(prefix, monitors, Duration::from_secs(secs));
    if first {
        ctx.push(format!(
            "{case}: {}; {} state subscriber(s); VmLck {} kB",
            info.rt_thread,
            info.subscribers,
            info.vm_lck_kb.unwrap_or(0)
        ));
    }
    pool
}

fn pool_line(case: &str, who: &str, s: &Summary) -> String {
    let lost = if who == "armd" {
        format!(", {} lost by the subscriber", s.lost)
    } else {
        String::new()
    };
    format!(
        "{case}: {who}: {} samples in {} rounds ({:.0} s){lost}, wakes ≥ 1 ms late: {}, \
         cycle max {}",
        s.samples,
        s.rounds,
        s.seconds,
        s.late_wakes,
        report::fmt_ns(s.cycle_max)
    )
}

/// 16 monitors and a never-read monitor, alternated, against the idle one-monitor rounds.
fn scaling(prefix: &str, secs: u64, one: &Summary, ctx: &mut Vec<String>) -> Vec<Row> {
    let armctl = armctl();
    let (mut many, mut stuck) = (Pool::default(), Pool::default());
    for i in 0..2 {
        if let Some(path) = &armctl {
            eprintln!("scaling: round {}/2: armd with 16 monitors {secs} s", i + 1);
            let m = Monitors::Watchers {
                armctl: path.clone(),
                count: WATCHERS,
            };
            many.add(armd_round_logged(
                prefix,
                &m,
                secs,
                "16 monitors",
                ctx,
                i == 0,
            ));
        }
        eprintln!(
            "scaling: round {}/2: armd with a stuck monitor {secs} s",
            i + 1
        );
        let s = Monitors::Stuck;
        stuck.add(armd_round_logged(
            prefix,
            &s,
            secs,
            "stuck monitor",
            ctx,
            i == 0,
        ));
    }
    let mut rows = Vec::new();
    if armctl.is_some() {
        let m = many.summary();
        ctx.push(pool_line("16 monitors", "armd", &m));
        rows.extend(report::scaling_rows("16 monitors", &m, one, Some(1.1)));
    }
    let s = stuck.summary();
    ctx.push(pool_line("1 + 1 never-read monitor", "armd", &s));
    rows.extend(report::scaling_rows("+1 never-read monitor", &s, one, None));
    ctx.push("scaling rows compare against the idle armd rounds above".into());
    rows
}

/// `target/release/armctl`, built if missing.
fn armctl() -> Option<PathBuf> {
    let path = Path::new(env!("CARGO_BIN_EXE_armd")).with_file_name("armctl");
    if !path.exists() {
        eprintln!("building armctl: cargo build --release -p armctl");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let _ = Command::new(cargo)
            .args(["build", "--release", "-p", "armctl"])
            .status();
    }
    if path.exists() {
        Some(path)
    } else {
        println!(
            "no {}: build it with `cargo build --release -p armctl`",
            path.display()
        );
        None
    }
}

/// CPU share and memory of the daemon over one long idle round.
fn resources(prefix: &str, secs: u64, ctx: &mut Vec<String>) -> Vec<Row> {
    eprintln!("resources: armd {secs} s");
    let (pool, info) = armd_round::round(prefix, &Monitors::One, Duration::from_secs(secs));
    let s = pool.summary();
    ctx.push(pool_line(&format!("{secs} s run"), "armd", &s));
    ctx.push(format!(
        "{secs} s run: wake-up p99 {}, cycle p99 {}",
        report::fmt_ns(s.lat_p99),
        report::fmt_ns(s.cycle_p99)
    ));
    let case = format!("CPU share over {secs} s");
    vec![
        report::resource_row(&case, cpu_percent(&info), 5.0, "%"),
        report::resource_row("VmRSS", mb(info.vm_rss_kb), 30.0, "MB"),
        report::resource_row("VmHWM", mb(info.vm_hwm_kb), 30.0, "MB"),
    ]
}

fn cpu_percent(info: &RoundInfo) -> f64 {
    let secs = info.cpu_ticks as f64 / procs::clock_ticks_per_s() as f64;
    100.0 * secs / info.wall.as_secs_f64().max(1e-9)
}

fn mb(kb: Option<u64>) -> f64 {
    kb.unwrap_or(0) as f64 / 1024.0
}

fn context_header(opts: &Opts) -> Vec<String> {
    let sh = |cmd: &str, args: &[&str]| {
        Command::new(cmd)
            .args(args)
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
            .unwrap_or_default()
    };
    let read = |p: &str| {
        std::fs::read_to_string(p)
            .unwrap_or_default()
            .trim()
            .to_string()
    };
    // SAFETY: sysconf has no preconditions.
    let cpus = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    vec![
        format!(
            "kernel {}, {cpus} CPUs, {}",
            sh("uname", &["-r"]),
            sh("date", &["-u", "+%Y-%m-%d %H:%M UTC"])
        ),
        format!(
            "cpuidle {}, sched_rt_runtime_us {}; rounds of {} s, A/B alternated {ROUNDS}×; \
             CPU/RSS over {} s",
            read("/sys/devices/system/cpu/cpuidle/current_driver"),
            read("/proc/sys/kernel/sched_rt_runtime_us"),
            opts.round_s,
            opts.resource_s
        ),
        "armd --priority 80 --cpu 1 (mlock on); cyclictest -m -p 80 -a 1 -i 1000 -q -h 10000; \
         cyclictest reports whole µs"
            .into(),
    ]
}

fn write_markdown(rows: &[Row], ctx: &[String]) {
    let target = Path::new(env!("CARGO_BIN_EXE_armd"))
        .parent()
        .and_then(Path::parent)
        .map_or_else(|| PathBuf::from("target"), Path::to_path_buf);
    let path = target.join("loop_latency.md");
    let mut md = String::from("# armd loop latency\n\n");
    md += &report::markdown(rows);
    md += "\n";
    for l in ctx {
        md += &format!("- {l}\n");
    }
    match std::fs::write(&path, md) {
        Ok(()) => println!("\nwritten to {}", path.display()),
        Err(e) => eprintln!("cannot write {}: {e}", path.display()),
    }
}
