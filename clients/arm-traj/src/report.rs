//! The run's measurements and the final report: a table, or one JSON object.

use armd_core::metrics::{step_metrics, StepMetrics, TrackingAccumulator, TrackingMetrics};
use armd_core::model::Kinematics;
use armd_core::Joints;
use armd_ipc_types::State;
use armd_plan::build::StepInfo;
use armd_plan::stream::Stats;
use armd_plan::{Plan, Prediction};
use serde_json::{json, Value};

/// Tracking errors of one phase, with its sample count.
#[derive(Debug, Clone, Copy, Default)]
pub struct Acc {
    acc: TrackingAccumulator,
    pub samples: u64,
}

impl Acc {
    fn add(&mut self, kin: &Kinematics, s: &State) {
        self.acc
            .add(kin, &Joints::from(s.q), &Joints::from(s.q_des));
        self.samples += 1;
    }

    pub fn metrics(&self) -> TrackingMetrics {
        self.acc.finish()
    }
}

/// What a run measured, from the daemon's state samples.
pub struct Run {
    kin: Kinematics,
    lead_s: f64,
    step: Option<StepInfo>,
    /// Samples during the lead-in, and of the motion proper after it.
    pub lead: Acc,
    pub path: Acc,
    /// What the daemon did with the stream (points, refusals, underruns, …).
    pub stats: Stats,
    step_t: Vec<f64>,
    step_q: Vec<[f64; 3]>,
    pub failure: Option<anyhow::Error>,
}

impl Run {
    pub fn new(plan: &Plan, kin: Kinematics) -> Self {
        Self {
            kin,
            lead_s: plan.lead_s,
            step: plan.step,
            lead: Acc::default(),
            path: Acc::default(),
            stats: Stats::default(),
            step_t: Vec::new(),
            step_q: Vec::new(),
            failure: None,
        }
    }

    /// One state sample of the cycle at trajectory time `t`.
    pub fn add(&mut self, s: &State, t: f64) {
        if t < self.lead_s {
            self.lead.add(&self.kin, s);
        } else {
            self.path.add(&self.kin, s);
        }
        if self.step.is_some() {
            self.step_t.push(t);
            self.step_q.push(s.q);
        }
    }

    fn step_table(&self) -> Vec<StepMetrics> {
        let Some(info) = self.step else {
            return Vec::new();
        };
        (0..3)
            .filter(|&j| info.joints[j])
            .map(|j| {
                let y: Vec<f64> = self.step_q.iter().map(|q| q[j]).collect();
                step_metrics(j + 1, &self.step_t, &y, info.from[j], info.to[j])
            })
            .collect()
    }
}

fn tracking_json(m: &TrackingMetrics) -> Value {
    json!({
        "rms_cartesian_in": m.rms_cartesian_in,
        "max_cartesian_in": m.max_cartesian_in,
        "rms_joint_rad": m.rms_joint_rad,
        "max_joint_rad": m.max_joint_rad,
    })
}

/// The report as one JSON object. The top-level metrics are those of the motion proper
/// (after the lead-in), comparable with `armctl sim` started on the trajectory.
pub fn json(plan: &Plan, run: &Run, predicted: Option<&Prediction>) -> Value {
    let m = run.path.metrics();
    let lead = (run.lead.samples > 0).then(|| tracking_json(&run.lead.metrics()));
    let step = run.step_table();
    let mut v = json!({
        "trajectory": plan.name,
        "completed": !run.stats.interrupted && run.failure.is_none(),
        "interrupted": run.stats.interrupted,
        "rms_cartesian_in": m.rms_cartesian_in,
        "max_cartesian_in": m.max_cartesian_in,
        "rms_joint_rad": m.rms_joint_rad,
        "max_joint_rad": m.max_joint_rad,
        "samples": run.path.samples,
        "points": run.stats.points,
        "rejected": run.stats.rejected,
        "underruns": run.stats.underruns,
        "min_lookahead_s": run.stats.min_lookahead_s.is_finite().then_some(run.stats.min_lookahead_s),
        "lost_states": run.stats.lost,
        "overruns": run.stats.overruns,
        "duration_s": plan.duration(),
        "reached_s": run.stats.reached_s,
        "lead_in_s": plan.lead_s,
        "lead_in": lead,
        "predicted": predicted.map(|p| tracking_json(&p.path)),
    });
    if !step.is_empty() {
        v["step"] = json!(step);
    }
    if let Some(d) = &plan.excitation {
        v["condition_number"] = json!(d.condition);
    }
    if let Some(e) = &run.failure {
        v["error"] = json!(armd_client::exit::describe(e));
    }
    v
}

/// The report as a table.
pub fn text(plan: &Plan, run: &Run, predicted: Option<&Prediction>) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let status = if run.stats.interrupted {
        "interrupted"
    } else if run.failure.is_some() {
        "failed"
    } else {
        "completed"
    };
    let lead = if plan.lead_s > 0.0 {
        format!(
            " ({:.2} s lead-in + {:.2} s)",
            plan.lead_s,
            plan.duration() - plan.lead_s
        )
    } else {
        String::new()
    };
    let _ = writeln!(
        out,
        "{} {status} at t = {:.2} of {:.2} s{lead}",
        plan.name,
        run.stats.reached_s,
        plan.duration()
    );
    let row = |out: &mut String, what: &str, m: &TrackingMetrics| {
        let _ = writeln!(
            out,
            "  {what:<18} joint RMS {:.6} max {:.6} rad   Cartesian RMS {:.6} max {:.6} in",
            m.rms_joint_rad, m.max_joint_rad, m.rms_cartesian_in, m.max_cartesian_in
        );
    };
    let label = if plan.lead_s > 0.0 {
        "after the lead-in"
    } else {
        "tracking error"
    };
    if run.path.samples > 0 {
        row(&mut out, label, &run.path.metrics());
    }
    if run.lead.samples > 0 {
        row(&mut out, "lead-in", &run.lead.metrics());
    }
    if let Some(p) = predicted {
        row(&mut out, "offline prediction", &p.path);
    }
    if let Some(d) = &plan.excitation {
        let _ = writeln!(
            out,
            "  condition number {:.3} (column-scaled regressor, one period)",
            d.condition
        );
    }
    let table = run.step_table();
    if !table.is_empty() {
        let cell =
            |v: Option<f64>, scale: f64| v.map_or("-".to_string(), |v| format!("{:.3}", v * scale));
        let _ = writeln!(
            out,
            "  joint  rise (ms)  overshoot (%)  steady-state error (%)  settling (ms)"
        );
        for m in &table {
            let _ = writeln!(
                out,
                "  {:>5}  {:>9}  {:>13}  {:>22}  {:>13}",
                m.joint,
                cell(m.rise_time_s, 1e3),
                cell(m.overshoot_pct, 1.0),
                cell(m.steady_state_error_pct, 1.0),
                cell(m.settling_time_s, 1e3),
            );
        }
    }
    let _ = writeln!(
        out,
        "  points {} sent, {} refused by armd; buffer underruns {}; {} state samples lost, {} \
         daemon overruns",
        run.stats.points,
        run.stats.rejected,
        run.stats.underruns,
        run.stats.lost,
        run.stats.overruns
    );
    if run.stats.min_lookahead_s.is_finite() {
        let _ = writeln!(
            out,
            "  least look-ahead {:.3} s (the longest this client could have stalled unnoticed)",
            run.stats.min_lookahead_s
        );
    }
    out
}
