//! The daemon's timing, trajectory and link counters from `Diagnostics`, as `armctl status`
//! shows them: percentiles of the histograms (`ipc-types/README.md`, "Histogram bins"), the
//! trajectory buffer's counters by reason, and the serial link's counters (`armctl watch`
//! shows those too, compactly).

use armd_ipc_types::{
    Diagnostics, LinkCounters, LinkDetail, PointRejection, HIST_BINS, HIST_EDGES_US,
};
use serde_json::{json, Value};

/// Quantiles of one histogram, µs. A percentile is known only to its bin: `p50` and `p99`
/// are upper bounds (the bin's upper edge, or the exact maximum when that is lower).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HistSpread {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
    pub count: u64,
}

impl HistSpread {
    /// `None` before the first cycle.
    pub fn of(bins: &[u64; HIST_BINS], max_ns: u64) -> Option<Self> {
        let count: u64 = bins.iter().sum();
        if count == 0 {
            return None;
        }
        let max = max_ns as f64 / 1e3;
        let upper = |p: f64| {
            let rank = ((p * count as f64).ceil() as u64).clamp(1, count);
            let mut seen = 0;
            for (i, &n) in bins.iter().enumerate() {
                seen += n;
                if seen >= rank {
                    return f64::from(HIST_EDGES_US[i]).min(max);
                }
            }
            max
        };
        Some(Self {
            p50: upper(0.5),
            p99: upper(0.99),
            max,
            count,
        })
    }

    pub fn json(&self) -> Value {
        json!({ "p50": self.p50, "p99": self.p99, "max": self.max })
    }

    pub fn text(&self) -> String {
        format!(
            "p50 ≤ {}, p99 ≤ {}, max {:.1} µs",
            us(self.p50),
            us(self.p99),
            self.max
        )
    }
}

/// A bin edge prints as an integer, a maximum with one decimal.
fn us(v: f64) -> String {
    if v.fract() == 0.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.1}")
    }
}

/// The three histograms of `d`: wake-up latency, cycle wall-clock time, cycle CPU time.
pub struct LoopTiming {
    pub latency: Option<HistSpread>,
    pub cycle: Option<HistSpread>,
    pub cycle_cpu: Option<HistSpread>,
}

impl LoopTiming {
    pub fn of(d: &Diagnostics) -> Self {
        Self {
            latency: HistSpread::of(&d.latency_hist, d.latency_max_ns),
            cycle: HistSpread::of(&d.cycle_hist, d.cycle_max_ns),
            cycle_cpu: HistSpread::of(&d.cycle_cpu_hist, d.cycle_cpu_max_ns),
        }
    }

    pub fn json(&self) -> Value {
        let j = |h: &Option<HistSpread>| h.as_ref().map(HistSpread::json);
        json!({
            "wake_latency_us": j(&self.latency),
            "cycle_us": j(&self.cycle),
            "cycle_cpu_us": j(&self.cycle_cpu),
        })
    }

    /// Lines of `armctl status`, each starting with its label.
    pub fn lines(&self) -> Vec<String> {
        let t =
            |h: &Option<HistSpread>| h.as_ref().map_or("no cycles yet".into(), HistSpread::text);
        vec![
            format!("wake latency    {}", t(&self.latency)),
            format!("cycle, wall     {}", t(&self.cycle)),
            format!("cycle, CPU      {}", t(&self.cycle_cpu)),
        ]
    }
}

/// The trajectory counters of `d`, refusals by reason (only the reasons that occurred, with
/// their PointRejection code and name).
pub fn trajectory_json(d: &Diagnostics) -> Value {
    let rejected: Vec<Value> = rejections(d)
        .map(|(why, n)| json!({ "code": why.code(), "reason": why.text(), "count": n }))
        .collect();
    json!({
        "points_accepted": d.points_accepted,
        "points_rejected": d.points_rejected.iter().sum::<u64>(),
        "points_rejected_by_reason": rejected,
        "points_lost": d.points_lost,
        "underruns": d.traj_underruns,
        "completed": d.traj_completed,
    })
}

pub fn trajectory_text(d: &Diagnostics) -> String {
    let mut t = format!(
        "{} accepted, {} rejected, {} lost, {} underruns, {} completed",
        d.points_accepted,
        d.points_rejected.iter().sum::<u64>(),
        d.points_lost,
        d.traj_underruns,
        d.traj_completed
    );
    let reasons: Vec<String> = rejections(d)
        .map(|(why, n)| format!("{why}: {n}"))
        .collect();
    if !reasons.is_empty() {
        t.push_str(&format!(" ({})", reasons.join("; ")));
    }
    t
}

/// The serial link's counters (`Diagnostics.link`, all 0 on the simulated plant): the JSON
/// key (the field's name), the words of `armctl status`, the label of `armctl watch`.
type LinkField = (
    &'static str,
    &'static str,
    &'static str,
    fn(&LinkCounters) -> u64,
);
const LINK: [LinkField; 8] = [
    ("sensor_frames", "sensor frames", "rx", |l| l.sensor_frames),
    ("crc_errors", "CRC errors", "crc", |l| l.crc_errors),
    ("framing_errors", "framing errors", "framing", |l| {
        l.framing_errors
    }),
    ("seq_gaps", "sequence gaps", "gaps", |l| l.seq_gaps),
    ("late_frames", "late frames", "late", |l| l.late_frames),
    ("timeouts", "timeouts", "timeouts", |l| l.timeouts),
    ("reconnects", "reconnects", "reconnects", |l| l.reconnects),
    ("tx_dropped", "torque frames dropped", "tx-dropped", |l| {
        l.tx_dropped
    }),
];

/// The rest of the link's counters (`Diagnostics.link_detail`): the JSON key (the
/// field's name) and the words of `armctl status`.
type DetailField = (&'static str, &'static str, fn(&LinkDetail) -> u64);
const DETAIL: [DetailField; 9] = [
    ("torque_frames", "torque frames sent", |d| d.torque_frames),
    ("malformed", "malformed", |d| d.malformed),
    ("stale_seq", "repeated seq", |d| d.stale_seq),
    ("superseded", "superseded", |d| d.superseded),
    ("unexpected", "unexpected", |d| d.unexpected),
    ("stale_time", "stale samples", |d| d.stale_time),
    ("stale_cycles", "cycles without a measurement", |d| {
        d.stale_cycles
    }),
    ("device_rx_errors", "rejected by the device", |d| {
        d.device_rx_errors
    }),
    ("device_faults", "device faults", |d| d.device_faults),
];

/// One key per counter, those of `Diagnostics.link` and of `Diagnostics.link_detail`.
pub fn link_json(l: &LinkCounters, d: &LinkDetail) -> Value {
    let counters: serde_json::Map<String, Value> = LINK
        .iter()
        .map(|(key, _, _, get)| (key.to_string(), json!(get(l))))
        .chain(
            DETAIL
                .iter()
                .map(|(key, _, get)| (key.to_string(), json!(get(d)))),
        )
        .collect();
    Value::Object(counters)
}

/// Every counter of `Diagnostics.link_detail`, in words.
pub fn link_detail_text(d: &LinkDetail) -> String {
    let words: Vec<String> = DETAIL
        .iter()
        .map(|(_, words, get)| format!("{} {words}", get(d)))
        .collect();
    words.join(", ")
}

/// Every counter, in words.
pub fn link_text(l: &LinkCounters) -> String {
    let words: Vec<String> = LINK
        .iter()
        .map(|(_, words, _, get)| format!("{} {words}", get(l)))
        .collect();
    words.join(", ")
}

/// `armctl watch`'s form: the sensor frames received, then only the counters of trouble
/// that are not 0; `None` when every counter is 0 (the simulated plant has no link).
pub fn link_compact(l: &LinkCounters) -> Option<String> {
    if LINK.iter().all(|(_, _, _, get)| get(l) == 0) {
        return None;
    }
    let mut t = String::from("link");
    for (i, (_, _, label, get)) in LINK.iter().enumerate() {
        let n = get(l);
        if i == 0 || n != 0 {
            t.push_str(&format!(" {label} {n}"));
        }
    }
    Some(t)
}

fn rejections(d: &Diagnostics) -> impl Iterator<Item = (PointRejection, u64)> + '_ {
    PointRejection::ALL
        .iter()
        .zip(d.points_rejected)
        .filter(|(_, n)| *n > 0)
        .map(|(why, n)| (*why, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_bin_edges_capped_by_the_maximum() {
        let mut bins = [0u64; HIST_BINS];
        assert_eq!(HistSpread::of(&bins, 0), None);
        // 98 cycles in [10, 12) µs, 2 in [40, 50) µs, the longest 43.2 µs.
        bins[8] = 98;
        bins[14] = 2;
        let h = HistSpread::of(&bins, 43_210).unwrap();
        assert_eq!((h.p50, h.p99, h.count), (12.0, 43.21, 100));
        assert_eq!(h.text(), "p50 ≤ 12, p99 ≤ 43.2, max 43.2 µs");
        // Everything in the unbounded bin: the maximum is the bound.
        let mut bins = [0u64; HIST_BINS];
        bins[HIST_BINS - 1] = 3;
        assert_eq!(HistSpread::of(&bins, 25_000_000).unwrap().p99, 25_000.0);
    }

    #[test]
    fn link_counters_have_one_key_each_and_watch_shows_the_trouble_only() {
        let l = LinkCounters {
            sensor_frames: 5000,
            crc_errors: 2,
            reconnects: 1,
            ..LinkCounters::default()
        };
        let d = LinkDetail {
            superseded: 3,
            device_faults: 1,
            ..LinkDetail::default()
        };
        let j = link_json(&l, &d);
        assert_eq!(j.as_object().unwrap().len(), 17);
        assert_eq!(
            (j["superseded"].as_u64(), j["device_faults"].as_u64()),
            (Some(3), Some(1))
        );
        assert_eq!(
            link_detail_text(&d),
            "0 torque frames sent, 0 malformed, 0 repeated seq, 3 superseded, 0 unexpected, \
             0 stale samples, 0 cycles without a measurement, 0 rejected by the device, \
             1 device faults"
        );
        assert_eq!(
            (j["sensor_frames"].as_u64(), j["crc_errors"].as_u64()),
            (Some(5000), Some(2))
        );
        assert_eq!(j["tx_dropped"].as_u64(), Some(0));
        assert_eq!(
            link_text(&l),
            "5000 sensor frames, 2 CRC errors, 0 framing errors, 0 sequence gaps, \
             0 late frames, 0 timeouts, 1 reconnects, 0 torque frames dropped"
        );
        assert_eq!(link_compact(&l).unwrap(), "link rx 5000 crc 2 reconnects 1");
        assert_eq!(link_compact(&LinkCounters::default()), None);
    }

    #[test]
    fn trajectory_counters_name_the_reasons_that_occurred() {
        let mut d = Diagnostics {
            points_accepted: 500,
            points_lost: 2,
            traj_underruns: 1,
            ..Diagnostics::default()
        };
        d.points_rejected[PointRejection::Late as usize] = 3;
        d.points_rejected[PointRejection::BufferFull as usize] = 1;
        assert_eq!(
            trajectory_text(&d),
            "500 accepted, 4 rejected, 2 lost, 1 underruns, 0 completed \
             (its time has passed: 3; the trajectory buffer is full: 1)"
        );
        let j = trajectory_json(&d);
        assert_eq!(j["points_rejected"], 4);
        let by = &j["points_rejected_by_reason"];
        assert_eq!(by[0]["code"], 7);
        assert_eq!(by[0]["reason"], "its time has passed");
        assert_eq!(by[0]["count"], 3);
        assert_eq!(by[1]["code"], 9);
    }
}
