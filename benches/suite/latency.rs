//! The live daemon: wake-up latency of the real `armd` at 1 kHz against cyclictest,
//! alternated in short rounds (idle, and with the other CPU busy); compute time per cycle;
//! the cost of 4 and 16 monitors and of one monitor that never reads; the daemon's CPU
//! share and memory. Needs root (SCHED_FIFO 80, mlockall), cyclictest for the comparison
//! rows and `target/release/armctl` for the monitor rows (built if missing).

use crate::armd_round::{self, Monitors, Plant, RoundInfo};
use crate::report::{self, Row};
use crate::stats::{Pool, Summary};
use crate::{cyclic, procs};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// Rounds per side in each A/B comparison.
pub const ROUNDS: usize = 3;
/// The bench's own SCHED_FIFO priority, far below the loops measured (80).
pub const RECORDER_PRIORITY: i32 = 10;

/// The scaling target: wake-up p99 with 16 monitors at most this many times one's.
const SCALING_LIMIT: f64 = 1.1;

/// Round lengths of the live phases.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub round_s: u64,
    pub resource_s: u64,
}

/// Idle and busy A/B rounds against cyclictest, the monitor scaling and the resource
/// round; their rows, in that order.
pub fn rows(opts: &Settings, prefix: &str, cyclictest: bool, ctx: &mut Vec<String>) -> Vec<Row> {
    let secs = opts.round_s;
    let armctl = armctl();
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
    rows.extend(scaling(prefix, secs, armctl.as_deref(), ctx));
    rows.extend(resources(prefix, opts.resource_s, idle_cyc.as_ref(), ctx));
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
            &Plant::Sim,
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
    let mut cpu = format!("{case}: CPU share: armd {:.2} %", a.cpu_percent);
    if let Some(c) = &c {
        ctx.push(pool_line(case, "cyclictest", c));
        cpu += &format!(", cyclictest {:.2} %", c.cpu_percent);
    }
    ctx.push(cpu);
    if let Some(n) = note.filter(|_| case == "idle") {
        ctx.push(format!(
            "cyclictest: {n} while it runs (as armd does: rt.cpu_dma_latency_us = 0)"
        ));
    }
    (a, c)
}

/// One armd round; the first of a case records how the kernel schedules `armd-rt`.
pub fn armd_round_logged(
    prefix: &str,
    monitors: &Monitors,
    plant: &Plant,
    secs: u64,
    case: &str,
    ctx: &mut Vec<String>,
    first: bool,
) -> Pool {
    let (pool, info) = armd_round::round(prefix, monitors, Duration::from_secs(secs), plant);
    if info.subscribers < monitors.expected() {
        ctx.push(format!(
            "WARNING {case}: only {} of {} state subscribers were attached",
            info.subscribers,
            monitors.expected()
        ));
    }
    if first {
        ctx.push(format!(
            "{case}: armd-rt {}, {} involuntary context switches while measured; \
             {} state subscriber(s); VmLck {} kB",
            info.rt_thread,
            info.involuntary,
            info.subscribers,
            info.vm_lck_kb.unwrap_or(0)
        ));
    }
    pool
}

pub fn pool_line(case: &str, who: &str, s: &Summary) -> String {
    let armd_only = if who == "armd" {
        format!(
            "; overruns counter {}; {} lost by the subscriber; cycle max {}",
            s.overruns,
            s.lost,
            report::fmt_ns(s.cycle_max)
        )
    } else {
        String::new()
    };
    format!(
        "{case}: {who}: {} samples in {} rounds ({:.0} s); {} wakes ≥ 1 ms late, \
         skipping {} deadlines{armd_only}",
        s.samples, s.rounds, s.seconds, s.late_wakes, s.wake_skips
    )
}

/// One monitor, 4 and 16 monitors and one never-read monitor, alternated in the same
/// phase; 16 against one has the target.
fn scaling(prefix: &str, secs: u64, armctl: Option<&Path>, ctx: &mut Vec<String>) -> Vec<Row> {
    let mut cases = vec![("1 monitor".to_string(), Monitors::One, Pool::default())];
    if let Some(path) = armctl {
        for count in [4, 16] {
            // The bench's own subscriber is one of them.
            let m = Monitors::Watchers {
                armctl: path.to_path_buf(),
                count: count - 1,
            };
            cases.push((format!("{count} monitors"), m, Pool::default()));
        }
    }
    cases.push((
        "+1 never-read monitor".into(),
        Monitors::Stuck,
        Pool::default(),
    ));
    for i in 0..2 {
        for (case, monitors, pool) in &mut cases {
            eprintln!("scaling: round {}/2: armd, {case}, {secs} s", i + 1);
            pool.add(armd_round_logged(
                prefix,
                monitors,
                &Plant::Sim,
                secs,
                case,
                ctx,
                i == 0,
            ));
        }
    }
    let summaries: Vec<(String, Summary)> = cases
        .into_iter()
        .map(|(case, _, pool)| (case, pool.summary()))
        .collect();
    let one = &summaries[0].1;
    let mut rows = Vec::new();
    for (case, s) in &summaries {
        ctx.push(pool_line(&format!("scaling, {case}"), "armd", s));
        let limit = (case == "16 monitors").then_some(SCALING_LIMIT);
        if case != "1 monitor" {
            rows.extend(report::scaling_rows(case, s, one, limit));
        }
    }
    rows
}

/// `target/release/armctl`, built if missing or too old to have `watch`.
fn armctl() -> Option<PathBuf> {
    let path = crate::release_bin("armctl");
    let usable = |p: &Path| procs::succeeds(p, &["watch", "--help"]);
    if !usable(&path) {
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
/// `cyclic` (cyclictest's idle rounds, if run) gives the reference CPU share: the cost of a
/// bare 1 kHz wake-up on this machine.
fn resources(prefix: &str, secs: u64, cyclic: Option<&Summary>, ctx: &mut Vec<String>) -> Vec<Row> {
    eprintln!("resources: armd {secs} s");
    let (pool, info) = armd_round::round(
        prefix,
        &Monitors::One,
        Duration::from_secs(secs),
        &Plant::Sim,
    );
    let s = pool.summary();
    ctx.push(pool_line(&format!("{secs} s run"), "armd", &s));
    ctx.push(format!(
        "{secs} s run: wake-up p99 {}, cycle p99 {}",
        report::fmt_ns(s.lat_p99),
        report::fmt_ns(s.cycle_p99)
    ));
    ctx.push(format!(
        "{secs} s run: CPU time since start: {}",
        info.threads
    ));
    let case = format!("daemon, {secs} s at 1 kHz");
    let cyc = cyclic.map(|c| (c.cpu_percent, "cyclictest, idle rounds"));
    vec![
        report::resource_row(&case, "CPU share", cpu_percent(&info), cyc, 5.0, "%"),
        report::resource_row(&case, "VmRSS", mb(info.vm_rss_kb), None, 30.0, "MB"),
        report::resource_row(&case, "VmHWM (peak)", mb(info.vm_hwm_kb), None, 30.0, "MB"),
    ]
}

fn cpu_percent(info: &RoundInfo) -> f64 {
    let secs = info.cpu_ticks as f64 / procs::clock_ticks_per_s() as f64;
    100.0 * secs / info.wall.as_secs_f64().max(1e-9)
}

fn mb(kb: Option<u64>) -> f64 {
    kb.unwrap_or(0) as f64 / 1024.0
}
