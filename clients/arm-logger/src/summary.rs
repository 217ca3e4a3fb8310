//! What a recording did, printed when it ends: as text or as one JSON object.

use crate::spread::Spread;
use armd_ipc_types::State;
use serde::{Serialize, Serializer};
use std::fmt::Write as _;
use std::path::PathBuf;

/// One run of the daemon, as this logger saw it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SegmentStats {
    /// 1, 2, … in the order the segments started.
    pub segment: u32,
    pub first_seq: u64,
    pub last_seq: u64,
    /// Samples recorded.
    pub samples: u64,
    /// Gaps in the sequence numbers, and the samples missing in them: always
    /// `samples + missing == last_seq - first_seq + 1`.
    pub gaps: u64,
    pub missing: u64,
    /// Samples received but left out by `--rate-hz` (not gaps).
    pub decimated: u64,
    /// The daemon's cycle time as the samples report it (`State.cycle_ns`): wall-clock,
    /// preemption included. In JSON `cycle_us`: p50, p99, max in µs (null without samples).
    #[serde(rename = "cycle_us", serialize_with = "spread_us")]
    pub cycle: Spread,
    /// The control thread's CPU time per cycle (`State.cycle_cpu_ns`): the daemon's own
    /// work. In JSON `cycle_cpu_us`.
    #[serde(rename = "cycle_cpu_us", serialize_with = "spread_us")]
    pub cycle_cpu: Spread,
}

fn spread_us<S: Serializer>(s: &Spread, ser: S) -> Result<S::Ok, S::Error> {
    s.us().serialize(ser)
}

impl SegmentStats {
    pub fn new(segment: u32, seq: u64) -> Self {
        Self {
            segment,
            first_seq: seq,
            last_seq: seq,
            samples: 0,
            gaps: 0,
            missing: 0,
            decimated: 0,
            cycle: Spread::default(),
            cycle_cpu: Spread::default(),
        }
    }

    /// Counts one recorded sample and its cycle timing.
    pub fn take(&mut self, s: &State) {
        self.last_seq = s.seq;
        self.samples += 1;
        // The daemon's first state describes no earlier cycle: both times are 0 there.
        if s.seq > 0 {
            self.cycle.record(s.cycle_ns);
            self.cycle_cpu.record(u64::from(s.cycle_cpu_ns));
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Samples written (to each file format).
    pub samples: u64,
    pub gaps: u64,
    pub missing: u64,
    /// Samples received but left out by `--rate-hz`.
    pub decimated: u64,
    /// Samples that could not be written because the disk was full, and how many times it
    /// was found full.
    pub unwritten: u64,
    pub disk_full: u64,
    /// Closed parts deleted by retention (`--max-total-mb`, `--keep-s`), and their bytes.
    pub deleted_files: Vec<PathBuf>,
    pub deleted_bytes: u64,
    /// Segments after the first: daemon restarts seen.
    pub restarts: u64,
    pub segments: Vec<SegmentStats>,
    pub files: Vec<PathBuf>,
    /// From the first connection to the end, s.
    pub duration_s: f64,
}

impl Summary {
    pub fn new(
        samples: u64,
        segments: Vec<SegmentStats>,
        files: Vec<PathBuf>,
        duration_s: f64,
    ) -> Self {
        Self {
            samples,
            gaps: segments.iter().map(|s| s.gaps).sum(),
            missing: segments.iter().map(|s| s.missing).sum(),
            decimated: segments.iter().map(|s| s.decimated).sum(),
            unwritten: 0,
            disk_full: 0,
            deleted_files: Vec::new(),
            deleted_bytes: 0,
            restarts: segments.len().saturating_sub(1) as u64,
            segments,
            files,
            duration_s,
        }
    }

    pub fn json(&self) -> String {
        serde_json::to_string(self).expect("a summary serializes")
    }

    pub fn text(&self) -> String {
        let plural =
            |n: u64, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
        let mut t = String::new();
        let _ = writeln!(
            t,
            "{} in {:.1} s, {}, {} ({}), {}",
            plural(self.samples, "sample written", "samples written"),
            self.duration_s,
            plural(self.segments.len() as u64, "segment", "segments"),
            plural(self.gaps, "gap", "gaps"),
            plural(self.missing, "sample lost", "samples lost"),
            plural(self.files.len() as u64, "file", "files"),
        );
        for s in &self.segments {
            let _ = writeln!(
                t,
                "  segment {}: seq {}..{}, {}, {} ({})",
                s.segment,
                s.first_seq,
                s.last_seq,
                plural(s.samples, "sample", "samples"),
                plural(s.gaps, "gap", "gaps"),
                plural(s.missing, "lost", "lost"),
            );
            if let (Some(wall), Some(cpu)) = (s.cycle.us(), s.cycle_cpu.us()) {
                let _ = writeln!(t, "    cycle wall-clock  {wall}");
                let _ = writeln!(t, "    cycle CPU         {cpu}");
            }
        }
        if self.decimated > 0 {
            let _ = writeln!(
                t,
                "  {} left out by --rate-hz (not gaps)",
                plural(self.decimated, "sample", "samples")
            );
        }
        if self.disk_full > 0 {
            let _ = writeln!(
                t,
                "  the disk was full {}: {} could not be written",
                plural(self.disk_full, "time", "times"),
                plural(self.unwritten, "sample", "samples")
            );
        }
        if !self.deleted_files.is_empty() {
            let _ = writeln!(
                t,
                "  retention deleted {} ({:.1} MB) of older closed parts",
                plural(self.deleted_files.len() as u64, "file", "files"),
                self.deleted_bytes as f64 / 1e6
            );
        }
        for f in &self.files {
            let gone = if self.deleted_files.contains(f) {
                " (deleted by retention)"
            } else {
                ""
            };
            let _ = writeln!(t, "  {}{gone}", f.display());
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_report_wall_clock_and_cpu_cycle_times() {
        let mut seg = SegmentStats::new(1, 0);
        for seq in 0..=100u64 {
            seg.take(&State {
                seq,
                cycle_ns: 20_000 + seq * 100,
                cycle_cpu_ns: 10_000,
                ..State::default()
            });
        }
        assert_eq!((seg.samples, seg.last_seq), (101, 100));
        assert_eq!(seg.cycle.count(), 100, "seq 0 describes no cycle");
        let s = Summary::new(101, vec![seg], vec![], 0.1);
        let v: serde_json::Value = serde_json::from_str(&s.json()).unwrap();
        let wall = &v["segments"][0]["cycle_us"];
        assert_eq!(wall["max"], 30.0);
        assert!((wall["p50"].as_f64().unwrap() - 25.0).abs() < 0.2, "{wall}");
        assert_eq!(v["segments"][0]["cycle_cpu_us"]["p99"], 10.0);
        let text = s.text();
        assert!(
            text.contains("cycle CPU         p50 10.0 µs, p99 10.0 µs, max 10.0 µs"),
            "{text}"
        );
        assert!(text.contains("cycle wall-clock  p50 "), "{text}");
    }

    #[test]
    fn totals_add_up_over_segments() {
        let a = SegmentStats {
            gaps: 2,
            missing: 10,
            samples: 90,
            last_seq: 99,
            ..SegmentStats::new(1, 0)
        };
        let b = SegmentStats {
            gaps: 1,
            missing: 1,
            samples: 9,
            last_seq: 9,
            ..SegmentStats::new(2, 0)
        };
        let s = Summary::new(99, vec![a, b], vec!["d/x-001-001.csv".into()], 2.0);
        assert_eq!((s.gaps, s.missing, s.restarts), (3, 11, 1));
        let v: serde_json::Value = serde_json::from_str(&s.json()).unwrap();
        assert_eq!(v["samples"], 99);
        assert_eq!(v["segments"][1]["missing"], 1);
        assert_eq!(v["files"][0], "d/x-001-001.csv");
        let text = s.text();
        assert!(
            text.starts_with(
                "99 samples written in 2.0 s, 2 segments, 3 gaps (11 samples lost), 1 file"
            ),
            "{text}"
        );
        assert!(
            text.contains("segment 2: seq 0..9, 9 samples, 1 gap (1 lost)"),
            "{text}"
        );
    }
}
