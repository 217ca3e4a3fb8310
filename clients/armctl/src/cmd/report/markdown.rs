//! The text of `report.md`: each experiment's command line, figures, CSV and numbers, and
//! for the step rows the report's measured values beside the model's and what differs.

use super::experiments::{Kind, TableRow, TABLE_2_1};
use super::live::LiveRow;
use super::{sim_output, Outcome};
use armd_core::metrics::{StepMetrics, TrackingMetrics};
use std::fmt::Write;

pub(super) fn render(outcomes: &[Outcome]) -> String {
    let mut md = String::new();
    let w = &mut md;
    intro(w, outcomes);
    let of = |k: fn(&Kind) -> bool| outcomes.iter().filter(move |o| k(&o.exp.kind));
    section(
        w,
        "1. Natural response, torque off (Fig. 2.2)",
        "The law `off`: the daemon stays disabled (zero torque) and the arm moves under \
         gravity and friction alone, from rest. Nothing is tracked: the \"desired\" curves \
         are the disabled daemon's setpoint, which follows the measured pose.",
    );
    for o in of(|k| *k == Kind::Natural) {
        experiment(w, o);
        let end = o.samples.last().map(|s| s.q).unwrap_or(o.q0);
        let _ = writeln!(
            w,
            "After {:.0} s: θ = ({:.4}, {:.4}, {:.4}) rad; hanging at rest is (0, π, π/2) = \
             (0, 3.1416, 1.5708).\n",
            o.args.duration.unwrap_or(0.0),
            end[0],
            end[1],
            end[2]
        );
        if let Some(LiveRow::Ran(live)) = &o.live {
            let end = live.last().map_or(o.q0, |s| s.q);
            let _ = writeln!(
                w,
                "Live, after {:.0} s: θ = ({:.4}, {:.4}, {:.4}) rad.\n",
                live.last().map_or(0.0, |s| s.t_s),
                end[0],
                end[1],
                end[2]
            );
        }
    }
    steps(w, &of(|k| matches!(k, Kind::Step(_))).collect::<Vec<_>>());
    section(
        w,
        "3. Cubic trajectory, PID + feed-forward (Fig. 3.1–3.3)",
        "The report's cubic, +0.5 rad in 1 s and back at 2 s on every joint, tracked with \
         pid-ff (τ += J θ̈d). The second figure is the desired θ̇ of the report's Fig. \
         3.1–3.3 (the first half, the second half and the whole), with the velocity \
         estimate the controller used; its data are the CSV's `qd_des1..3` and `qd1..3` columns.",
    );
    for o in of(|k| *k == Kind::Cubic) {
        experiment(w, o);
        tracking(w, o);
    }
    section(
        w,
        "4. Circle and figure-eight, PID + feed-forward (Fig. 4.1–4.4)",
        "The report's Cartesian paths through inverse kinematics, from rest at the path's \
         start (a lead-in joins the path), as x–z plots of the desired and the simulated \
         tip. The desired θ̇ and θ̈ of the report's Fig. 4.1 and 4.2 are the CSVs' \
         `qd_des1..3` and `qdd_des1..3` columns; Fig. 4.3 and 4.4 are long-exposure \
         photographs of the real arm.",
    );
    for o in of(|k| *k == Kind::Path) {
        experiment(w, o);
        tracking(w, o);
    }
    md
}

fn intro(w: &mut String, outcomes: &[Outcome]) {
    let _ = writeln!(
        w,
        "# The lab report, reproduced on the simulated arm\n\n\
         Written by `armctl report` (armctl {}). Every experiment of the lab report \
         (shared/seed/000_765e0b007649882c.txt) ran offline: the daemon's control cycle \
         against the report's model, in lockstep (`armctl sim`). Configuration: the shipped \
         defaults (config/armd.toml), or the file a line gives with `--config`. Each command below, \
         run in this directory, writes again the CSV and the figure beside it; a CSV has one \
         row per control period (1 kHz), the first at t = 0 at the start pose `--q0`.\n",
        env!("CARGO_PKG_VERSION")
    );
    live_intro(w, outcomes);
    let _ = writeln!(w, "## Safety settings changed\n");
    let raised: Vec<&Outcome> = outcomes.iter().filter(|o| o.raised.is_some()).collect();
    if raised.is_empty() {
        let _ = writeln!(
            w,
            "None: every experiment ran on its configuration's limits.\n"
        );
    }
    for o in raised {
        let r = o.raised.as_ref().expect("filtered");
        let _ = writeln!(
            w,
            "- {}: on the configured limits, {}. `limits.qd_max_rad_s` raised from \
             {} to {} rad/s for this experiment only (its peak speeds are {} rad/s; the \
             limit is the peak plus 10 %, rounded up), in `{}`.",
            o.exp.title,
            r.fault,
            list(&r.configured, 0),
            list(&r.raised, 0),
            list(&r.peak, 2),
            r.file
        );
    }
    if outcomes.iter().any(|o| o.raised.is_some()) {
        let _ = writeln!(
            w,
            "\nThe shipped limits (14, 15 and 19 rad/s) are the fastest motion the torque limit allows over the \
             largest accepted step (docs/daemon.md, \"Speed limits\"); the undamped rows \
             exceed them on the model, whose only damping is viscous friction.\n"
        );
    }
}

/// With `--live`: what ran on the daemon, and each experiment skipped and why.
fn live_intro(w: &mut String, outcomes: &[Outcome]) {
    if outcomes.iter().all(|o| o.live.is_none()) {
        return;
    }
    let _ = writeln!(
        w,
        "## Live runs\n\n\
         `armctl report --live` also ran the experiments through the running daemon, \
         its soft limits and e-stop in force, recording its state stream: each such \
         experiment has a second figure and CSV, `NAME-live.png` and `NAME-live.csv` (the \
         same columns, the first row at the experiment's start), and the step rows a live \
         column, the tracking experiments their errors beside the model's. The arm reached \
         each start pose by a move; the daemon took the three joints' steps in consecutive \
         cycles (offline: in one), and the tracking experiments' trajectories through its \
         trajectory buffer, streamed ahead as `arm-traj` streams them, planned from the pose \
         it held and checked against its published limits. The daemon's controller and \
         gains were restored at the end.\n"
    );
    for o in outcomes {
        if let Some(LiveRow::Skipped(why)) = &o.live {
            let _ = writeln!(w, "- {}: not run live: {why}.", o.exp.title);
        }
    }
    let _ = writeln!(w);
}

fn list(v: &[f64; 3], digits: usize) -> String {
    format!("[{:.digits$}, {:.digits$}, {:.digits$}]", v[0], v[1], v[2])
}

fn section(w: &mut String, title: &str, text: &str) {
    let _ = writeln!(w, "## {title}\n\n{text}\n");
}

/// Heading, command line, figures and CSV of one experiment.
fn experiment(w: &mut String, o: &Outcome) {
    let name = &o.exp.name;
    let _ = writeln!(
        w,
        "### {}\n\n```sh\n{}\n```\n",
        o.exp.title,
        o.exp.command_line()
    );
    let _ = writeln!(w, "![{}]({name}.png)\n", o.exp.title);
    for fig in &o.extra_figures {
        let _ = writeln!(w, "![{} (desired θ̇)]({fig})\n", o.exp.title);
    }
    let _ = writeln!(w, "Data: [`{name}.csv`]({name}.csv).\n");
    match &o.live {
        Some(LiveRow::Ran(_)) => {
            let _ = writeln!(
                w,
                "Live, through the running daemon:\n\n![{} (live)]({name}-live.png)\n\n\
                 Data: [`{name}-live.csv`]({name}-live.csv).\n",
                o.exp.title
            );
        }
        Some(LiveRow::Skipped(why)) => {
            let _ = writeln!(w, "Live: not run: {why}.\n");
        }
        None => {}
    }
}

/// The tracking errors of the model and, with `--live`, of the daemon beside them, by the
/// same function (`armctl sim --metrics`'s).
fn tracking(w: &mut String, o: &Outcome) {
    let model = sim_output::tracking(&o.kin, &o.samples);
    let live = match &o.live {
        Some(LiveRow::Ran(samples)) => Some(sim_output::tracking(&o.kin, samples)),
        _ => None,
    };
    let (head, rule) = match live {
        Some(_) => (
            "| tracking error | RMS model | RMS live | max model | max live |",
            "|---|---:|---:|---:|---:|",
        ),
        None => ("| tracking error | RMS | max |", "|---|---:|---:|"),
    };
    let _ = writeln!(w, "{head}\n{rule}");
    let rows: [(&str, Metric2); 2] = [
        ("joint (rad)", |m| (m.rms_joint_rad, m.max_joint_rad)),
        ("Cartesian (in)", |m| {
            (m.rms_cartesian_in, m.max_cartesian_in)
        }),
    ];
    for (what, f) in rows {
        let (rms, max) = f(&model);
        let _ = match live.as_ref().map(f) {
            Some((l_rms, l_max)) => writeln!(
                w,
                "| {what} | {rms:.6} | {l_rms:.6} | {max:.6} | {l_max:.6} |"
            ),
            None => writeln!(w, "| {what} | {rms:.6} | {max:.6} |"),
        };
    }
    let _ = writeln!(w);
}

/// A tracking error's RMS and max.
type Metric2 = fn(&TrackingMetrics) -> (f64, f64);

/// Table 2.1 beside the model, then each row's command, figure and reading.
fn steps(w: &mut String, rows: &[&Outcome]) {
    section(
        w,
        "2. Step responses (Table 2.1)",
        "Each row of the report's Table 2.1: a 0.5 rad step on every joint from rest at \
         (0, 0, 0) (pd, or pid where Ki > 0). \"measured\" is the report's real arm, typed in \
         from its Table 2.1; \"model\" is this simulation, per joint θ1 / θ2 / θ3. Rise time \
         10–90 %, overshoot past the settled value, steady-state error in percent of the \
         step (`armctl sim --metrics`, MATLAB's stepinfo conventions).",
    );
    let _ = writeln!(
        w,
        "| row | Kp | Kd | Ki | rise (ms) measured | rise (ms) model | overshoot (%) measured \
         | overshoot (%) model | steady-state error (%) measured | steady-state error (%) model |\n\
         |---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    let tables: Vec<Vec<StepMetrics>> = rows
        .iter()
        .map(|o| sim_output::step_table(&o.args, o.q0, &o.samples))
        .collect();
    for (o, m) in rows.iter().zip(&tables) {
        let Kind::Step(i) = o.exp.kind else { continue };
        let r = &TABLE_2_1[i];
        let cells = |f, scale, digits| cells(m, f, scale, digits);
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {:.0} | {} | {:.2} | {} | {:.2} | {} |",
            i + 1,
            r.kp,
            r.kd,
            r.ki,
            r.rise_s * 1e3,
            cells(|s| s.rise_time_s, 1e3, 1),
            r.overshoot_pct,
            cells(|s| s.overshoot_pct, 1.0, 2),
            r.sse_pct,
            cells(|s| s.steady_state_error_pct, 1.0, 2),
        );
    }
    let _ = writeln!(w);
    live_steps(w, rows, &tables);
    for (o, m) in rows.iter().zip(&tables) {
        let Kind::Step(i) = o.exp.kind else { continue };
        experiment(w, o);
        let _ = writeln!(w, "{}\n", reading(&TABLE_2_1[i], m));
        if let Some(r) = &o.raised {
            let _ = writeln!(
                w,
                "**Speed limit raised** for this row: `limits.qd_max_rad_s` {} → {} rad/s \
                 (`{}`): on the configured limits, {}.\n",
                list(&r.configured, 0),
                list(&r.raised, 0),
                r.file,
                r.fault
            );
        }
    }
}

/// One of a joint's step metrics.
type Metric = fn(&StepMetrics) -> Option<f64>;

/// One metric of every joint, "θ1 / θ2 / θ3".
fn cells(m: &[StepMetrics], f: Metric, scale: f64, digits: usize) -> String {
    let v: Vec<String> = m
        .iter()
        .map(|s| f(s).map_or("-".into(), |v| format!("{:.digits$}", v * scale)))
        .collect();
    v.join(" / ")
}

/// With `--live`: the daemon's step metrics beside the model's, or why a row did not run.
fn live_steps(w: &mut String, rows: &[&Outcome], model: &[Vec<StepMetrics>]) {
    if rows.iter().all(|o| o.live.is_none()) {
        return;
    }
    let _ = writeln!(
        w,
        "Live, through the running daemon, beside the model (per joint θ1 / θ2 / θ3):\n\n\
         | row | rise (ms) model | rise (ms) live | overshoot (%) model | overshoot (%) live \
         | steady-state error (%) model | steady-state error (%) live |\n\
         |---:|---:|---:|---:|---:|---:|---:|"
    );
    for (o, m) in rows.iter().zip(model) {
        let Kind::Step(i) = o.exp.kind else { continue };
        let live = match &o.live {
            Some(LiveRow::Ran(samples)) => sim_output::step_table(&o.args, o.q0, samples),
            Some(LiveRow::Skipped(_)) => {
                let _ = writeln!(w, "| {} | skipped (see Live runs) ||||||", i + 1);
                continue;
            }
            None => continue,
        };
        let mut line = format!("| {} ", i + 1);
        let metrics: [(Metric, f64, usize); 3] = [
            (|s| s.rise_time_s, 1e3, 1),
            (|s| s.overshoot_pct, 1.0, 2),
            (|s| s.steady_state_error_pct, 1.0, 2),
        ];
        for (f, scale, digits) in metrics {
            let _ = write!(
                line,
                "| {} | {} ",
                cells(m, f, scale, digits),
                cells(&live, f, scale, digits)
            );
        }
        let _ = writeln!(w, "{line}|");
    }
    let _ = writeln!(w);
}

/// The model's range of a metric over the joints that have it.
fn range(m: &[StepMetrics], f: fn(&StepMetrics) -> Option<f64>) -> Option<(f64, f64)> {
    let v: Vec<f64> = m.iter().filter_map(f).collect();
    let lo = v.iter().copied().reduce(f64::min)?;
    Some((lo, v.iter().copied().fold(lo, f64::max)))
}

/// What the difference between the real arm and the model says, one sentence a metric.
fn reading(r: &TableRow, m: &[StepMetrics]) -> String {
    let mut text = Vec::new();
    if let Some((lo, hi)) = range(m, |s| s.rise_time_s) {
        let (lo, hi, meas) = (lo * 1e3, hi * 1e3, r.rise_s * 1e3);
        let ratio = meas / ((lo + hi) / 2.0);
        text.push(if ratio > 1.5 {
            format!(
                "The real arm rises in {meas:.0} ms, {ratio:.1}× the model's {lo:.0}–{hi:.0} ms: \
                 it has friction (Coulomb, the gearbox) and actuator dynamics (amplifier, \
                 motor) that the model lacks; `armctl identify` fits the arm's own \
                 parameters from a logged run (docs/identification.md), and `armctl sim \
                 --config` with them checks the difference again."
            )
        } else if ratio < 1.0 / 1.5 {
            format!("The model rises slower ({lo:.0}–{hi:.0} ms) than the real arm ({meas:.0} ms).")
        } else {
            format!("Rise times agree within a factor 1.5 ({meas:.0} ms measured, {lo:.0}–{hi:.0} ms model).")
        });
    }
    if let Some((lo, hi)) = range(m, |s| s.overshoot_pct) {
        let meas = r.overshoot_pct;
        text.push(if hi > meas + 5.0 {
            format!(
                "The model overshoots by up to {hi:.0} % against the measured {meas:.2} %: \
                 with Kd = {} only its viscous friction damps the motion, while the real arm \
                 loses more energy to friction the model does not have.",
                r.kd
            )
        } else if meas > hi + 5.0 {
            format!("The real arm overshoots more ({meas:.2} % against {lo:.2}–{hi:.2} %).")
        } else {
            format!(
                "Overshoot agrees within 5 points ({meas:.2} % measured, {lo:.2}–{hi:.2} % model)."
            )
        });
    }
    if let Some((lo, hi)) = range(m, |s| s.steady_state_error_pct) {
        let meas = r.sse_pct;
        text.push(if meas > hi + 0.2 {
            format!(
                "The real arm stops {meas:.2} % short against the model's {lo:.2}–{hi:.2} % \
                 (gravity against Kp, and the integral where Ki > 0): what remains is \
                 friction holding the real arm (stiction), absent from the model."
            )
        } else if meas < lo - 0.2 {
            format!(
                "The model keeps more error ({lo:.2}–{hi:.2} %) than the real arm ({meas:.2} %): \
                 its gravity terms p4, p5 may be heavier than the arm's, which `armctl \
                 identify` checks."
            )
        } else if meas > hi || meas < lo {
            format!(
                "Steady-state errors agree within 0.2 points ({meas:.2} % measured, \
                 {lo:.2}–{hi:.2} % model)."
            )
        } else {
            format!(
                "The measured steady-state error ({meas:.2} %) lies within the model's spread \
                 over the joints ({lo:.2}–{hi:.2} %)."
            )
        });
    }
    // An undamped row is still oscillating at the end of the window: its "settled" value is
    // the mean of the last 5 % of samples, not a rest.
    if m.iter().any(|s| s.settling_time_s.is_none()) {
        text.push(
            "The model has not settled within the window on every joint, so its steady-state \
             error is that of an ongoing oscillation."
                .to_string(),
        );
    }
    text.join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joints(rise_s: f64, overshoot_pct: f64, sse_pct: f64, settled: bool) -> [StepMetrics; 3] {
        std::array::from_fn(|j| StepMetrics {
            joint: j + 1,
            rise_time_s: Some(rise_s),
            overshoot_pct: Some(overshoot_pct),
            steady_state_error_pct: Some(sse_pct),
            settling_time_s: settled.then_some(0.3),
        })
    }

    #[test]
    fn a_real_arm_slower_than_the_model_points_to_identification() {
        // Row 4 (Kp 60, Kd 2) measured 0.22 s; a model rising in 55 ms is 4× faster.
        let text = reading(&TABLE_2_1[3], &joints(0.055, 0.0, 1.41, true));
        assert!(
            text.contains("rises in 220 ms, 4.0× the model's 55–55 ms"),
            "{text}"
        );
        assert!(text.contains("`armctl identify`"), "{text}");
        assert!(text.contains("Overshoot agrees"), "{text}");
        assert!(text.contains("lies within the model's spread"), "{text}");
        assert!(!text.contains("not settled"), "{text}");
    }

    #[test]
    fn an_undamped_model_overshooting_and_still_oscillating_says_so() {
        // Row 1 (Kd = 0) measured 22.05 % overshoot.
        let text = reading(&TABLE_2_1[0], &joints(0.04, 150.0, 6.0, false));
        assert!(
            text.contains("overshoots by up to 150 % against the measured 22.05 %"),
            "{text}"
        );
        assert!(text.contains("Kd = 0"), "{text}");
        assert!(
            text.contains("The model keeps more error (6.00–6.00 %)"),
            "{text}"
        );
        assert!(text.contains("has not settled"), "{text}");
    }
}
