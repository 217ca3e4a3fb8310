//! The `## Motion` section: three tables (cost, move times, stops) and the medians.

use super::cost::{Costs, Times};
use super::moves::{MoveCase, OLD_S};
use super::stops::{StopCase, StopFigures};
use armd_core::supervisor::Limits;
use armd_core::Joints;
use std::fmt::Write;

/// Ruckig's published figure: the data of the README's benchmark plot
/// (pantor/ruckig, test/benchmark_plot.py), single thread, Intel i7-8700K @ 3.70 GHz.
const PUBLISHED: &str = "Ruckig's published 3-DoF mean: 5.8 µs (worst 73 µs) on an i7-8700K \
    (pantor/ruckig test/benchmark_plot.py, the data of the README's benchmark figure; 8.0 µs \
    in another version of that file); issue #25 quotes about 3.5 µs";

pub struct Inputs<'a> {
    pub machine: String,
    pub load_end: String,
    pub took_s: f64,
    pub limits: &'a Limits,
    pub costs: &'a Costs,
    pub named: &'a [MoveCase],
    pub random: &'a [MoveCase],
    pub stops: &'a [StopCase],
}

pub fn section(i: &Inputs) -> String {
    let m = &i.limits.motion;
    let mut s = String::new();
    let _ = write!(
        s,
        "## Motion: the jerk-limited generator (#25)\n\n\
         `cargo bench -p armd-benches --bench motion` (benches/motion/; its own target, \
         whose printed section this is: it replaces only this section, and a suite run \
         keeps it). One run, release build, {:.0} s; {}; load average at end {}. The \
         shipped limits (`Limits::from_config(&Config::default()).motion`): q̇ {}, q̈ {}, \
         q⃛ {}. How it is measured: docs/performance.md, \"Motion\".\n\n",
        i.took_s,
        i.machine,
        i.load_end,
        triple(&m.qd, "rad/s"),
        triple(&m.qdd, "rad/s²"),
        triple(&m.qddd, "rad/s³"),
    );
    cost_table(&mut s, i.costs);
    moves_table(&mut s, i.named, i.random);
    stops_table(&mut s, i.stops);
    s
}

fn triple(v: &Joints, unit: &str) -> String {
    format!("({}, {}, {}) {unit}", v[0], v[1], v[2])
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

fn cost_table(s: &mut String, c: &Costs) {
    let row = |s: &mut String, what: &str, t: &Times| {
        let _ = writeln!(
            s,
            "| {what} | {} | {:.2} | {:.2} | {:.1} | {:.2} |",
            t.calls(),
            t.at(0.5),
            t.at(0.99),
            t.max(),
            t.mean()
        );
    };
    s.push_str(
        "| call, 3 DoF (µs) | calls | p50 | p99 | max | mean |\n|---|---:|---:|---:|---:|---:|\n",
    );
    row(
        s,
        "`Generator::to_rest`, random moving state → rest at a random pose (rsruckig 3.0.1)",
        &c.to_rest,
    );
    row(
        s,
        "`Generator::to_velocity` to zero: the stop, from the same states",
        &c.to_velocity,
    );
    row(
        s,
        "`Motion::eval` at a random time of those 20 000 different moves (cold caches)",
        &c.eval,
    );
    row(
        s,
        "`Supervisor::desired()`, every Moving cycle of time-optimal moves (one motion: warm)",
        &c.desired,
    );
    row(
        s,
        "`Supervisor::move_joint` from rest (plan + limit and overshoot checks)",
        &c.move_joint,
    );
    match &c.reference {
        Some((rest, stop)) => {
            let v = &c.reference_version;
            row(
                s,
                &format!(
                    "reference: C++ Ruckig {v} (pip), to rest, its own `calculation_duration`"
                ),
                rest,
            );
            row(
                s,
                &format!("reference: C++ Ruckig {v} (pip), the stop (velocity interface)"),
                stop,
            );
        }
        None => s.push_str("| reference: C++ Ruckig (pip `ruckig`) | not installed | | | | |\n"),
    }
    row(
        s,
        "the clock alone (`Instant::now` twice), included in every row above but the C++ ones",
        &c.clock,
    );
    let _ = writeln!(s);
    let (p50, mean) = (c.to_rest.at(0.5), c.to_rest.mean());
    let _ = write!(
        s,
        "Plans the generator refused: {} of the moves, {} of the stops. rsruckig \
         `to_rest`: p50 {p50:.2} µs, mean {mean:.2} µs",
        c.failed.0, c.failed.1
    );
    if let Some((rest, stop)) = &c.reference {
        let _ = write!(
            s,
            "; ÷ the C++ Ruckig's on this machine: p50 {:.2}× ({:.2} µs), mean {:.2}×; \
             the stop p50 {:.2}× ({:.2} µs against {:.2} µs)",
            p50 / rest.at(0.5),
            rest.at(0.5),
            mean / rest.mean(),
            c.to_velocity.at(0.5) / stop.at(0.5),
            c.to_velocity.at(0.5),
            stop.at(0.5)
        );
    }
    let _ = writeln!(
        s,
        ". {PUBLISHED}: our p50 is {:.2}× the 5.8 µs, {:.2}× the 3.5 µs. The means and \
         maxima include the times the process was preempted (see the load average): the \
         p50s compare. The p99 of a whole Moving cycle's `desired()` is {:.3} % of the \
         1 ms period.\n",
        p50 / 5.8,
        p50 / 3.5,
        c.desired.at(0.99) / 10.0
    );
}

fn moves_table(s: &mut String, named: &[MoveCase], random: &[MoveCase]) {
    s.push_str(
        "| move, from rest to rest | largest Δq | time-optimal | quintic at the q̇ limit | \
         quintic at the q̇, q̈, q⃛ limits | optimal ÷ 2 s | ÷ quintic (q̇) | ÷ quintic (q̇, q̈, q⃛) |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    let row = |s: &mut String, c: &MoveCase| {
        let _ = writeln!(
            s,
            "| {} | {:.2} rad | {:.3} s | {:.3} s | {:.3} s | {:.2}× | {:.2}× | {:.2}× |",
            c.name,
            c.largest_rad,
            c.optimal_s,
            c.quintic_qd_s,
            c.quintic_all_s,
            c.optimal_s / OLD_S,
            c.optimal_s / c.quintic_qd_s,
            c.optimal_s / c.quintic_all_s
        );
    };
    for c in named {
        row(s, c);
    }
    let med = |f: &dyn Fn(&MoveCase) -> f64| median(random.iter().map(f).collect());
    let _ = writeln!(
        s,
        "| {} random pairs within the soft limits, medians | {:.2} rad | {:.3} s | {:.3} s | \
         {:.3} s | {:.2}× | {:.2}× | {:.2}× |\n",
        random.len(),
        med(&|c| c.largest_rad),
        med(&|c| c.optimal_s),
        med(&|c| c.quintic_qd_s),
        med(&|c| c.quintic_all_s),
        med(&|c| c.optimal_s / OLD_S),
        med(&|c| c.optimal_s / c.quintic_qd_s),
        med(&|c| c.optimal_s / c.quintic_all_s),
    );
    let range = |f: &dyn Fn(&MoveCase) -> f64| {
        let v: Vec<f64> = random.iter().map(f).collect();
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(0.0, f64::max);
        format!("{lo:.2}–{hi:.2}×")
    };
    let _ = writeln!(
        s,
        "Ratios are medians of the per-move ratios. Over the random pairs: optimal ÷ 2 s \
         {}, ÷ quintic (q̇) {}, ÷ quintic (q̇, q̈, q⃛) {}. 2 s: `armctl step --move-duration`'s \
         default and `armctl move`'s help example (`armctl move` itself always needed \
         `--duration`; the report's moves took 3 s). A rest-to-rest quintic peaks at \
         1.875·Δq/T, 5.77·Δq/T² and 60·Δq/T³; the shortest one within the speed limit \
         alone often breaks the acceleration or jerk limit; only the last column is a \
         quintic the generator's limits allow.\n",
        range(&|c| c.optimal_s / OLD_S),
        range(&|c| c.optimal_s / c.quintic_qd_s),
        range(&|c| c.optimal_s / c.quintic_all_s),
    );
}

fn stops_table(s: &mut String, stops: &[StopCase]) {
    s.push_str(
        "| stop from (largest \\|q̇\\|) | | time | distance | peak \\|q̈\\| | peak \\|q⃛\\| | \
         peak \\|Δq̈\\|/Δt at 1 kHz | after ÷ before: time, peak q⃛ (1 kHz) |\n\
         |---|---|---:|---:|---:|---:|---:|---|\n",
    );
    let figures = |f: &StopFigures| {
        format!(
            "{:.3} s | {:.3} rad | {:.1} rad/s² | {:.0} rad/s³ | {:.0} rad/s³",
            f.time_s, f.distance_rad, f.peak_acc, f.peak_jerk, f.peak_jerk_1khz
        )
    };
    for c in stops {
        let _ = writeln!(
            s,
            "| {} ({:.2} rad/s) | before: quintic | {} | |",
            c.name,
            c.speed,
            figures(&c.before)
        );
        let _ = writeln!(
            s,
            "| | after: jerk-limited | {} | {:.2}×, {:.2}× |",
            figures(&c.after),
            c.after.time_s / c.before.time_s,
            c.after.peak_jerk_1khz / c.before.peak_jerk_1khz
        );
    }
    let full: Vec<&StopCase> = stops
        .iter()
        .filter(|c| c.name.starts_with("full"))
        .collect();
    let paths: Vec<&StopCase> = stops
        .iter()
        .filter(|c| !c.name.starts_with("full"))
        .collect();
    let _ = writeln!(s);
    for (what, set) in [
        ("from full speed", &full),
        ("from the report's paths", &paths),
    ] {
        let med = |f: &dyn Fn(&StopCase) -> f64| median(set.iter().map(|c| f(c)).collect());
        let _ = writeln!(
            s,
            "Medians over the {} stops {what}, after ÷ before: time {:.2}×, distance \
             {:.2}×, peak \\|q̈\\| {:.2}×, peak \\|q⃛\\| {:.2}× (analytic/commanded), {:.2}× \
             (1 kHz).\n",
            set.len(),
            med(&|c| c.after.time_s / c.before.time_s),
            med(&|c| c.after.distance_rad / c.before.distance_rad),
            med(&|c| c.after.peak_acc / c.before.peak_acc),
            med(&|c| c.after.peak_jerk / c.before.peak_jerk),
            med(&|c| c.after.peak_jerk_1khz / c.before.peak_jerk_1khz),
        );
    }
    let _ = writeln!(
        s,
        "Before: the quintic of `stop_segment` (ef299fe^), re-implemented in \
         benches/motion/before.rs, peaks analytic (q̈ a cubic, q⃛ a quadratic in time); \
         after: `Generator::to_velocity` to zero, what `plan_stop` runs, its commanded jerk \
         sampled every 10 µs. Both without the soft-limit clamp (each ends on a limit it \
         would cross, which changes the shape): from full speed, at the middle of the range, \
         the old stop ran past a soft limit, so in practice it ended on the limit (the \
         same T to a nearer target). 1 kHz: |Δq̈| between consecutive cycles ÷ 1 ms, from \
         the stop's start to a cycle after its end."
    );
}
