//! One cyclictest round and the parsing of its histogram.

use crate::procs::{self, Proc};
use crate::stats::{wake_skips, Pool, NS_PER_US};
use std::process::{Command, Stdio};

/// The histogram's range, µs: later samples count as overflows.
const HIST_US: u64 = 10_000;

/// `cyclictest -m -p 80 -a 1 -i 1000 -q -D <secs> -h 10000`, parsed into a pool (ns), and
/// its remark on `/dev/cpu_dma_latency` if it made one.
pub fn round(secs: u64) -> (Pool, Option<String>) {
    let mut cmd = Command::new("cyclictest");
    cmd.args(["-m", "-p", "80", "-a", "1", "-i", "1000", "-q"])
        .args(["-D", &secs.to_string(), "-h", &HIST_US.to_string()])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let before = procs::children_cpu_ns();
    let out = Proc::spawn("cyclictest", &mut cmd).output();
    let mut pool = parse(&out);
    // cyclictest is the only child reaped in between.
    pool.cpu_ns = procs::children_cpu_ns() - before;
    pool.duration_ns = secs * 1_000_000_000;
    pool.rounds = 1;
    let note = out
        .lines()
        .find(|l| l.contains("cpu_dma_latency"))
        .map(|l| l.trim_start_matches("# ").to_string());
    (pool, note)
}

/// Histogram lines `<µs> <count>`, then `# Max Latencies: <µs>` and
/// `# Histogram Overflows: <n>`. Every sample is kept (µs → ns); an overflow is counted at
/// the round's maximum, an upper bound. Overruns: the deadlines its late wake-ups skipped
/// (cyclictest, like armd, skips rather than catches up).
fn parse(text: &str) -> Pool {
    let mut pool = Pool::default();
    let mut overflows = 0;
    for line in text.lines() {
        if let Some(v) = header(line, "# Max Latencies:") {
            pool.max_latency = v * NS_PER_US;
        } else if let Some(v) = header(line, "# Histogram Overflows:") {
            overflows = v;
        } else if let Some((us, n)) = bucket(line) {
            let ns = us * NS_PER_US;
            pool.latency.extend(std::iter::repeat_n(ns, n as usize));
        }
    }
    let max = pool.max_latency;
    pool.latency
        .extend(std::iter::repeat_n(max, overflows as usize));
    pool.overruns = wake_skips(&pool.latency);
    pool
}

fn header(line: &str, key: &str) -> Option<u64> {
    line.strip_prefix(key)?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

fn bucket(line: &str) -> Option<(u64, u64)> {
    let mut it = line.split_whitespace();
    let us = it.next()?.parse().ok()?;
    let n = it.next()?.parse().ok()?;
    Some((us, n))
}
