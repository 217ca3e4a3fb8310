//! `armctl step` on the live daemon, `armctl plot` on a recorded CSV, completions and the
//! man page.

use armd_tests::daemon::Armd;
use armd_tests::{run, scratch_dir, stderr, stdout};
use serde_json::Value;

#[test]
fn step_on_the_live_daemon_reports_the_tables_metrics() {
    let armd = Armd::start("step", &[]);
    let out = armd.armctl(
        "step",
        &[
            "--joint",
            "2",
            "--size",
            "0.3",
            "--from",
            "0,1.8,0.5",
            "--json",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let m: Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(m["joint"], 2);
    // The report's requirement for Kp = 60, Kd = 2: rise under 300 ms.
    let rise = m["rise_time_s"].as_f64().unwrap();
    assert!(rise > 0.0 && rise < 0.3, "{m}");
    assert_eq!(m["kp"], 60.0);
    assert!(
        m["overshoot_pct"].as_f64().is_some() && m["settling_time_s"].as_f64().is_some(),
        "{m}"
    );
    // Beyond daemon.max_step_rad the daemon refuses, naming the limit.
    let too_big = armd.armctl("step", &["--joint", "2", "--size", "0.9"]);
    assert_eq!(too_big.status.code(), Some(2));
    assert!(
        stderr(&too_big).contains("max_step_rad"),
        "{}",
        stderr(&too_big)
    );
}

#[test]
fn plot_draws_a_simulated_csv_and_refuses_a_broken_one() {
    let dir = scratch_dir("armctl-plot");
    let csv = dir.join("run.csv");
    let out = run(
        "armctl",
        &[
            "sim",
            "--controller",
            "pid-ff",
            "--traj",
            "circle",
            "--out",
            csv.to_str().unwrap(),
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    for (kind, file) in [
        ("xz", "xz.png"),
        ("joints", "joints.svg"),
        ("step", "step.png"),
    ] {
        let target = dir.join(file);
        let out = run(
            "armctl",
            &[
                "plot",
                csv.to_str().unwrap(),
                "--kind",
                kind,
                "-o",
                target.to_str().unwrap(),
            ],
        );
        assert!(out.status.success(), "{kind}: {}", stderr(&out));
        assert!(std::fs::metadata(&target).unwrap().len() > 1000);
    }
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "t,q1\n0,x\n").unwrap();
    let out = run(
        "armctl",
        &[
            "plot",
            bad.to_str().unwrap(),
            "-o",
            dir.join("b.png").to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("bad.csv:2"), "{}", stderr(&out));
}

#[test]
fn completions_and_man_page_are_generated() {
    let bash = run("armctl", &["completions", "bash"]);
    assert!(bash.status.success() && stdout(&bash).contains("armctl"));
    let man = run("armctl", &["man"]);
    assert!(man.status.success() && stdout(&man).contains(".TH armctl"));
}
