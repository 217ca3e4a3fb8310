//! What `armctl sim` produces from its samples: CSV, metrics (text or JSON) and plots.

use super::input_error;
use crate::cli::{SimArgs, TrajKind};
use crate::plot;
use anyhow::Context;
use armd_client::{out, outln};
use armd_core::metrics::{step_metrics, StepMetrics, TrackingAccumulator, TrackingMetrics};
use armd_core::model::Kinematics;
use armd_core::sim::Sample;
use armd_core::Joints;
use serde_json::json;
use std::fs::File;
use std::io::{self, BufWriter, Write};

pub fn emit(
    args: &SimArgs,
    kin: &Kinematics,
    q0: Joints,
    samples: &[Sample],
) -> anyhow::Result<()> {
    if let Some(path) = &args.out {
        if path.as_os_str() == "-" {
            // A closed reader (`armctl sim --out - | head`) ends here, quietly (see main).
            let mut w = BufWriter::new(out::stdout());
            write_csv(&mut w, kin, samples)?;
            w.flush()?;
        } else {
            let file =
                File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
            let mut w = BufWriter::new(file);
            write_csv(&mut w, kin, samples)?;
            w.flush()
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
    }
    if let Some(path) = &args.plot {
        draw(args, kin, samples, path).map_err(input_error)?;
    }
    if args.metrics || args.json || (args.out.is_none() && args.plot.is_none()) {
        print_metrics(args, kin, q0, samples)?;
    }
    Ok(())
}

const HEADER: &str = "t,q1,q2,q3,q_des1,q_des2,q_des3,tau1,tau2,tau3,\
qd1,qd2,qd3,qd_des1,qd_des2,qd_des3,qdd_des1,qdd_des2,qdd_des3,x,y,z,x_des,y_des,z_des";

/// One header row, then one row per period: SI units, inches for x, y, z.
fn write_csv(w: &mut impl Write, kin: &Kinematics, samples: &[Sample]) -> io::Result<()> {
    writeln!(w, "{HEADER}")?;
    for s in samples {
        write!(w, "{:.6}", s.t_s)?;
        let p = kin.fk(&s.q);
        let pd = kin.fk(&s.des.q);
        for v in [
            &s.q,
            &s.des.q,
            &s.out.tau,
            &s.out.qd_est,
            &s.des.qd,
            &s.des.qdd,
            &p,
            &pd,
        ] {
            write!(w, ",{:.9},{:.9},{:.9}", v[0], v[1], v[2])?;
        }
        writeln!(w)?;
    }
    Ok(())
}

pub(crate) fn step_table(args: &SimArgs, q0: Joints, samples: &[Sample]) -> Vec<StepMetrics> {
    let t: Vec<f64> = samples.iter().map(|s| s.t_s).collect();
    (0..3)
        .map(|j| {
            let y: Vec<f64> = samples.iter().map(|s| s.q[j]).collect();
            step_metrics(j + 1, &t, &y, q0[j], q0[j] + args.step)
        })
        .collect()
}

pub(crate) fn tracking(kin: &Kinematics, samples: &[Sample]) -> TrackingMetrics {
    let mut acc = TrackingAccumulator::default();
    for s in samples {
        acc.add(kin, &s.q, &s.des.q);
    }
    acc.finish()
}

fn print_metrics(
    args: &SimArgs,
    kin: &Kinematics,
    q0: Joints,
    samples: &[Sample],
) -> io::Result<()> {
    if args.traj == TrajKind::Step {
        let table = step_table(args, q0, samples);
        if args.json {
            outln!("{}", json!({ "joints": table }))?;
        } else {
            print_step_table(args, &table)?;
        }
    } else {
        let m = tracking(kin, samples);
        if args.json {
            outln!(
                "{}",
                json!({
                    "rms_cartesian_in": m.rms_cartesian_in,
                    "max_cartesian_in": m.max_cartesian_in,
                    "rms_joint_rad": m.rms_joint_rad,
                    "max_joint_rad": m.max_joint_rad,
                })
            )?;
        } else {
            outln!("controller {}  trajectory {:?}", args.controller, args.traj)?;
            outln!(
                "  joint error      RMS {:.6} rad   max {:.6} rad",
                m.rms_joint_rad,
                m.max_joint_rad
            )?;
            outln!(
                "  Cartesian error  RMS {:.6} in    max {:.6} in",
                m.rms_cartesian_in,
                m.max_cartesian_in
            )?;
        }
    }
    Ok(())
}

fn print_step_table(args: &SimArgs, table: &[StepMetrics]) -> io::Result<()> {
    let cell =
        |v: Option<f64>, scale: f64| v.map_or("-".to_string(), |v| format!("{:.3}", v * scale));
    outln!("controller {}  step {} rad", args.controller, args.step)?;
    outln!("joint  rise (ms)  overshoot (%)  steady-state error (%)  settling (ms)")?;
    for m in table {
        outln!(
            "{:>5}  {:>9}  {:>13}  {:>22}  {:>13}",
            m.joint,
            cell(m.rise_time_s, 1e3),
            cell(m.overshoot_pct, 1.0),
            cell(m.steady_state_error_pct, 1.0),
            cell(m.settling_time_s, 1e3),
        )?;
    }
    Ok(())
}

fn draw(
    args: &SimArgs,
    kin: &Kinematics,
    samples: &[Sample],
    path: &std::path::Path,
) -> anyhow::Result<()> {
    let title = format!("{} — {:?}", args.controller, args.traj).to_lowercase();
    let t: Vec<f64> = samples.iter().map(|s| s.t_s).collect();
    let q: Vec<[f64; 3]> = samples.iter().map(|s| s.q.into()).collect();
    let qd: Vec<[f64; 3]> = samples.iter().map(|s| s.des.q.into()).collect();
    match args.traj {
        TrajKind::Step => plot::plot_step(path, &title, &t, &q, &qd),
        TrajKind::Hold | TrajKind::Cubic | TrajKind::Excite => {
            plot::plot_joints(path, &title, &t, &q, &qd)
        }
        TrajKind::Circle | TrajKind::Infinity => {
            let xz = |q: &Joints| {
                let p = kin.fk(q);
                (p[0], p[2])
            };
            let want: Vec<_> = samples.iter().map(|s| xz(&s.des.q)).collect();
            let got: Vec<_> = samples.iter().map(|s| xz(&s.q)).collect();
            plot::plot_xz(path, &title, &want, &got)
        }
    }
}
