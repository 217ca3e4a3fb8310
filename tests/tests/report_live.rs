//! `armctl report --live` against a real armd on the simulated plant: the step rows it runs
//! through the daemon match the offline (model) rows within stated tolerances, the rows that
//! need raised limits are skipped, the tracking experiments streamed through the daemon's
//! trajectory buffer track as the model does (the figure-eight run or skipped, said why), the daemon's controller and gains are as before, and it
//! refuses, with nothing moved, where another client holds control or where it could not ask.

use armd_client::{check, command, take_control, Connection};
use armd_core::metrics::{step_metrics, StepMetrics, TrackingAccumulator, TrackingMetrics};
use armd_core::model::Kinematics;
use armd_core::Joints;
use armd_ipc_types::{CommandCode as C, Reply, State};
use armd_tests::daemon::{assert_settings_unchanged, Armd};
use armd_tests::{bin, col, read_csv, scratch_dir, stderr};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

const T: Duration = Duration::from_secs(3);
/// The report's step (experiments.rs) from (0, 0, 0).
const STEP_RAD: f64 = 0.5;

/// `armctl report --live` on `armd`'s prefix into `dir`, stdin not a terminal.
fn report_command(armd: &Armd, dir: &Path, extra: &[&str]) -> Command {
    let mut cmd = Command::new(bin("armctl"));
    cmd.args(["report", "--live", "--prefix", &armd.prefix, "--out"])
        .arg(dir)
        .args(extra)
        .stdin(Stdio::null());
    cmd
}

fn report(armd: &Armd, dir: &Path, extra: &[&str]) -> Output {
    report_command(armd, dir, extra)
        .output()
        .expect("spawn armctl")
}

fn status(conn: &Connection) -> Reply {
    check(&conn.request(command(C::GetStatus), T).expect("status"))
        .expect("status ok")
        .to_owned()
}

fn state(conn: &Connection) -> State {
    let sub = conn.state_subscriber_with_buffer(1).unwrap();
    sub.next(T).expect("a state")
}

/// Per joint: a CSV's step metrics, as `armctl sim --metrics` measures them.
fn metrics(file: &Path) -> Vec<StepMetrics> {
    let (h, rows) = read_csv(&std::fs::read_to_string(file).expect("a CSV"));
    let t: Vec<f64> = rows.iter().map(|r| r[col(&h, "t")]).collect();
    (0..3)
        .map(|j| {
            let y: Vec<f64> = rows
                .iter()
                .map(|r| r[col(&h, &format!("q{}", j + 1))])
                .collect();
            step_metrics(j + 1, &t, &y, 0.0, STEP_RAD)
        })
        .collect()
}

/// A CSV's tracking errors, by the function the report uses (measured against desired θ,
/// through the shipped model's kinematics).
/// Also the first row's measured and desired θ.
fn tracking(file: &Path) -> (TrackingMetrics, [Joints; 2]) {
    let (h, rows) = read_csv(&std::fs::read_to_string(file).expect("a CSV"));
    let kin = Kinematics::new(armd_config::Config::default().model.link_length_in);
    let joints = |r: &[f64], name: &str| {
        Joints::from(std::array::from_fn(|j| {
            r[col(&h, &format!("{name}{}", j + 1))]
        }))
    };
    let mut acc = TrackingAccumulator::default();
    for r in &rows {
        acc.add(&kin, &joints(r, "q"), &joints(r, "q_des"));
    }
    let first = [joints(&rows[0], "q"), joints(&rows[0], "q_des")];
    (acc.finish(), first)
}

/// The tracking experiments: live metrics beside the model's, the live CSV starting at the
/// start pose, the figure-eight run or skipped with its reason.
fn tracking_rows_match(dir: &Path, md: &str) {
    for name in ["cubic", "circle"] {
        let (live, [q, q_des]) = tracking(&dir.join(format!("{name}-live.csv")));
        let (model, [start, _]) = tracking(&dir.join(format!("{name}.csv")));
        // The first row is the start pose: the desired θ is the plan's start, the pose the
        // daemon held after the move to the offline --q0 (the move ends there exactly), and
        // the measured θ sags from it by the hold's steady-state error under gravity, a few
        // milliradians at the default gains.
        let sag = (q - start).amax();
        assert!(
            (q_des - start).amax() < 1e-6,
            "{name}: q_des {q_des:?} against {start:?}"
        );
        assert!(sag < 0.01, "{name}: q {q:?} against {start:?}");
        // The same trajectory (the daemon interpolates the 100 Hz points exactly to 1e-9
        // rad) on the same model at the same rate, but not from the same controller state:
        // offline starts with an empty integrator, so its first second carries the gravity
        // sag that the live arm's integrator, charged during the hold at the start pose, has
        // already taken up. The live errors come out lower by up to a third (the cubic's
        // RMS, 0.0018 against 0.0027 rad); 40 % of the model's error, and at least 1e-4 rad
        // and 0.002 in, the errors' own scale, bound that.
        let close = |what: &str, l: f64, m: f64, floor: f64| {
            assert!(
                (l - m).abs() <= (0.4 * m).max(floor),
                "{name} {what}: live {l} against model {m}"
            );
        };
        close(
            "rms joint (rad)",
            live.rms_joint_rad,
            model.rms_joint_rad,
            1e-4,
        );
        close(
            "max joint (rad)",
            live.max_joint_rad,
            model.max_joint_rad,
            1e-4,
        );
        close(
            "rms Cartesian (in)",
            live.rms_cartesian_in,
            model.rms_cartesian_in,
            0.002,
        );
        close(
            "max Cartesian (in)",
            live.max_cartesian_in,
            model.max_cartesian_in,
            0.002,
        );
    }
    let run = dir.join("infinity-live.csv").exists();
    let skipped = "- Figure-eight, PID + feed-forward: not run live: armd-plan refuses it";
    assert!(
        run != md.contains(skipped),
        "the figure-eight is run or skipped, said why:\n{md}"
    );
    assert!(md.contains("RMS live"), "{md}");
}

/// Live against model, one metric of one joint, within `tol` (absolute).
fn near(row: usize, what: &str, live: Option<f64>, model: Option<f64>, tol: f64) {
    match (live, model) {
        (Some(l), Some(m)) => assert!(
            (l - m).abs() <= tol,
            "row {row} {what}: live {l} against model {m}, more than {tol} apart"
        ),
        (l, m) => assert_eq!(l.is_some(), m.is_some(), "row {row} {what}: {l:?} vs {m:?}"),
    }
}

#[test]
fn live_yes_gives_the_model_s_step_and_tracking_rows_skips_raised_ones_and_restores_the_daemon() {
    let armd = Armd::start("report_live", &[]);
    let conn = Connection::connect(&armd.prefix, "t-observer").unwrap();
    let before = status(&conn);
    let dir = scratch_dir("report_live").join("out");
    let out = report(&armd, &dir, &["--yes"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let after = status(&conn);
    assert_eq!(
        (after.controller, after.gains, after.holder_pid),
        (before.controller, before.gains, 0),
        "the controller and gains are restored and control released"
    );
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    // Rows 1 and 2 need joint 1 above the shipped 14 rad/s: skipped, said why.
    for (n, kp) in [(1, 30), (2, 60)] {
        assert!(!dir.join(format!("step-row{n}-live.csv")).exists());
        let line = format!("- Table 2.1 row {n}: Kp {kp}, Kd 0, Ki 0: not run live:");
        assert!(md.contains(&line), "{line} missing:\n{md}");
    }
    assert!(md.contains("never raises a safety setting"), "{md}");
    for n in 3..=7 {
        let live = metrics(&dir.join(format!("step-row{n}-live.csv")));
        let model = metrics(&dir.join(format!("step-row{n}.csv")));
        for (l, m) in live.iter().zip(&model) {
            // Rise: the three joints' steps reach the daemon in consecutive cycles (up to a
            // few ms apart) where the model takes them in one; the rise is measured between
            // 10 % and 90 %, so that offset mostly cancels: 10 ms.
            near(n, "rise (s)", l.rise_time_s, m.rise_time_s, 0.010);
            // The live arm starts where the move left it, sagging by the hold's steady-state
            // error, not exactly at (0, 0, 0) as the model does: 3 points of overshoot and
            // 1 point of steady-state error (of the 0.5 rad step).
            near(n, "overshoot (%)", l.overshoot_pct, m.overshoot_pct, 3.0);
            near(
                n,
                "steady-state error (%)",
                l.steady_state_error_pct,
                m.steady_state_error_pct,
                1.0,
            );
        }
    }
    assert!(md.contains("rise (ms) live"), "{md}");
    tracking_rows_match(&dir, &md);
}

/// Nothing changed: the mode, controller, gains, holder and the commanded pose.
fn unchanged(conn: &Connection, before: &Reply, pose: &State) {
    assert_settings_unchanged(conn, before, "armctl report --live");
    assert_eq!(state(conn).q_des, pose.q_des, "the arm's setpoint moved");
}

#[test]
fn live_refuses_while_another_client_holds_control_and_nothing_moves() {
    let armd = Armd::start("report_live_held", &[]);
    let holder = Connection::connect(&armd.prefix, "t-holder").unwrap();
    check(&holder.request(command(C::Enable), T).unwrap()).unwrap();
    check(&holder.request(take_control(), T).unwrap()).unwrap();
    let (before, pose) = (status(&holder), state(&holder));
    let dir = scratch_dir("report_live_held").join("out");
    let out = report(&armd, &dir, &["--yes"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let named = format!("control is held by t-holder (pid {})", std::process::id());
    assert!(err.contains(&named), "the refusal names the holder: {err}");
    assert!(!dir.join("report.md").exists());
    unchanged(&holder, &before, &pose);
}

#[test]
fn live_without_yes_on_a_non_terminal_stdin_refuses_before_anything_moves() {
    let armd = Armd::start("report_live_ask", &[]);
    let conn = Connection::connect(&armd.prefix, "t-observer").unwrap();
    check(&conn.request(command(C::Enable), T).unwrap()).unwrap();
    let (before, pose) = (status(&conn), state(&conn));
    let dir = scratch_dir("report_live_ask").join("out");
    let out = report(&armd, &dir, &[]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("stdin is not a terminal: pass --yes"), "{err}");
    assert!(!dir.exists(), "nothing is written either");
    unchanged(&conn, &before, &pose);
}

#[test]
fn ctrl_c_during_a_live_row_gives_back_the_controller_the_gains_and_control() {
    let armd = Armd::start("report_live_int", &[]);
    let conn = Connection::connect(&armd.prefix, "t-observer").unwrap();
    let before = status(&conn);
    let dir = scratch_dir("report_live_int").join("out");
    let child = report_command(&armd, &dir, &["--yes"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn armctl");
    // Row 3 runs pd with Kd 1: the report has changed the daemon's controller and gains.
    let deadline = std::time::Instant::now() + Duration::from_secs(120);
    let pd = armd_ipc_types::ControllerCode::Pd.code();
    while status(&conn).controller != pd {
        assert!(std::time::Instant::now() < deadline, "row 3 never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    armd_tests::signal(child.id(), libc::SIGINT);
    let out = child.wait_with_output().expect("armctl ends");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    let after = status(&conn);
    assert_eq!(
        (after.controller, after.gains, after.holder_pid),
        (before.controller, before.gains, 0),
        "restored and released on Ctrl-C: {err}"
    );
}
