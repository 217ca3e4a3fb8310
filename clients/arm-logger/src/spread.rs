//! Median, 99th percentile and maximum of a duration recorded once per sample (the cycle's
//! wall-clock time and the control thread's CPU time), in constant memory whatever the
//! length of the recording: a log-linear histogram (256 exact bins below 256 ns, then 128
//! bins per power of two, so a percentile is within 0.4 % of the exact one), and the exact
//! maximum.

use serde::Serialize;

/// Exact bins below 2^SUB ns, then 2^(SUB−1) bins per power of two.
const SUB: u32 = 8;
const HALF: u64 = 1 << (SUB - 1);
/// Values are clamped to u32 (4.29 s): `e` ≤ 32 − SUB.
const BINS: usize = (1 << SUB) + (32 - SUB as usize) * HALF as usize;

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Spread {
    bins: Vec<u64>,
    count: u64,
    max_ns: u64,
}

impl Default for Spread {
    fn default() -> Self {
        Self {
            bins: vec![0; BINS],
            count: 0,
            max_ns: 0,
        }
    }
}

/// The bin of `ns` (clamped to u32).
fn bin(ns: u64) -> usize {
    let v = ns.min(u64::from(u32::MAX));
    if v < 1 << SUB {
        return v as usize;
    }
    let e = 64 - v.leading_zeros() - SUB;
    let m = v >> e;
    ((1 << SUB) + (e as u64 - 1) * HALF + (m - HALF)) as usize
}

/// The middle of bin `i`, ns.
fn middle(i: usize) -> f64 {
    let i = i as u64;
    if i < 1 << SUB {
        return i as f64;
    }
    let e = (i - (1 << SUB)) / HALF + 1;
    let m = (i - (1 << SUB)) % HALF + HALF;
    ((m << e) as f64) + ((1u64 << e) as f64 - 1.0) / 2.0
}

/// What a report shows, µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpreadUs {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

impl Spread {
    pub fn record(&mut self, ns: u64) {
        self.bins[bin(ns)] += 1;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    #[cfg(test)]
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Quantile `p` (0..=1), ns: the middle of the bin holding it, never above the maximum.
    pub fn quantile_ns(&self, p: f64) -> Option<f64> {
        if self.count == 0 {
            return None;
        }
        let rank = ((p * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return Some(middle(i).min(self.max_ns as f64));
            }
        }
        Some(self.max_ns as f64)
    }

    /// p50, p99 and max in µs, rounded to 0.1 µs; `None` before any value.
    pub fn us(&self) -> Option<SpreadUs> {
        let r = |ns: f64| (ns / 100.0).round() / 10.0;
        Some(SpreadUs {
            p50: r(self.quantile_ns(0.5)?),
            p99: r(self.quantile_ns(0.99)?),
            max: r(self.max_ns as f64),
        })
    }
}

impl std::fmt::Display for SpreadUs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
            self.p50, self.p99, self.max
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_are_ordered_and_a_value_sits_within_its_bins_bounds() {
        let mut prev = 0;
        for v in (0..5000u64).chain((5000..100_000_000).step_by(997)) {
            let b = bin(v);
            assert!(b >= prev, "{v}");
            prev = b;
            let mid = middle(b);
            assert!(
                (mid - v as f64).abs() <= 0.004 * v as f64 + 0.5,
                "{v} → {mid}"
            );
        }
        assert!(bin(u64::MAX) < BINS);
        assert_eq!(bin(u64::MAX), bin(u64::from(u32::MAX)));
    }

    #[test]
    fn quantiles_of_a_known_set() {
        let mut s = Spread::default();
        assert_eq!(s.us(), None);
        // 1..=1000 µs: median 500 µs, p99 990 µs.
        for us in 1..=1000u64 {
            s.record(us * 1000);
        }
        let q = s.us().unwrap();
        assert!((q.p50 - 500.0).abs() <= 2.0, "{q:?}");
        assert!((q.p99 - 990.0).abs() <= 4.0, "{q:?}");
        assert_eq!(q.max, 1000.0);
        assert_eq!(s.count(), 1000);
        let mut one = Spread::default();
        one.record(12_345);
        assert_eq!(one.us().unwrap().max, 12.3);
        assert!(one.us().unwrap().p50 <= 12.35);
    }
}
