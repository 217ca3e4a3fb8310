//! Pooled samples and their percentiles.

/// Nanoseconds per microsecond.
pub const NS_PER_US: u64 = 1_000;
/// The control period, ns (1 kHz).
pub const PERIOD_NS: u64 = 1_000_000;

/// The value at index `round((n-1)·q)` of the sorted samples (0 when empty).
pub fn percentile(sorted: &[u64], q: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// Deadlines that wake-ups this late skip: Σ ⌊latency / period⌋ (a loop that skips
/// passed deadlines, as armd and cyclictest do, misses that many when it wakes that late).
pub fn wake_skips(latency: &[u64]) -> u64 {
    latency.iter().map(|l| l / PERIOD_NS).sum()
}

/// Wake-up latencies (and, for armd, compute times) pooled over the rounds of one side.
#[derive(Debug, Default, Clone)]
pub struct Pool {
    /// Wake-up latencies, ns.
    pub latency: Vec<u64>,
    /// Compute times, ns (armd only).
    pub cycle: Vec<u64>,
    /// Exact maximum latency, ns (cyclictest's histogram only bounds its overflows).
    pub max_latency: u64,
    /// Deadlines skipped (armd: its `overruns` counter; cyclictest: [`wake_skips`]).
    pub overruns: u64,
    /// Wall time measured, ns.
    pub duration_ns: u64,
    /// Samples the subscriber lost (gaps in `seq`).
    pub lost: u64,
    /// CPU time of the measured process over the rounds, ns.
    pub cpu_ns: u64,
    /// Rounds pooled.
    pub rounds: u32,
    /// `State::faults` bits seen while measuring (armd only), ORed.
    pub faults: u32,
}

impl Pool {
    pub fn add(&mut self, other: Pool) {
        self.latency.extend(other.latency);
        self.cycle.extend(other.cycle);
        self.max_latency = self.max_latency.max(other.max_latency);
        self.overruns += other.overruns;
        self.duration_ns += other.duration_ns;
        self.lost += other.lost;
        self.cpu_ns += other.cpu_ns;
        self.rounds += other.rounds;
        self.faults |= other.faults;
    }

    pub fn summary(mut self) -> Summary {
        self.latency.sort_unstable();
        self.cycle.sort_unstable();
        let minutes = self.duration_ns as f64 / 60e9;
        Summary {
            samples: self.latency.len(),
            lat_p50: percentile(&self.latency, 0.5),
            lat_p99: percentile(&self.latency, 0.99),
            lat_p999: percentile(&self.latency, 0.999),
            lat_max: self.max_latency,
            late_wakes: self.latency.iter().filter(|&&l| l >= PERIOD_NS).count() as u64,
            wake_skips: wake_skips(&self.latency),
            overruns: self.overruns,
            overruns_per_min: if minutes > 0.0 {
                self.overruns as f64 / minutes
            } else {
                0.0
            },
            cycle_p50: percentile(&self.cycle, 0.5),
            cycle_p99: percentile(&self.cycle, 0.99),
            cycle_max: self.cycle.last().copied().unwrap_or(0),
            lost: self.lost,
            cpu_percent: 100.0 * self.cpu_ns as f64 / (self.duration_ns.max(1) as f64),
            rounds: self.rounds,
            seconds: self.duration_ns as f64 / 1e9,
            faults: self.faults,
        }
    }
}

/// What the table shows of one pool.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    pub samples: usize,
    pub lat_p50: u64,
    pub lat_p99: u64,
    pub lat_p999: u64,
    pub lat_max: u64,
    /// Samples with a wake-up latency of at least one period.
    pub late_wakes: u64,
    /// [`wake_skips`] of the samples.
    pub wake_skips: u64,
    /// Deadlines skipped in all.
    pub overruns: u64,
    pub overruns_per_min: f64,
    pub cycle_p50: u64,
    pub cycle_p99: u64,
    pub cycle_max: u64,
    pub lost: u64,
    /// CPU time as a share of one core over the measured time, %.
    pub cpu_percent: f64,
    pub rounds: u32,
    pub seconds: f64,
    /// `State::faults` bits seen while measuring, ORed.
    pub faults: u32,
}
