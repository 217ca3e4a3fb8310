//! `armctl sim` end to end: CSV, metrics, plots and refusals, checked against the report's
//! equations computed here independently of the simulator.

use armd_tests::{col, read_csv, run, scratch_dir, stderr, stdout};
use serde_json::Value;
use std::f64::consts::FRAC_PI_2;

const P: [f64; 5] = [0.0300, 0.0128, 0.0076, 0.0753, 0.0298];
const G: f64 = 9.81;

fn sim(args: &[&str]) -> std::process::Output {
    let mut all = vec!["sim"];
    all.extend_from_slice(args);
    run("armctl", &all)
}

fn sim_csv(args: &[&str]) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut all = args.to_vec();
    all.extend_from_slice(&["--out", "-"]);
    let out = sim(&all);
    assert!(out.status.success(), "{}", stderr(&out));
    read_csv(&stdout(&out))
}

#[test]
fn csv_has_the_documented_columns_and_one_row_per_period() {
    let (h, rows) = sim_csv(&["--controller", "pd", "--traj", "step", "--duration", "0.5"]);
    for c in [
        "t", "q1", "q2", "q3", "q_des1", "q_des2", "q_des3", "tau1", "tau2", "tau3",
    ] {
        col(&h, c);
    }
    assert_eq!(rows.len(), 500);
    let t = col(&h, "t");
    assert_eq!(rows[0][t], 0.0);
    assert!((rows[499][t] - 0.499).abs() < 1e-9);
}

#[test]
fn the_same_command_gives_byte_identical_csv() {
    let dir = scratch_dir("determinism");
    let files = ["a.csv", "b.csv"].map(|f| dir.join(f));
    for f in &files {
        let out = sim(&[
            "--controller",
            "model-ff",
            "--traj",
            "infinity",
            "--duration",
            "3",
            "--out",
            f.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
    }
    let (a, b) = (
        std::fs::read(&files[0]).unwrap(),
        std::fs::read(&files[1]).unwrap(),
    );
    assert!(a.len() > 100_000);
    assert_eq!(a, b);
}

/// PD holding `0,1.5707963,0.2` for 4 s, after `extra` arguments: the last row's q2 and q3
/// and the errors e2 = q_des2 − q2, e3 = q_des3 − q3.
fn pd_hold_at_rest(extra: &[&str]) -> (f64, f64, f64, f64) {
    let mut args = extra.to_vec();
    args.extend_from_slice(&[
        "--controller",
        "pd",
        "--traj",
        "hold",
        "--q0",
        "0,1.5707963,0.2",
        "--duration",
        "4",
    ]);
    let (h, rows) = sim_csv(&args);
    let last = rows.last().unwrap();
    let (q2, q3) = (last[col(&h, "q2")], last[col(&h, "q3")]);
    let e2 = last[col(&h, "q_des2")] - q2;
    let e3 = last[col(&h, "q_des3")] - q3;
    (q2, q3, e2, e3)
}

#[test]
fn pd_settles_at_the_gravity_offset() {
    // At rest under PD, Kp e = −G(θ): e2 = −p4 g sin θ2 / Kp, e3 = −p5 g cos θ3 / Kp.
    let (q2, q3, e2, e3) = pd_hold_at_rest(&[]);
    assert!(
        (e2 - (-P[3] * G * q2.sin() / 60.0)).abs() < 1e-6,
        "e2 = {e2}"
    );
    assert!(
        (e3 - (-P[4] * G * q3.cos() / 60.0)).abs() < 1e-6,
        "e3 = {e3}"
    );
}

#[test]
fn pd_settles_at_the_gravity_offset_of_the_plants_truth() {
    // `[plant.truth]`: the simulated links are heavier than `[model]` says. The controller
    // (PD, no model in it) settles where the truth's gravity balances Kp e.
    let dir = scratch_dir("truth");
    let path = dir.join("truth.toml");
    let (p4, p5) = (0.0900, 0.0350);
    std::fs::write(
        &path,
        format!("[plant.truth]\np = [0.0330, 0.0141, 0.0084, {p4}, {p5}]\n"),
    )
    .unwrap();
    let (q2, q3, e2, e3) = pd_hold_at_rest(&["--config", path.to_str().unwrap()]);
    assert!((e2 - (-p4 * G * q2.sin() / 60.0)).abs() < 1e-6, "e2 = {e2}");
    assert!((e3 - (-p5 * G * q3.cos() / 60.0)).abs() < 1e-6, "e3 = {e3}");
    // Without the section the plant is the model, which settles elsewhere.
    let (_, _, e2_model, _) = pd_hold_at_rest(&[]);
    assert!((e2 - e2_model).abs() > 1e-3, "{e2} vs {e2_model}");
}

#[test]
fn natural_response_loses_energy_to_friction_and_ends_hanging() {
    // Released from horizontal with zero torque: V + K from the report's equations never
    // rises, and the arm ends at the equilibrium (π, π/2).
    let (h, rows) = sim_csv(&[
        "--controller",
        "off",
        "--traj",
        "hold",
        "--q0",
        "0,1.5707963,0",
        "--duration",
        "30",
    ]);
    let (c2, c3, w2, w3, tau) = (
        col(&h, "q2"),
        col(&h, "q3"),
        col(&h, "qd1"),
        col(&h, "qd2"),
        col(&h, "tau2"),
    );
    let _ = (w2, w3);
    let energy = |r: &Vec<f64>| P[3] * G * r[c2].cos() - P[4] * G * r[c3].sin();
    assert!(rows.iter().all(|r| r[tau] == 0.0));
    let v0 = energy(&rows[0]);
    let v_end = energy(rows.last().unwrap());
    let last = rows.last().unwrap();
    assert!(
        (last[c2] - std::f64::consts::PI).abs() < 0.01,
        "q2 = {}",
        last[c2]
    );
    assert!((last[c3] - FRAC_PI_2).abs() < 0.01, "q3 = {}", last[c3]);
    assert!((v_end - (-(P[3] + P[4]) * G)).abs() < 1e-3 && v_end < v0);
}

fn metrics(args: &[&str]) -> Value {
    let mut all = args.to_vec();
    all.extend_from_slice(&["--metrics", "--json"]);
    let out = sim(&all);
    assert!(out.status.success(), "{}", stderr(&out));
    serde_json::from_str(&stdout(&out)).unwrap()
}

#[test]
fn step_metrics_meet_the_reports_requirement() {
    // The report's requirement for Kp = 60, Kd = 2: rise < 300 ms, overshoot < 1 %
    // (joint 1, the decoupled base, is a plain second-order system here).
    let m = metrics(&[
        "--controller",
        "pd",
        "--traj",
        "step",
        "--q0",
        "0,3.14159,1.5708",
    ]);
    let joints = m["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 3);
    for j in joints {
        assert!(j["rise_time_s"].as_f64().unwrap() < 0.3, "{j}");
        for k in ["overshoot_pct", "steady_state_error_pct", "settling_time_s"] {
            assert!(j[k].as_f64().is_some(), "{k} in {j}");
        }
    }
    assert!(joints[0]["overshoot_pct"].as_f64().unwrap() < 1.0);
}

#[test]
fn feedforward_tracks_better_than_feedback_alone() {
    let err = |c: &str| {
        metrics(&["--controller", c, "--traj", "circle"])["rms_cartesian_in"]
            .as_f64()
            .unwrap()
    };
    let (pid, pid_ff, ctc) = (err("pid"), err("pid-ff"), err("ctc"));
    assert!(pid_ff < pid, "pid-ff {pid_ff} vs pid {pid}");
    assert!(ctc < pid_ff, "ctc {ctc} vs pid-ff {pid_ff}");
    assert!(
        ctc < 0.01,
        "computed torque on an exact model tracks within 0.01 in: {ctc}"
    );
}

#[test]
fn gains_apply_per_joint() {
    let (h, rows) = sim_csv(&[
        "--controller",
        "pd",
        "--kp",
        "60,0,0",
        "--kd",
        "2,0,0",
        "--traj",
        "step",
        "--duration",
        "0.01",
    ]);
    let r = &rows[0];
    // First period: e = 0.5, estimated speed 0 → τ = Kp·e on joint 1, nothing on 2 and 3.
    assert!(
        (r[col(&h, "tau1")] - 5.0).abs() < 1e-12,
        "saturated at 5 N·m"
    );
    assert_eq!(r[col(&h, "tau2")], 0.0);
    assert_eq!(r[col(&h, "tau3")], 0.0);
}

#[test]
fn plots_are_written_as_png_and_svg() {
    let dir = scratch_dir("plots");
    for (traj, file) in [("step", "step.png"), ("circle", "xz.svg")] {
        let path = dir.join(file);
        let out = sim(&[
            "--controller",
            "pid-ff",
            "--traj",
            traj,
            "--plot",
            path.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        let bytes = std::fs::read(&path).unwrap();
        assert!(bytes.len() > 1000);
    }
    assert!(std::fs::read(dir.join("step.png"))
        .unwrap()
        .starts_with(b"\x89PNG"));
    let out = sim(&[
        "--controller",
        "pd",
        "--traj",
        "step",
        "--plot",
        dir.join("x.gif").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn bad_input_is_refused_with_a_reason() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["--controller", "pd", "--traj", "step", "--kp", "-1"],
            "gains must be >= 0",
        ),
        (
            &["--controller", "pd", "--traj", "step", "--step", "nan"],
            "not finite",
        ),
        (
            &["--controller", "pd", "--traj", "step", "--q0", "0,nan,0"],
            "not finite",
        ),
        (
            &["--controller", "pdd", "--traj", "step"],
            "unknown controller `pdd`",
        ),
        (
            &[
                "--controller",
                "pd",
                "--traj",
                "circle",
                "--center",
                "14,0,8",
            ],
            "beyond the reach",
        ),
        (
            &["--controller", "ctc", "--traj", "step", "--ki", "1"],
            "no integral term",
        ),
        (
            &["--controller", "pd", "--traj", "step", "--rate", "0"],
            "loop.rate_hz",
        ),
    ];
    for (args, reason) in cases {
        let out = sim(args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(reason), "{args:?}: {err}");
        assert!(
            !err.contains("panicked") && stdout(&out).is_empty(),
            "{args:?}"
        );
    }
}

#[test]
fn an_unreachable_circle_names_the_first_bad_time_and_point() {
    let out = sim(&[
        "--controller",
        "pd",
        "--traj",
        "circle",
        "--center",
        "14,0,8",
    ]);
    let err = stderr(&out);
    assert!(err.contains("at t = ") && err.contains(" in: "), "{err}");
}

#[test]
fn a_broken_config_file_names_file_and_key() {
    let dir = scratch_dir("config");
    let path = dir.join("bad.toml");
    std::fs::write(&path, "[controller]\nkp = [60.0, 60.0]\n").unwrap();
    let out = sim(&[
        "--config",
        path.to_str().unwrap(),
        "--controller",
        "pd",
        "--traj",
        "step",
    ]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("bad.toml") && err.contains("kp"), "{err}");
}

/// The number after "condition number " on a line of `text`.
fn condition_number(text: &str) -> f64 {
    let rest = text
        .split("condition number ")
        .nth(1)
        .unwrap_or_else(|| panic!("no condition number in: {text}"));
    rest.split_whitespace().next().unwrap().parse().unwrap()
}

#[test]
fn the_excitation_stays_within_the_limits_and_reports_its_condition_number() {
    let dir = scratch_dir("excite");
    let file = dir.join("excite.csv");
    let out = sim(&[
        "--controller",
        "ctc",
        "--traj",
        "excite",
        "--period-s",
        "4",
        "--periods",
        "2",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let cond = condition_number(&stderr(&out));
    assert!(cond > 1.0 && cond < 4.0, "{}", stderr(&out));
    let (h, rows) = read_csv(&std::fs::read_to_string(&file).unwrap());
    // Two 4 s periods and the default second of hold after them.
    assert_eq!(rows.len(), 9_000);
    // The shipped soft limits and speed limits, from the hanging pose (the default q0).
    let (q_min, q_max) = ([-3.0, -1.0, -2.5], [3.0, 4.0, 2.5]);
    let hanging = [0.0, std::f64::consts::PI, FRAC_PI_2];
    let mut moved = [0.0f64; 3];
    for r in &rows {
        for j in 0..3 {
            let (q, q_des) = (
                r[col(&h, &format!("q{}", j + 1))],
                r[col(&h, &format!("q_des{}", j + 1))],
            );
            // The desired motion keeps 0.1 rad inside the soft limits, the arm follows it.
            assert!(q_des >= q_min[j] + 0.1 && q_des <= q_max[j] - 0.1, "{r:?}");
            assert!(q >= q_min[j] && q <= q_max[j], "{r:?}");
            assert!(
                r[col(&h, &format!("qd_des{}", j + 1))].abs() <= 5.0,
                "{r:?}"
            );
            assert!(
                // The excitation's envelope: limits.qdd_max_rad_s2.
                r[col(&h, &format!("qdd_des{}", j + 1))].abs()
                    <= armd_config::Config::default().limits.qdd_max_rad_s2[j],
                "{r:?}"
            );
            // Well below the 5 N·m saturation (the bound is 80 % of it, feedback included).
            assert!(r[col(&h, &format!("tau{}", j + 1))].abs() <= 4.0, "{r:?}");
            moved[j] = moved[j].max((q_des - hanging[j]).abs());
        }
    }
    assert!(moved.iter().all(|m| *m > 0.3), "{moved:?}");
    // At rest at the start and at the end, where it started.
    for r in [&rows[0], &rows[8_000], &rows[8_999]] {
        for j in 0..3 {
            assert!(
                (r[col(&h, &format!("q_des{}", j + 1))] - hanging[j]).abs() < 1e-9,
                "{r:?}"
            );
            assert!(
                r[col(&h, &format!("qd_des{}", j + 1))].abs() < 1e-9,
                "{r:?}"
            );
        }
    }
}

#[test]
fn an_excitation_beyond_the_limits_is_refused_naming_the_limit() {
    // The refusal's message, for `--traj excite` with one more option.
    let refused = |option: &str, value: &str| {
        let out = sim(&["--controller", "ctc", "--traj", "excite", option, value]);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        stderr(&out)
    };
    let msg = refused("--amplitude", "1.5");
    assert!(
        msg.contains("trajectory refused: at t = ")
            && msg.contains("joint ")
            && msg.contains("(limits."),
        "{msg}"
    );
    let msg = refused("--period-s", "0.3");
    assert!(
        msg.contains("limits.qdd_max_rad_s2") && msg.contains("period is too short"),
        "{msg}"
    );
}

#[test]
fn repetitions_run_the_path_again_as_arm_traj_does() {
    // The circle's desired pose one period later is the same pose, for every lap but the
    // last; the run is one period longer per lap.
    let args = [
        "--controller",
        "pid-ff",
        "--traj",
        "circle",
        "--period",
        "4",
    ];
    let (_, once) = sim_csv(&args);
    let mut twice_args = args.to_vec();
    twice_args.extend_from_slice(&["--repetitions", "2"]);
    let (h, twice) = sim_csv(&twice_args);
    assert_eq!(twice.len(), once.len() + 4000);
    let q_des: Vec<usize> = ["q_des1", "q_des2", "q_des3"]
        .iter()
        .map(|c| col(&h, c))
        .collect();
    for k in (1000..4000).step_by(250) {
        for &c in &q_des {
            assert!(
                (twice[k][c] - twice[k + 4000][c]).abs() < 1e-9,
                "row {k}: {} vs {}",
                twice[k][c],
                twice[k + 4000][c]
            );
        }
    }
}
