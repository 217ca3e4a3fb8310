//! `armctl ik` / `armctl fk` as a user runs them.

use armd_tests::{run, stderr, stdout};
use serde_json::Value;

fn ik_json(x: f64, y: f64, z: f64) -> [f64; 3] {
    let out = run(
        "armctl",
        &[
            "ik",
            &x.to_string(),
            &y.to_string(),
            &z.to_string(),
            "--json",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let v: Value = serde_json::from_str(&stdout(&out)).unwrap();
    let q = v["q"].as_array().unwrap();
    [0, 1, 2].map(|i| q[i].as_f64().unwrap())
}

fn fk_json(q: [f64; 3]) -> [f64; 3] {
    let args: Vec<String> = q.iter().map(|v| format!("{v:e}")).collect();
    let out = run("armctl", &["fk", &args[0], &args[1], &args[2], "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: Value = serde_json::from_str(&stdout(&out)).unwrap();
    ["x", "y", "z"].map(|k| v[k].as_f64().unwrap())
}

#[test]
fn ik_of_the_reports_point() {
    // DESIGN.md's check: IK(13.5, 0, 8) = (0, 0.3671, 0.1338).
    let q = ik_json(13.5, 0.0, 8.0);
    assert!(q[0].abs() < 1e-12);
    assert!((q[1] - 0.367124246170104).abs() < 1e-12);
    assert!((q[2] - 0.1337619330526).abs() < 1e-12);
    let text = stdout(&run("armctl", &["ik", "13.5", "0", "8"]));
    assert_eq!(text.trim(), "0.000000 0.367124 0.133762");
}

#[test]
fn fk_after_ik_returns_the_point() {
    for p in [
        [13.5, 0.0, 8.0],
        [-5.0, 7.0, -3.0],
        [2.0, -1.0, 15.0],
        [0.5, 0.5, -19.0],
    ] {
        let back = fk_json(ik_json(p[0], p[1], p[2]));
        for i in 0..3 {
            assert!((back[i] - p[i]).abs() < 1e-9, "{p:?} -> {back:?}");
        }
    }
}

#[test]
fn unreachable_target_exits_2_with_a_reason() {
    let out = run("armctl", &["ik", "15", "0", "15"]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(err.contains("beyond the reach of 20 in"), "{err}");
    assert!(stdout(&out).is_empty());
}

#[test]
fn non_finite_input_is_refused() {
    for bad in ["nan", "inf", "x"] {
        let out = run("armctl", &["fk", "0", bad, "0"]);
        assert_eq!(out.status.code(), Some(2), "{bad}");
        assert!(!stderr(&out).contains("panicked"));
    }
}
