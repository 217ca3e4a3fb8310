//! The whole identification workflow against the live daemon, as a lab would run it on an
//! arm whose dynamics differ from the shipped `[model]`: excite (arm-traj excite through
//! the trajectory buffer) → record (arm-logger CSV) → identify (`armctl identify --out`) →
//! apply (restart armd with the written configuration) → track (arm-traj circle with
//! computed torque). The plant's truth is `[plant.truth]`; the controller starts with the
//! nominal model. Asserted: the identified parameters are near the truth (not the nominal
//! model), and the circle's tracking error with the identified model is several times
//! smaller than with the nominal one (at least 5×, the goal).

use armd_tests::daemon::Armd;
use armd_tests::logger::Logger;
use armd_tests::{check_config, floats, identify_json, scratch_dir, stderr, stdout, traj};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The nominal model's p (config/armd.toml).
const NOMINAL_P: [f64; 5] = [0.0300, 0.0128, 0.0076, 0.0753, 0.0298];
/// The arm as it is: each p off by 7–15 %, J1 by 10 %, other friction, Coulomb friction on.
const TRUE_P: [f64; 5] = [0.0330, 0.01178, 0.00851, 0.08131, 0.02712];
const TRUE_J1: f64 = 0.01837;

/// A 2^20-count encoder and a little angle noise; speeds up to 40 rad/s (see
/// arm_traj_e2e.rs: a daemon at normal priority on this machine skips deadlines).
fn base_config() -> String {
    format!(
        "[limits]\nqd_max_rad_s = [40.0, 40.0, 40.0]\n\n\
         [plant]\nencoder_counts_per_rev = 1048576\nsensor_noise_rad = 2e-6\nnoise_seed = 7\n\n\
         [plant.truth]\np = {TRUE_P:?}\nj1_kg_m2 = {TRUE_J1}\n\
         viscous_friction = [0.045, 0.035, 0.042]\ncoulomb_friction_nm = [0.03, 0.04, 0.05]\n"
    )
}

fn ok(out: &std::process::Output, what: &str) {
    assert!(
        out.status.success(),
        "{what}: {}\n{}",
        stdout(out),
        stderr(out)
    );
}

fn arm_traj(armd: &Armd, config: &Path, args: &[&str]) -> std::process::Output {
    traj::command(&["--prefix", &armd.prefix], Some(config), args)
        .output()
        .expect("run arm-traj")
}

/// Circle with computed torque on a daemon run with `config`: arm-traj's RMS tip error, in.
fn circle_rms(test: &str, config: &Path) -> f64 {
    let armd = Armd::start(test, &["--config", config.to_str().unwrap()]);
    ok(&armd.armctl("enable", &[]), "enable");
    ok(&armd.armctl("controller", &["ctc"]), "controller ctc");
    let out = arm_traj(&armd, config, &["--json", "circle", "--period", "5"]);
    ok(&out, "arm-traj circle");
    let v: Value = serde_json::from_str(stdout(&out).trim()).expect("arm-traj JSON");
    assert_eq!(v["completed"], Value::Bool(true), "{v}");
    v["rms_cartesian_in"].as_f64().expect("rms_cartesian_in")
}

/// Records the live arm while `arm-traj excite` runs; returns the CSV file.
fn record_excitation(armd: &Armd, config: &Path, dir: &Path, seed: &str) -> PathBuf {
    let out = dir.join(format!("excite-{seed}"));
    let mut logger = Logger::spawn(&[
        "--prefix",
        &armd.prefix,
        "--format",
        "csv",
        "--out",
        out.to_str().unwrap(),
    ]);
    logger.wait_stderr("recording", Duration::from_secs(10));
    let traj = arm_traj(
        armd,
        config,
        &[
            "--json",
            "excite",
            "--seed",
            seed,
            "--period-s",
            "6",
            "--periods",
            "2",
        ],
    );
    ok(&traj, "arm-traj excite");
    logger.signal(libc::SIGINT);
    let (status, _, err) = logger.finish(Duration::from_secs(20));
    assert!(status.success(), "arm-logger: {err}");
    let csv: Vec<PathBuf> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    assert_eq!(csv.len(), 1, "one CSV file in {out:?}: {csv:?}");
    csv[0].clone()
}

#[test]
fn excite_record_identify_apply_and_track_better_than_the_nominal_model() {
    let dir = scratch_dir("identify_e2e");
    let nominal = dir.join("nominal.toml");
    std::fs::write(&nominal, base_config()).unwrap();

    let armd = Armd::start("ident_excite", &["--config", nominal.to_str().unwrap()]);
    ok(&armd.armctl("enable", &[]), "enable");
    ok(&armd.armctl("controller", &["pid-ff"]), "controller pid-ff");
    let train = record_excitation(&armd, &nominal, &dir, "1");
    let check = record_excitation(&armd, &nominal, &dir, "2");
    drop(armd);

    let identified = dir.join("identified.toml");
    let out = identify_json(
        &train,
        &check,
        &identified,
        &["--config", nominal.to_str().unwrap()],
    );
    ok(&out, "armctl identify");
    let j: Value = serde_json::from_str(stdout(&out).trim()).unwrap();
    eprintln!("identified: {j}");
    let p = floats(&j["model"]["p"]);
    for i in 0..5 {
        let err = (p[i] - TRUE_P[i]).abs() / TRUE_P[i];
        let off = (NOMINAL_P[i] - TRUE_P[i]).abs() / TRUE_P[i];
        // Through the live loop at reduced duration (12 s of excitation, noise, 2^20
        // counts, a daemon at normal priority skipping deadlines): within 2 %, and always
        // far nearer the truth than the nominal value (7–15 % off).
        assert!(
            err < 0.02,
            "p{}: {} vs truth {} ({j})",
            i + 1,
            p[i],
            TRUE_P[i]
        );
        assert!(err < off / 4.0, "p{}: {err} not ≪ {off}", i + 1);
    }
    let j1 = j["model"]["j1_kg_m2"].as_f64().unwrap();
    assert!((j1 - TRUE_J1).abs() / TRUE_J1 < 0.02, "J1 {j1} ({j})");
    let validation = floats(&j["validation_rms_pct"]);
    // Measured 1–4 % here (12 s of excitation); the benchmark measures the 30 s case.
    assert!(
        validation.iter().all(|v| *v < 10.0),
        "validation {validation:?}"
    );

    // Apply: a restart with the written configuration (docs/identification.md says why).
    let check_cfg = check_config(&identified);
    ok(&check_cfg, "armd --check-config");
    let rms_nominal = circle_rms("ident_nominal", &nominal);
    let rms_identified = circle_rms("ident_identified", &identified);
    eprintln!("circle with ctc: nominal {rms_nominal:.5} in, identified {rms_identified:.5} in");
    // Measured 0.0272 in vs 0.0013 in (21×); the goal is 5×.
    assert!(
        rms_identified * 5.0 < rms_nominal,
        "identified {rms_identified} in vs nominal {rms_nominal} in"
    );
}
