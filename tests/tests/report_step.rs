//! The report's step experiments on the shipped configuration: they run (no fault on the
//! shipped limits), and `armctl sim --out`'s rows follow the CSV convention (the row at t
//! holds the state measured at t and the torque applied over [t, t + period)), checked
//! against the report's equations integrated here, independently of the simulator.

use armd_tests::{col, read_csv, run, stderr, stdout};
use std::f64::consts::{FRAC_PI_2, PI};

const P: [f64; 5] = [0.0300, 0.0128, 0.0076, 0.0753, 0.0298];
const G: f64 = 9.81;
/// Joint 1's inertia and the viscous friction of the shipped `[model]`.
const J1: f64 = 0.0167;
const B: [f64; 3] = [0.04, 0.04, 0.037];
const DT: f64 = 0.001;

fn sim_csv(args: &[&str]) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut all = vec!["sim"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--out", "-"]);
    let out = run("armctl", &all);
    assert!(out.status.success(), "armctl {all:?}: {}", stderr(&out));
    read_csv(&stdout(&out))
}

/// θ̈ of the three joints: J1 θ̈1 = τ1 − b1 θ̇1, and the report's `fcn` for θ2, θ3.
fn accel(q: [f64; 3], w: [f64; 3], tau: [f64; 3]) -> [f64; 3] {
    let [p1, p2, p3, p4, p5] = P;
    let s = (q[2] - q[1]).sin();
    let c = (q[2] - q[1]).cos();
    // D = [[p1, −p3 s], [−p3 s, p2]], C θ̇ = [−p3 c θ̇3², p3 c θ̇2²], G = [−p4 g sin θ2, −p5 g cos θ3].
    let rhs = [
        tau[1] + p3 * c * w[2] * w[2] + p4 * G * q[1].sin() - B[1] * w[1],
        tau[2] - p3 * c * w[1] * w[1] + p5 * G * q[2].cos() - B[2] * w[2],
    ];
    let det = p1 * p2 - p3 * p3 * s * s;
    [
        (tau[0] - B[0] * w[0]) / J1,
        (p2 * rhs[0] + p3 * s * rhs[1]) / det,
        (p3 * s * rhs[0] + p1 * rhs[1]) / det,
    ]
}

/// One period of the plant under a held torque: classical RK4, 20 substeps.
fn advance(q: &mut [f64; 3], w: &mut [f64; 3], tau: [f64; 3]) {
    let n = 20;
    let h = DT / n as f64;
    let add =
        |a: [f64; 3], b: [f64; 3], k: f64| [a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2]];
    for _ in 0..n {
        let (q0, w0) = (*q, *w);
        let k1 = (w0, accel(q0, w0, tau));
        let (q1, w1) = (add(q0, k1.0, h / 2.0), add(w0, k1.1, h / 2.0));
        let k2 = (w1, accel(q1, w1, tau));
        let (q2, w2) = (add(q0, k2.0, h / 2.0), add(w0, k2.1, h / 2.0));
        let k3 = (w2, accel(q2, w2, tau));
        let (q3, w3) = (add(q0, k3.0, h), add(w0, k3.1, h));
        let k4 = (w3, accel(q3, w3, tau));
        for j in 0..3 {
            q[j] += h / 6.0 * (k1.0[j] + 2.0 * k2.0[j] + 2.0 * k3.0[j] + k4.0[j]);
            w[j] += h / 6.0 * (k1.1[j] + 2.0 * k2.1[j] + 2.0 * k3.1[j] + k4.1[j]);
        }
    }
}

/// The report's PD on a step of `size` on every joint from rest at `q0`, one row per period:
/// (q measured at t, torque applied over [t, t + period)). The velocity is the report's
/// filter (§2.2.1: the finite difference averaged with the two previous filtered values);
/// the torque τ = Kp e − Kd θ̇ saturated at ±5 N·m (§2.3's C code).
fn reference_pd(
    q0: [f64; 3],
    size: f64,
    kp: f64,
    kd: f64,
    rows: usize,
) -> Vec<([f64; 3], [f64; 3])> {
    let target = q0.map(|q| q + size);
    let (mut q, mut w) = (q0, [0.0; 3]);
    let (mut q_old, mut om1, mut om2) = (q0, [0.0; 3], [0.0; 3]);
    let mut out = Vec::with_capacity(rows);
    for _ in 0..rows {
        let mut tau = [0.0; 3];
        for j in 0..3 {
            let omega = ((q[j] - q_old[j]) / DT + om1[j] + om2[j]) / 3.0;
            om2[j] = om1[j];
            om1[j] = omega;
            q_old[j] = q[j];
            tau[j] = (kp * (target[j] - q[j]) - kd * omega).clamp(-5.0, 5.0);
        }
        out.push((q, tau));
        advance(&mut q, &mut w, tau);
    }
    out
}

#[test]
fn a_step_row_at_t_holds_the_state_at_t_and_the_torque_over_the_period_that_follows() {
    // The command: the report's recommended PD (Kp = 60, Kd = 2) on its 0.5 rad step
    // from 0,0,0, which faulted on over-speed with the old limits.
    let q0 = [0.0, 0.0, 0.0];
    let (header, rows) = sim_csv(&[
        "--controller",
        "pd",
        "--kp",
        "60",
        "--kd",
        "2",
        "--traj",
        "step",
        "--step",
        "0.5",
        "--q0",
        "0,0,0",
        "--duration",
        "0.5",
    ]);
    let reference = reference_pd(q0, 0.5, 60.0, 2.0, rows.len());
    let (t, q, tau) = (col(&header, "t"), col(&header, "q1"), col(&header, "tau1"));
    assert_eq!(rows[0][t], 0.0);
    for j in 0..3 {
        assert_eq!(rows[0][q + j], q0[j], "row 0 is the start pose");
        assert_eq!(
            rows[0][tau + j],
            5.0,
            "the step's torque from the first period"
        );
    }
    let mut worst: f64 = 0.0;
    for (k, (row, (q_ref, tau_ref))) in rows.iter().zip(&reference).enumerate() {
        assert!(
            (row[t] - k as f64 * DT).abs() < 1e-9,
            "row {k}: t = {}",
            row[t]
        );
        for j in 0..3 {
            let e = (row[q + j] - q_ref[j]).abs();
            worst = worst.max(e);
            assert!(
                e < 1e-6,
                "row {k} q{}: {} vs {}",
                j + 1,
                row[q + j],
                q_ref[j]
            );
            assert!(
                (row[tau + j] - tau_ref[j]).abs() < 1e-4,
                "row {k} tau{}: {} vs {}",
                j + 1,
                row[tau + j],
                tau_ref[j]
            );
        }
    }
    // The arm got there: the comparison covered the motion, not only a resting start.
    let last = rows.last().unwrap();
    assert!(
        (last[q + 2] - 0.5).abs() < 0.05,
        "q3 ends at {}",
        last[q + 2]
    );
    eprintln!(
        "largest |q − reference| over {} rows: {worst:e} rad",
        rows.len()
    );
}

#[test]
fn every_trajectorys_first_row_is_the_start_pose() {
    let q0 = [0.1, 1.2, -0.3];
    let pose = "0.1,1.2,-0.3";
    for (controller, traj) in [
        ("pd", "step"),
        ("pd", "hold"),
        ("off", "hold"),
        ("pid-ff", "cubic"),
        ("pid-ff", "circle"),
        ("pid-ff", "infinity"),
        ("ctc", "excite"),
    ] {
        let (header, rows) = sim_csv(&[
            "--controller",
            controller,
            "--traj",
            traj,
            "--q0",
            pose,
            "--duration",
            "0.05",
        ]);
        let (t, q) = (col(&header, "t"), col(&header, "q1"));
        assert_eq!(rows[0][t], 0.0, "{controller} {traj}");
        for j in 0..3 {
            assert!(
                (rows[0][q + j] - q0[j]).abs() < 1e-9,
                "{controller} {traj}: row 0 q{} = {}, start {}",
                j + 1,
                rows[0][q + j],
                q0[j]
            );
        }
        assert_eq!(rows.len(), 50, "{controller} {traj}: one row per period");
    }
}

#[test]
fn the_reports_table_rows_with_damping_run_on_the_shipped_limits() {
    // Table 2.1's rows with Kd > 0, from the poses the report uses (straight up as in the
    // issue, hanging, horizontal), as step responses of 0.5 rad on every joint.
    for q0 in [
        "0,0,0",
        &format!("0,{PI},{FRAC_PI_2}"),
        &format!("0,{FRAC_PI_2},0"),
    ] {
        for (kp, kd, ki, controller) in [
            ("60", "1", "0", "pd"),
            ("60", "2", "0", "pd"),
            ("60", "2", "0.3", "pid"),
            ("60", "2", "10", "pid"),
            ("60", "2", "20", "pid"),
        ] {
            let out = run(
                "armctl",
                &[
                    "sim",
                    "--controller",
                    controller,
                    "--kp",
                    kp,
                    "--kd",
                    kd,
                    "--ki",
                    ki,
                    "--traj",
                    "step",
                    "--step",
                    "0.5",
                    "--q0",
                    q0,
                    "--metrics",
                    "--json",
                ],
            );
            assert!(
                out.status.success(),
                "Kp {kp} Kd {kd} Ki {ki} from {q0}: {}",
                stderr(&out)
            );
        }
    }
}
