//! Loop timing statistics: fixed-bin histograms that record without allocating.

use armd_ipc_types::{HIST_BINS, HIST_EDGES_US};

/// Counts of durations in the bins of [`HIST_EDGES_US`], plus the exact maximum.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Histogram {
    /// Counts per bin of [`HIST_EDGES_US`] (the last bin is unbounded).
    pub bins: [u64; HIST_BINS],
    /// Longest duration recorded, ns.
    pub max_ns: u64,
    /// Number of durations recorded.
    pub count: u64,
}

impl Histogram {
    /// Real-time safe.
    pub fn record(&mut self, ns: u64) {
        let us = ns / 1000;
        let bin = HIST_EDGES_US
            .iter()
            .position(|&edge| us < u64::from(edge))
            .unwrap_or(HIST_BINS - 1);
        self.bins[bin] += 1;
        self.max_ns = self.max_ns.max(ns);
        self.count += 1;
    }

    /// The upper edge (µs) of the bin holding quantile `p` (0..1): an upper bound on that
    /// percentile, at the histogram's resolution.
    pub fn quantile_upper_us(&self, p: f64) -> Option<u32> {
        if self.count == 0 {
            return None;
        }
        let rank = (p * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return Some(HIST_EDGES_US[i]);
            }
        }
        Some(u32::MAX)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_follow_the_documented_edges() {
        let mut h = Histogram::default();
        for ns in [0, 999, 1000, 14_999, 15_000, 20_000_000] {
            h.record(ns);
        }
        assert_eq!(h.bins[0], 2, "[0, 1) µs");
        assert_eq!(h.bins[1], 1, "[1, 2) µs");
        assert_eq!(h.bins[9], 1, "[12, 15) µs");
        assert_eq!(h.bins[10], 1, "[15, 20) µs");
        assert_eq!(h.bins[HIST_BINS - 1], 1, "unbounded");
        assert_eq!(h.max_ns, 20_000_000);
        assert_eq!(h.quantile_upper_us(0.5), Some(2));
    }
}
