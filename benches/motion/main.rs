//! The jerk-limited motion of #25, measured: `cargo bench -p armd-benches --bench motion`
//! (under a minute; no root, no daemon). Prints the `## Motion` section of BENCHMARKS.md
//! and replaces that section only (`armd_benches::document::replace_section`); `-- --out
//! PATH` writes another file, `-- --calls N` times N calls of each kind (default 20 000).
//!
//! - The generator's cost per call (cost.rs), beside the C++ Ruckig timing itself on the
//!   same machine (pip `ruckig`, when installed) and Ruckig's published figure.
//! - Move times (moves.rs): time-optimal against the quintics of before.
//! - Stops (stops.rs): the old quintic stop (before.rs, from the git history) against the
//!   jerk-limited stop, from full speed and from the report's paths.

mod before;
mod cost;
mod moves;
mod report;
mod stops;

// The machine line of the suite's report.
#[allow(dead_code)] // the suite's invocation line is not this bench's
#[path = "../suite/context.rs"]
mod context;

use armd_benches::document::replace_section;
use armd_config::Config;
use armd_core::supervisor::Limits;
use armd_core::Joints;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Calls of each kind timed by default.
const CALLS: usize = 20_000;

/// SplitMix64: the same draws every run, no dependency.
pub struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn within(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A pose uniform within the soft joint limits.
    pub fn pose(&mut self, l: &Limits) -> Joints {
        Joints::from_fn(|i, _| self.within(l.q_min[i], l.q_max[i]))
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut out = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("BENCHMARKS.md");
    let mut calls = CALLS;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out = it.next().map_or(out, PathBuf::from),
            "--calls" => match it.next().and_then(|n| n.parse().ok()) {
                Some(n) if n >= 100 => calls = n,
                _ => {
                    eprintln!("--calls takes a number of calls, at least 100");
                    std::process::exit(2);
                }
            },
            _ => {} // `cargo bench` passes `--bench`
        }
    }
    if cfg!(debug_assertions) {
        eprintln!("warning: a debug build; the times are not the release build's");
    }
    let started = Instant::now();
    let machine = context::header("").remove(0);
    let limits = Limits::from_config(&Config::default());
    let mut rng = Rng(0x25);
    let costs = cost::measure(&limits, &mut rng, calls);
    let (named, random) = moves::measure(&limits, &mut rng);
    let stops = stops::measure(&limits);
    let md = report::section(&report::Inputs {
        machine,
        load_end: context::load_average(),
        took_s: started.elapsed().as_secs_f64(),
        limits: &limits,
        costs: &costs,
        named: &named,
        random: &random,
        stops: &stops,
    });
    println!("{md}");
    let old = std::fs::read_to_string(&out).unwrap_or_default();
    match std::fs::write(&out, replace_section(&old, &md)) {
        Ok(()) => println!("written to {} (its ## Motion section)", out.display()),
        Err(e) => {
            eprintln!("cannot write {}: {e}", out.display());
            std::process::exit(1);
        }
    }
}
