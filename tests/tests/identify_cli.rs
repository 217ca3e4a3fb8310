//! `armctl identify` end to end: logs from `armctl sim --traj excite`, the configuration it
//! writes accepted by the real `armd --check-config`, and every refusal with exit 2.

use armd_config::{Config, ModelConfig};
use armd_tests::{check_config, floats, identify_json, run, scratch_dir, stderr, stdout};
use serde_json::Value;
use std::path::Path;

fn sim(out: &Path, extra: &[&str]) {
    let mut args = vec!["sim", "--controller", "ctc", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = run("armctl", &args);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn an_excitation_log_gives_the_simulated_model_and_a_configuration_armd_accepts() {
    let dir = scratch_dir("identify-ok");
    let (train, check) = (dir.join("run.csv"), dir.join("check.csv"));
    sim(&train, &["--traj", "excite"]);
    sim(&check, &["--traj", "excite", "--seed", "2"]);
    let toml = dir.join("arm.toml");
    let png = dir.join("torque.png");
    let o = identify_json(&train, &check, &toml, &["--plot", png.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: Value = serde_json::from_str(&stdout(&o)).unwrap();
    // The simulator's plant is the default model (no Coulomb friction): the filtered,
    // noise-free log gives it back within 1e-5 relative (1e-6 N·m for friction at zero).
    let truth = ModelConfig::default();
    let m = &j["model"];
    let close = |got: f64, want: f64| (got - want).abs() <= 1e-5 * want.abs() + 1e-6;
    for (got, want) in floats(&m["p"]).iter().zip(truth.p) {
        assert!(close(*got, want), "{got} vs {want}: {j}");
    }
    assert!(
        close(m["j1_kg_m2"].as_f64().unwrap(), truth.j1_kg_m2),
        "{j}"
    );
    for (got, want) in floats(&m["viscous_friction"])
        .iter()
        .zip(truth.viscous_friction)
    {
        assert!(close(*got, want), "{got} vs {want}: {j}");
    }
    for got in floats(&m["coulomb_friction_nm"]) {
        assert!((0.0..1e-6).contains(&got), "{j}");
    }
    let kappa = j["condition_number"].as_f64().unwrap();
    assert!((1.0..1e4).contains(&kappa), "{j}");
    assert!(floats(&j["fit_rms_nm"]).iter().all(|r| *r < 1e-4), "{j}");
    assert!(
        floats(&j["validation_rms_pct"]).iter().all(|r| *r < 0.1),
        "{j}"
    );
    assert_eq!(floats(&j["std"]["p"]).len(), 5);
    assert!(std::fs::metadata(&png).unwrap().len() > 0);

    // The real daemon accepts the file, and its values are the JSON's (to the last bit but
    // one: the TOML reader may round a tiny exponent's last digit the other way).
    let o = check_config(&toml);
    assert!(o.status.success(), "{}", stderr(&o));
    let cfg = Config::from_file(&toml).unwrap();
    let same = |a: &[f64], b: &[f64]| {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= 2e-16 * y.abs(), "{a:?} vs {b:?}");
        }
    };
    let p = floats(&m["p"]);
    let j1 = m["j1_kg_m2"].as_f64().unwrap();
    same(&cfg.model.p, &p);
    same(&[cfg.model.j1_kg_m2], &[j1]);
    same(&cfg.model.viscous_friction, &floats(&m["viscous_friction"]));
    same(
        &cfg.model.coulomb_friction_nm,
        &floats(&m["coulomb_friction_nm"]),
    );
    same(&cfg.controller.ff_inertia, &[j1, p[0], p[1]]);
    assert_eq!(cfg.limits, Config::default().limits, "other sections kept");

    // An existing file is kept unless --force; a --config base is merged under the model.
    let base = dir.join("base.toml");
    std::fs::write(
        &base,
        "[loop]\nrate_hz = 1000\n[controller]\nkp = [50.0, 50.0, 50.0]\n",
    )
    .unwrap();
    let args = |force: bool| {
        let mut a = vec![
            "identify",
            train.to_str().unwrap(),
            "--config",
            base.to_str().unwrap(),
            "--out",
            toml.to_str().unwrap(),
        ];
        if force {
            a.push("--force");
        }
        a
    };
    let o = run("armctl", &args(false));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("exists"), "{}", stderr(&o));
    let o = run("armctl", &args(true));
    assert!(o.status.success(), "{}", stderr(&o));
    let cfg = Config::from_file(&toml).unwrap();
    assert_eq!(cfg.controller.kp, [50.0; 3]);
    same(&cfg.model.p, &p);
    std::fs::remove_dir_all(&dir).unwrap();
}

fn refused(args: &[&str], needle: &str) {
    let o = run("armctl", args);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
}

#[test]
fn logs_that_cannot_identify_the_model_are_refused_naming_why() {
    let dir = scratch_dir("identify-refusals");
    // The circle stays in the x–z plane: the base never turns.
    let circle = dir.join("circle.csv");
    sim(&circle, &["--traj", "circle"]);
    refused(&["identify", circle.to_str().unwrap()], "j1_kg_m2");
    // Half a second: 300 samples after the filter's edges.
    let short = dir.join("short.csv");
    sim(&short, &["--traj", "excite", "--duration", "0.5"]);
    refused(&["identify", short.to_str().unwrap()], "at least 1000");
    // No torque column.
    let bare = dir.join("bare.csv");
    std::fs::write(&bare, "t,q1,q2,q3,tau1,tau3\n0,0,0,0,0,0\n").unwrap();
    refused(
        &["identify", bare.to_str().unwrap()],
        "bare.csv: the log has no column `tau2`",
    );
    // arm-logger's layout, every row faulted.
    let faulted = dir.join("faulted.csv");
    let mut text = String::from("t,seq,mode,q1,q2,q3,tau1,tau2,tau3,faults\n");
    for k in 0..2000 {
        text.push_str(&format!("{},{k},4,0,3.14,1.57,0,0,0,2\n", k as f64 * 1e-3));
    }
    std::fs::write(&faulted, text).unwrap();
    refused(&["identify", faulted.to_str().unwrap()], "2000 faulted");
    std::fs::remove_dir_all(&dir).unwrap();
}
