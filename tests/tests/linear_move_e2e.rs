//! `armctl move --xyz … --linear` against the real `armd` on the simulated plant: the
//! desired tip (FK of the daemon's q_des, cycle by cycle) stays on the straight line and
//! ends at the target; a line the daemon's limits refuse moves nothing; the flags that do
//! not go with --linear are refused by name.

use armd_client::Connection;
use armd_core::model::Kinematics;
use armd_core::{Cartesian, Joints};
use armd_ipc_types::{Mode, State};
use armd_tests::daemon::{wait_state, Armd};
use armd_tests::{scratch_dir, stderr, stdout};
use std::process::Output;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// As arm_traj_e2e's daemons: a speed limit of 40 rad/s, so that the speed the daemon
/// estimates after skipped deadlines on a loaded machine does not fault a slow arm (the
/// line's own joints stay far below the shipped limits).
const CONFIG: &str = "[limits]\nqd_max_rad_s = [40.0, 40.0, 40.0]\n";
const START: [f64; 3] = [10.0, -2.0, 8.0];
const TARGET: [f64; 3] = [13.0, 3.0, 11.0];
/// Between the 100 points a second armctl sends (exact q, q̇, q̈ on the line), the daemon
/// interpolates with the quintic through them: off the line by O(q⁽⁶⁾·h⁶) and, across the
/// profile's jerk switches, by about Δjerk·h³/100 ≈ 1e-5 in for 1000 in/s³ over h = 10 ms.
const ON_LINE_IN: f64 = 1e-3;

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "stdout: {}\nstderr: {}",
        stdout(out),
        stderr(out)
    );
}

/// A daemon with [`CONFIG`], enabled, its tip moved to [`START`] (by the daemon's own move).
fn start(test: &str) -> Armd {
    let config = scratch_dir(test).join("armd.toml");
    std::fs::write(&config, CONFIG).unwrap();
    let armd = Armd::start(test, &["--config", config.to_str().unwrap()]);
    ok(&armd.armctl("enable", &[]));
    let xyz = format!("{},{},{}", START[0], START[1], START[2]);
    ok(&armd.armctl("move", &["--xyz", &xyz, "--duration", "2", "--wait"]));
    armd
}

/// Records every state received until stopped.
fn record(prefix: &str, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<Vec<State>> {
    let prefix = prefix.to_string();
    std::thread::spawn(move || {
        let conn = Connection::connect(&prefix, "linear-recorder").unwrap();
        let sub = conn.state_subscriber_with_buffer(1024).unwrap();
        let mut out = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            sub.drain(|s| out.push(*s));
            std::thread::sleep(Duration::from_millis(5));
        }
        sub.drain(|s| out.push(*s));
        out
    })
}

/// Distance of `p` from the line through `a` and `b`.
fn off_line(p: &Cartesian, a: &Cartesian, b: &Cartesian) -> f64 {
    (p - a).cross(&(b - a)).norm() / (b - a).norm()
}

fn tip(q: [f64; 3]) -> Cartesian {
    Kinematics::default().fk(&Joints::from(q))
}

#[test]
fn the_desired_tip_follows_the_straight_line_and_ends_at_the_target() {
    let armd = start("linear_line");
    let conn = Connection::connect(&armd.prefix, "linear-line-test").unwrap();
    let before = wait_state(&conn, Duration::from_secs(3), "hold", |s| {
        s.mode == Mode::Hold.code()
    });
    let a = tip(before.q_des);
    assert!((a - Cartesian::from(START)).norm() < 1e-9, "{a:?}");
    let b = Cartesian::from(TARGET);

    let stop = Arc::new(AtomicBool::new(false));
    let recorder = record(&armd.prefix, stop.clone());
    std::thread::sleep(Duration::from_millis(100));
    let target = format!("{},{},{}", TARGET[0], TARGET[1], TARGET[2]);
    let out = armd.armctl("move", &["--xyz", &target, "--linear"]);
    stop.store(true, Ordering::Relaxed);
    let states = recorder.join().unwrap();
    ok(&out);
    assert!(stdout(&out).contains("done in"), "{}", stdout(&out));

    let tracking: Vec<&State> = states
        .iter()
        .filter(|s| s.mode == Mode::Tracking.code())
        .collect();
    // The optimum at the default path limits: 6.56 in at 10 in/s, 50 in/s², 500 in/s³ is
    // L/v + v/a + a/j = 0.956 s, some 956 cycles; allow for samples this reader missed.
    assert!(tracking.len() > 300, "{} tracking states", tracking.len());
    let worst = tracking
        .iter()
        .map(|s| off_line(&tip(s.q_des), &a, &b))
        .fold(0.0, f64::max);
    assert!(
        worst < ON_LINE_IN,
        "the desired tip is {worst} in off the line"
    );
    // Along the line from the start towards the target, never past either end.
    let along = |s: &State| (tip(s.q_des) - a).dot(&(b - a)) / (b - a).norm();
    let length = (b - a).norm();
    assert!(tracking
        .iter()
        .all(|s| (-ON_LINE_IN..=length + ON_LINE_IN).contains(&along(s))));

    let end = wait_state(&conn, Duration::from_secs(3), "hold at the end", |s| {
        s.mode == Mode::Hold.code()
    });
    assert!(
        (tip(end.q_des) - b).norm() < 1e-9,
        "ends at {:?}",
        tip(end.q_des)
    );
}

#[test]
fn a_refused_line_moves_nothing_and_says_why() {
    let armd = start("linear_refused");
    let conn = Connection::connect(&armd.prefix, "linear-refused-test").unwrap();
    let before = wait_state(&conn, Duration::from_secs(3), "hold", |s| {
        s.mode == Mode::Hold.code()
    });
    // Out past the 20 in reach: a joint's acceleration or jerk breaks the daemon's motion
    // limits on the way, and the refusal names the time, the joint, the key and the tip.
    let out = armd.armctl("move", &["--xyz", "10,-2,25", "--linear"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let e = stderr(&out);
    assert!(e.contains("linear move refused: at t = "), "{e}");
    assert!(e.contains("joint ") && e.contains("(limits."), "{e}");
    assert!(e.contains("the tip would be at ("), "{e}");
    // Shorter than the optimum: refused, naming it.
    let out = armd.armctl(
        "move",
        &["--xyz", "12,-2,8", "--linear", "--duration", "0.1"],
    );
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("shorter than the fastest"),
        "{}",
        stderr(&out)
    );

    let after = wait_state(&conn, Duration::from_secs(3), "a later state", |s| {
        s.seq > before.seq + 100
    });
    assert_eq!(after.mode, Mode::Hold.code());
    assert_eq!(after.q_des, before.q_des, "the held pose moved");
    assert_eq!(after.traj_seq, before.traj_seq, "points were sent");
}

#[test]
fn linear_goes_with_xyz_only() {
    let out = armd_tests::armctl_on("t_linear_flags/", "move", &["--joint", "0,1,1", "--linear"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("cannot be used with") && stderr(&out).contains("--linear"),
        "{}",
        stderr(&out)
    );
    // A speed scale is in (0, 1], with or without --linear: refused before connecting.
    for scale in ["1.5", "0"] {
        let out = armd_tests::armctl_on(
            "t_linear_flags/",
            "move",
            &["--xyz", "10,0,8", "--linear", "--speed-scale", scale],
        );
        assert_eq!(out.status.code(), Some(2));
        let e = stderr(&out);
        assert!(e.contains("--speed-scale") && e.contains("(0, 1]"), "{e}");
    }
}
