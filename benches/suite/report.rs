//! The result table: rows, plain-text and Markdown rendering.

use crate::stats::Summary;

/// One line of the table.
#[derive(Debug, Clone)]
pub struct Row {
    pub case: String,
    pub metric: String,
    pub ours: String,
    pub reference: String,
    pub ratio: String,
    pub target: String,
}

const HEADER: [&str; 6] = ["case", "metric", "armd", "reference", "ratio", "target"];

impl Row {
    fn cells(&self) -> [&str; 6] {
        [
            &self.case,
            &self.metric,
            &self.ours,
            &self.reference,
            &self.ratio,
            &self.target,
        ]
    }
}

/// ns as µs (one decimal) or ms (two decimals).
pub fn fmt_ns(ns: u64) -> String {
    if ns < 1_000_000 {
        format!("{:.1} µs", ns as f64 / 1e3)
    } else {
        format!("{:.2} ms", ns as f64 / 1e6)
    }
}

/// A signed difference of two ns values, e.g. `+8.1 µs`.
pub fn fmt_delta(ours: u64, reference: u64) -> String {
    if ours >= reference {
        format!("+{}", fmt_ns(ours - reference))
    } else {
        format!("−{}", fmt_ns(reference - ours))
    }
}

pub fn ratio(ours: f64, reference: f64) -> String {
    if reference > 0.0 && ours / reference < 0.01 && ours > 0.0 {
        format!("{:.1e}×", ours / reference)
    } else if reference > 0.0 {
        format!("{:.2}×", ours / reference)
    } else if ours == 0.0 {
        "—".into()
    } else {
        "∞".into()
    }
}

pub fn verdict(pass: bool) -> &'static str {
    if pass {
        "PASS"
    } else {
        "MISS"
    }
}

fn row(case: &str, metric: &str, ours: String, reference: String) -> Row {
    Row {
        case: case.into(),
        metric: metric.into(),
        ours,
        reference,
        ratio: "—".into(),
        target: String::new(),
    }
}

/// The wake-up latency target: p50 and p99 at most this many times cyclictest's.
pub const LATENCY_LIMIT: f64 = 1.1;

/// Wake-up latency and compute rows of one load case: armd against cyclictest (if run).
pub fn latency_rows(case: &str, armd: &Summary, cyc: Option<&Summary>) -> Vec<Row> {
    let mut rows = Vec::new();
    let lat = [
        ("wake-up p50", armd.lat_p50, cyc.map(|c| c.lat_p50)),
        ("wake-up p99", armd.lat_p99, cyc.map(|c| c.lat_p99)),
        ("wake-up p99.9", armd.lat_p999, cyc.map(|c| c.lat_p999)),
        ("wake-up max", armd.lat_max, cyc.map(|c| c.lat_max)),
    ];
    for (metric, ours, reference) in lat {
        let mut r = row(case, metric, fmt_ns(ours), "—".into());
        if let Some(v) = reference {
            r.reference = format!("{} (cyclictest)", fmt_ns(v));
            r.ratio = ratio(ours as f64, v as f64);
            if matches!(metric, "wake-up p50" | "wake-up p99") {
                let pass = ours as f64 <= LATENCY_LIMIT * v as f64;
                r.target = format!("≤ {LATENCY_LIMIT}× {}", verdict(pass));
            }
        }
        rows.push(r);
    }
    let mut r = row(
        case,
        "overruns /min",
        format!("{:.1}", armd.overruns_per_min),
        "—".into(),
    );
    if let Some(c) = cyc {
        r.reference = format!(
            "{:.1} (cyclictest, skipped by late wakes)",
            c.overruns_per_min
        );
        r.ratio = ratio(armd.overruns_per_min, c.overruns_per_min);
    }
    rows.push(r);
    rows.push(row(case, "cycle p50", fmt_ns(armd.cycle_p50), "—".into()));
    rows.push(target_row(case, "cycle p99", armd.cycle_p99, 20_000));
    rows
}

/// A compute-time row against an absolute target (ns).
fn target_row(case: &str, metric: &str, ours: u64, target: u64) -> Row {
    let mut r = row(
        case,
        metric,
        fmt_ns(ours),
        format!("{} (target)", fmt_ns(target)),
    );
    r.ratio = ratio(ours as f64, target as f64);
    r.target = format!("< {} {}", fmt_ns(target), verdict(ours < target));
    r
}

/// p99 of wake-up latency and compute time of `case` against the one-monitor figures;
/// `limit` is the allowed ratio, if there is a target.
pub fn scaling_rows(case: &str, s: &Summary, one: &Summary, limit: Option<f64>) -> Vec<Row> {
    let pairs = [
        ("wake-up p99", s.lat_p99, one.lat_p99),
        ("cycle p99", s.cycle_p99, one.cycle_p99),
    ];
    pairs
        .into_iter()
        .map(|(metric, ours, base)| {
            let mut r = row(
                case,
                metric,
                fmt_ns(ours),
                format!("{} (1 monitor)", fmt_ns(base)),
            );
            r.ratio = ratio(ours as f64, base as f64);
            if let Some(l) = limit {
                let pass = ours as f64 <= l * base as f64;
                r.target = format!("≤ {l}× {}", verdict(pass));
            }
            r
        })
        .collect()
}

/// The serial path (armd on arm-vdev's pseudo-terminal) against the built-in simulator:
/// wake-up latency, compute time and overruns, then how much longer the cycle is (inside
/// it the serial plant's read and write system calls take the place of the simulator's
/// RK4 step).
pub fn serial_rows(serial: &Summary, sim: &Summary) -> Vec<Row> {
    const CASE: &str = "serial (pty)";
    let reference = |v: String| format!("{v} (sim, built-in)");
    let pairs = [
        ("wake-up p50", serial.lat_p50, sim.lat_p50),
        ("wake-up p99", serial.lat_p99, sim.lat_p99),
        ("wake-up max", serial.lat_max, sim.lat_max),
        ("cycle p50", serial.cycle_p50, sim.cycle_p50),
        ("cycle p99", serial.cycle_p99, sim.cycle_p99),
    ];
    let mut rows: Vec<Row> = pairs
        .into_iter()
        .map(|(metric, ours, base)| {
            let mut r = row(CASE, metric, fmt_ns(ours), reference(fmt_ns(base)));
            r.ratio = ratio(ours as f64, base as f64);
            r
        })
        .collect();
    let mut r = row(
        CASE,
        "overruns /min",
        format!("{:.1}", serial.overruns_per_min),
        reference(format!("{:.1}", sim.overruns_per_min)),
    );
    r.ratio = ratio(serial.overruns_per_min, sim.overruns_per_min);
    rows.push(r);
    for (metric, ours, base) in [
        ("cycle p50 Δ", serial.cycle_p50, sim.cycle_p50),
        ("cycle p99 Δ", serial.cycle_p99, sim.cycle_p99),
    ] {
        let why = "serial − sim (pty I/O vs RK4 step)".to_string();
        rows.push(row(CASE, metric, fmt_delta(ours, base), why));
    }
    rows
}

/// A resource row against an upper bound, with a reference figure `(value, who)` if there
/// is one (else the bound stands in the reference column).
pub fn resource_row(
    case: &str,
    metric: &str,
    ours: f64,
    reference: Option<(f64, &str)>,
    limit: f64,
    unit: &str,
) -> Row {
    let (value, who) = reference.unwrap_or((limit, "target"));
    let mut r = row(
        case,
        metric,
        format!("{ours:.2} {unit}"),
        format!("{value:.2} {unit} ({who})"),
    );
    r.ratio = ratio(ours, value);
    r.target = format!("< {limit} {unit} {}", verdict(ours < limit));
    r
}

/// The table as aligned plain text.
pub fn text(rows: &[Row]) -> String {
    let mut w = HEADER.map(|h| h.chars().count());
    for r in rows {
        for (i, c) in r.cells().iter().enumerate() {
            w[i] = w[i].max(c.chars().count());
        }
    }
    let line = |cells: [&str; 6]| {
        let parts: Vec<String> = cells
            .iter()
            .zip(w)
            .map(|(c, w)| format!("{c:<w$}"))
            .collect();
        parts.join("  ").trim_end().to_string() + "\n"
    };
    let mut out = line(HEADER);
    let rule: Vec<String> = w.iter().map(|&n| "-".repeat(n)).collect();
    out += &(rule.join("  ") + "\n");
    for r in rows {
        out += &line(r.cells());
    }
    out
}

/// The table as Markdown.
pub fn markdown(rows: &[Row]) -> String {
    let line = |cells: [&str; 6]| format!("| {} |\n", cells.join(" | "));
    let mut out = line(HEADER);
    out += "|---|---|---:|---:|---:|---|\n";
    for r in rows {
        out += &line(r.cells());
    }
    out
}
