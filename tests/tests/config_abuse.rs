//! Config abuse: a table of broken configuration files, each given to the real
//! `armd --check-config FILE` and `armd --config FILE`. Every one exits non-zero without a
//! panic, and its error names the file, the key and the reason.

use armd_tests::{bin, scratch_dir};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// One broken file: what `armd` must say about it.
struct Case {
    name: &'static str,
    /// The file's bytes; `None`: the path is a directory.
    text: Option<&'static [u8]>,
    /// Texts the error must contain besides the file's path: the key and the reason.
    says: &'static [&'static str],
    /// Exit code of `--check-config` and of `--config` (2: bad configuration, 1: runtime).
    check_exit: i32,
    run_exit: i32,
}

const fn bad(name: &'static str, text: &'static str, says: &'static [&'static str]) -> Case {
    Case {
        name,
        text: Some(text.as_bytes()),
        says,
        check_exit: 2,
        run_exit: 2,
    }
}

const CASES: &[Case] = &[
    bad(
        "syntax",
        "[loop\nrate_hz = 1000\n",
        &["line 1", "unclosed table, expected `]`"],
    ),
    bad(
        "unclosed-string",
        "[daemon]\nservice_prefix = \"arm/\n",
        &["line 2", "service_prefix"],
    ),
    bad(
        "duplicate-key",
        "[loop]\nrate_hz = 1\nrate_hz = 2\n",
        &["rate_hz", "duplicate key"],
    ),
    bad(
        "unknown-key",
        "[loop]\nrate = 1000\n",
        &["unknown field `rate`", "rate_hz"],
    ),
    bad(
        "unknown-section",
        "[controler]\nkp = [1.0, 1.0, 1.0]\n",
        &["unknown field `controler`"],
    ),
    bad(
        "wrong-type",
        "[loop]\nrate_hz = \"fast\"\n",
        &["rate_hz", "invalid type: string \"fast\""],
    ),
    bad(
        "wrong-length",
        "[controller]\nkp = [60.0, 60.0]\n",
        &["kp", "invalid length 2"],
    ),
    bad(
        "rate-negative",
        "[loop]\nrate_hz = -5\n",
        &["rate_hz", "invalid value"],
    ),
    bad(
        "rate-huge",
        "[loop]\nrate_hz = 100000000000\n",
        &["rate_hz", "invalid value"],
    ),
    bad(
        "rate-zero",
        "[loop]\nrate_hz = 0\n",
        &["`loop.rate_hz`", "between 1 and 10000"],
    ),
    bad(
        "limits-inverted",
        "[limits]\nq_min_rad = [1.0, -1.0, -2.5]\nq_max_rad = [-1.0, 4.0, 2.5]\n",
        &["`limits.q_min_rad[0]`", "must be below limits.q_max_rad[0]"],
    ),
    bad(
        "limits-equal",
        "[limits]\nq_min_rad = [-3.0, 2.0, -2.5]\nq_max_rad = [3.0, 2.0, 2.5]\n",
        &["`limits.q_min_rad[1]`", "must be below"],
    ),
    bad(
        "safe-volume-inverted",
        "[limits]\nsafe_min_in = [0.0, 20.0, -5.0]\nsafe_max_in = [20.0, -20.0, 20.0]\n",
        &["`limits.safe_min_in[1]`", "must be below"],
    ),
    bad(
        "limit-infinite",
        "[limits]\nq_max_rad = [3.0, inf, 2.5]\n",
        &["`limits.q_max_rad[1]`", "finite"],
    ),
    bad(
        "speed-limit-zero",
        "[limits]\nqd_max_rad_s = [10.0, 0.0, 10.0]\n",
        &["`limits.qd_max_rad_s[1]`", "> 0"],
    ),
    bad(
        "saturation-negative",
        "[controller]\ntau_max_nm = [-5.0, 5.0, 5.0]\n",
        &["`controller.tau_max_nm[0]`", "finite number > 0, got -5"],
    ),
    bad(
        "gain-nan",
        "[controller]\nkp = [nan, 60.0, 60.0]\n",
        &["`controller.kp[0]`", "got NaN"],
    ),
    bad(
        "gain-negative",
        "[controller]\nkd = [2.0, 2.0, -2.0]\n",
        &["`controller.kd[2]`", ">= 0"],
    ),
    bad(
        "controller-unknown",
        "[controller]\nkind = \"pdd\"\n",
        &["kind", "pid-ff"],
    ),
    bad(
        "timeout-negative",
        "[daemon]\nsetpoint_timeout_ms = -5.0\n",
        &["`daemon.setpoint_timeout_ms`", "> 0"],
    ),
    bad(
        "jump-zero",
        "[daemon]\nmax_setpoint_jump_rad = 0.0\n",
        &["`daemon.max_setpoint_jump_rad`", "> 0"],
    ),
    bad(
        "prefix-empty",
        "[daemon]\nservice_prefix = \"\"\n",
        &["`daemon.service_prefix`", "1 to 64"],
    ),
    bad(
        "prefix-bad-chars",
        "[daemon]\nservice_prefix = \"arm prefix!\"\n",
        &["`daemon.service_prefix`", "arm prefix!"],
    ),
    bad(
        "priority-100",
        "[rt]\npriority = 100\n",
        &["`rt.priority`", "1 to 99"],
    ),
    bad(
        "substeps-zero",
        "[plant]\nsubsteps = 0\n",
        &["`plant.substeps`", "between 1 and 1000"],
    ),
    bad(
        "truth-p-negative",
        "[plant.truth]\np = [0.03, 0.0128, -0.0076, 0.0753, 0.0298]\n",
        &["`plant.truth.p[2]`", "finite number > 0, got -0.0076"],
    ),
    bad(
        "truth-inertia-indefinite",
        "[plant.truth]\np = [0.001, 0.001, 0.0076, 0.0753, 0.0298]\n",
        &["`plant.truth.p`", "p1·p2 must exceed p3²"],
    ),
    bad(
        "truth-friction-negative",
        "[plant.truth]\nviscous_friction = [0.04, 0.04, -0.01]\n",
        &["`plant.truth.viscous_friction[2]`", ">= 0"],
    ),
    bad(
        "truth-unknown-key",
        "[plant.truth]\nlink_length_in = 12.0\n",
        &["unknown field `link_length_in`"],
    ),
    bad(
        "delay-too-long",
        "[plant]\nactuation_delay_periods = 1000\n",
        &["`plant.actuation_delay_periods`", "between 0 and 100"],
    ),
    bad(
        "torque-quantum-negative",
        "[plant]\ntorque_quantum_nm = [0.0002, 0.0002, -0.0002]\n",
        &["`plant.torque_quantum_nm[2]`", ">= 0"],
    ),
    bad(
        "plant-unknown",
        "[plant]\nkind = \"hardware\"\n",
        &["kind", "unknown variant `hardware`"],
    ),
    bad(
        "delta-too-long",
        "[trajectory]\ndelta_s = 1.0\n",
        &["`trajectory.delta_s`", "at most 0.1"],
    ),
    bad(
        "serial-port-empty",
        "[plant]\nkind = \"serial\"\n[serial]\nport = \"\"\n",
        &["`serial.port`", "must name the serial device"],
    ),
    bad(
        "serial-baud-zero",
        "[serial]\nbaud = 0\n",
        &["`serial.baud`", "> 0"],
    ),
    Case {
        name: "serial-port-missing",
        text: Some(b"[plant]\nkind = \"serial\"\n[serial]\nport = \"/dev/armd-no-such-port\"\n"),
        says: &["`serial.port`", "/dev/armd-no-such-port", "No such file"],
        // The file is valid: the device may be plugged in later. Opening it fails at start.
        check_exit: 0,
        run_exit: 1,
    },
    Case {
        name: "not-utf8",
        text: Some(b"[loop]\nrate_hz = 1000 # \xff\xfe\n"),
        says: &["cannot read", "UTF-8"],
        check_exit: 2,
        run_exit: 2,
    },
    Case {
        name: "a-directory",
        text: None,
        says: &["cannot read", "directory"],
        check_exit: 2,
        run_exit: 2,
    },
];

/// Runs `cmd` to completion, killing it (and failing) if it is still running after 15 s:
/// a daemon that accepted a broken file would run forever.
fn run_bounded(mut cmd: Command, what: &str) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(15);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "{what}: still running after 15 s; stderr: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn assert_names(out: &Output, what: &str, path: &Path, exit: i32, says: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{what} panicked: {err}");
    assert_ne!(out.status.code(), Some(101), "{what}: {err}");
    assert_eq!(out.status.code(), Some(exit), "{what}: {err}");
    if exit == 0 {
        return;
    }
    let path = path.display().to_string();
    assert!(
        err.contains(&path),
        "{what}: the error names the file: {err}"
    );
    for s in says {
        assert!(err.contains(s), "{what}: the error says `{s}`: {err}");
    }
}

#[test]
fn every_broken_config_file_exits_non_zero_naming_file_key_and_reason() {
    let dir = scratch_dir("config-abuse");
    for case in CASES {
        let path = dir.join(format!("{}.toml", case.name));
        match case.text {
            Some(bytes) => std::fs::write(&path, bytes).unwrap(),
            None => std::fs::create_dir(&path).unwrap(),
        }
        let mut check = Command::new(bin("armd"));
        check.arg("--check-config").arg(&path);
        let what = format!("{}: --check-config", case.name);
        let out = run_bounded(check, &what);
        assert_names(&out, &what, &path, case.check_exit, case.says);
        let mut run = Command::new(bin("armd"));
        run.arg("--config")
            .arg(&path)
            .args(["--priority", "0", "--cpu", "-1", "--no-mlock"])
            .args([
                "--prefix",
                &format!("t_cfg_{}_{}/", case.name, std::process::id()),
            ]);
        let what = format!("{}: --config", case.name);
        let out = run_bounded(run, &what);
        assert_names(&out, &what, &path, case.run_exit, case.says);
    }
}

#[test]
fn a_config_file_that_does_not_exist_is_named() {
    let path = scratch_dir("config-missing").join("nowhere.toml");
    for flag in ["--check-config", "--config"] {
        let mut cmd = Command::new(bin("armd"));
        cmd.arg(flag)
            .arg(&path)
            .args(["--prefix", "t_cfg_missing/"]);
        let out = run_bounded(cmd, flag);
        assert_names(&out, flag, &path, 2, &["cannot read", "No such file"]);
    }
}
