//! The trajectory buffer end to end: real `armd`, real `arm-traj`, real iceoryx2. A client
//! stalled for less than its look-ahead leaves the path exactly as planned; a longer stall
//! empties the buffer and the daemon brings the arm to rest smoothly, reports the underrun,
//! and raises no fault.
//!
//! Stalls are SIGSTOPs of arm-traj. The tests never assume that two processes run at the same
//! time: the long stall lasts until the daemon itself reports the underrun, and every
//! assertion is on what the daemon published.

use armd_client::Connection;
use armd_ipc_types::{EventKind, Mode, State};
use armd_tests::daemon::{wait_state, Armd};
use armd_tests::traj::{self, finish};
use armd_tests::vdev::diagnostics_until;
use armd_tests::{stderr, stdout};
use serde_json::Value;
use std::process::{Child, Output};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Records every state sample it receives until stopped (it may miss some: gaps in `seq`
/// are skipped by the checks, never guessed at).
struct Recorder {
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<Vec<State>>,
}

impl Recorder {
    fn start(prefix: &str) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let (flag, prefix) = (stop.clone(), prefix.to_string());
        let thread = std::thread::spawn(move || {
            let conn = Connection::connect(&prefix, "traj-buffer-recorder").unwrap();
            let sub = conn.state_subscriber_with_buffer(1024).unwrap();
            let mut out = Vec::new();
            while !flag.load(Ordering::Relaxed) {
                sub.drain(|s| out.push(*s));
                std::thread::sleep(Duration::from_millis(5));
            }
            sub.drain(|s| out.push(*s));
            out
        });
        Self { stop, thread }
    }

    fn finish(self) -> Vec<State> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().unwrap()
    }
}

fn spawn_traj(armd: &Armd, args: &[&str]) -> Child {
    let args: Vec<&str> = ["--json"].iter().chain(args).copied().collect();
    traj::spawn(&mut traj::command(&["--prefix", &armd.prefix], None, &args))
}

fn report(out: &Output) -> Value {
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}\n{}", stdout(out), stderr(out)))
}

/// Pairs of consecutive cycles among the recorded samples.
fn consecutive(states: &[State]) -> impl Iterator<Item = (&State, &State)> {
    states
        .windows(2)
        .filter(|w| w[1].seq == w[0].seq + 1)
        .map(|w| (&w[0], &w[1]))
}

/// Largest rate of change of the desired speed between consecutive recorded cycles,
/// rad/s² (over the time that really separates them, skipped deadlines included).
fn max_desired_accel(states: &[State]) -> f64 {
    consecutive(states)
        .map(|(a, b)| {
            let dt = (b.t_ns - a.t_ns) as f64 * 1e-9;
            (0..3)
                .map(|i| (b.qd_des[i] - a.qd_des[i]).abs() / dt)
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

#[test]
fn a_client_stalled_for_less_than_its_lookahead_leaves_the_path_as_planned() {
    let armd = Armd::start("buf_stall_short", &[]);
    let conn = Connection::connect(&armd.prefix, "buf-short-test").unwrap();
    let rec = Recorder::start(&armd.prefix);
    let child = spawn_traj(&armd, &["--enable", "circle"]);
    let s = wait_state(&conn, Duration::from_secs(20), "tracking", |s| {
        s.mode == Mode::Tracking.code()
    });
    // Into the circle proper (the lead-in from the hanging pose takes 5.85 s), then stall
    // arm-traj for 500 ms, a quarter of its default 2 s look-ahead.
    wait_state(&conn, Duration::from_secs(30), "on the circle", |x| {
        x.t_ns > s.t_ns + 8_000_000_000
    });
    armd_tests::signal(child.id(), libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(500));
    armd_tests::signal(child.id(), libc::SIGCONT);
    let out = finish(child, Duration::from_secs(60));
    let states = rec.finish();
    assert!(out.status.success(), "{}\n{}", stdout(&out), stderr(&out));
    let r = report(&out);
    assert_eq!(r["completed"], Value::Bool(true), "{r}");
    assert_eq!(r["underruns"].as_u64(), Some(0), "{r}");
    assert_eq!(r["rejected"].as_u64(), Some(0), "{r}");
    // The desired tip during the circle proper lies on the report's circle: centre
    // (10, 0, 8) in, radius 4 in, in the x–z plane (computed here from the geometry, not
    // from arm-traj's plan). The lead-in ends at the top, the circle's start.
    let lead_ns = (r["lead_in_s"].as_f64().unwrap() * 1e9) as u64;
    let start = states
        .iter()
        .find(|x| x.mode == Mode::Tracking.code())
        .expect("tracking states recorded")
        .t_ns;
    let on_circle: Vec<&State> = states
        .iter()
        .filter(|x| x.mode == Mode::Tracking.code() && x.t_ns > start + lead_ns + 300_000_000)
        .collect();
    assert!(
        on_circle.len() > 5000,
        "{} samples on the circle",
        on_circle.len()
    );
    let worst = on_circle
        .iter()
        .map(|x| {
            let p = x.tip_des_in;
            let r = ((p[0] - 10.0).powi(2) + (p[2] - 8.0).powi(2)).sqrt();
            (r - 4.0).abs().max(p[1].abs())
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "desired tip off the circle by {worst} in");
    // No jump anywhere: a jump of speed would show as a huge acceleration (0.2 rad/s in a
    // period is 200 rad/s²); the lead-in (the generator's) stays within the motion limits.
    let qdd_max = armd_config::Config::default().limits.qdd_max_rad_s2;
    let bound = 1.05 * qdd_max.iter().copied().fold(0.0, f64::max);
    let accel = max_desired_accel(&states);
    assert!(accel < bound, "desired acceleration {accel} rad/s²: a jump");
    assert_eq!(states.last().unwrap().faults, 0);
}

#[test]
fn a_stall_longer_than_the_lookahead_stops_the_arm_smoothly_and_reports_the_underrun() {
    let armd = Armd::start("buf_stall_long", &[]);
    let conn = Connection::connect(&armd.prefix, "buf-long-test").unwrap();
    let events = conn.event_subscriber().unwrap();
    let rec = Recorder::start(&armd.prefix);
    let child = spawn_traj(&armd, &["--enable", "--lookahead-s", "0.2", "circle"]);
    let s = wait_state(&conn, Duration::from_secs(20), "tracking", |s| {
        s.mode == Mode::Tracking.code()
    });
    // Mid-lead-in, where the arm moves fastest (1 rad/s on joint 2).
    wait_state(&conn, Duration::from_secs(20), "moving", |x| {
        x.t_ns > s.t_ns + 3_000_000_000
    });
    armd_tests::signal(child.id(), libc::SIGSTOP);
    // Stopped until the daemon reports that the buffer ran dry, however long that takes.
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut underrun = None;
    while underrun.is_none() && Instant::now() < deadline {
        underrun = events
            .wait(Duration::from_millis(200))
            .into_iter()
            .find(|e| e.kind == EventKind::TrajectoryUnderrun.code());
    }
    let held = wait_state(&conn, Duration::from_secs(10), "hold after the stop", |x| {
        x.mode == Mode::Hold.code()
    });
    armd_tests::signal(child.id(), libc::SIGCONT);
    let out = finish(child, Duration::from_secs(30));
    let states = rec.finish();
    let underrun = underrun.expect("an underrun event");
    assert_eq!(underrun.faults, 0);
    assert_eq!(held.faults, 0, "no fault from an underrun");
    assert_eq!(held.qd_des, [0.0; 3], "at rest in hold");
    // arm-traj says what happened and exits 1.
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(stderr(&out).contains("ran dry"), "{}", stderr(&out));
    // The stop: the desired speed never jumps (at most the configured 20 rad/s², with a
    // margin for the lead-in's own acceleration, under 1 rad/s² there) and falls to zero.
    let stop: Vec<State> = states
        .iter()
        .copied()
        .filter(|x| x.t_ns >= underrun.t_ns.saturating_sub(2_000_000) && x.t_ns <= held.t_ns)
        .collect();
    assert!(stop.len() > 20, "{} samples of the stop", stop.len());
    let accel = max_desired_accel(&stop);
    assert!(
        accel
            <= 1.05
                * armd_config::Config::default()
                    .limits
                    .qdd_max_rad_s2
                    .iter()
                    .copied()
                    .fold(0.0, f64::max),
        "desired acceleration {accel} rad/s² in the stop"
    );
    let v0 = stop[0].qd_des.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        v0 > 0.1,
        "it was moving when the buffer ran dry: {v0} rad/s"
    );
    let diag = diagnostics_until(&conn, Duration::from_secs(5), "underrun counted", |d| {
        d.traj_underruns >= 1
    });
    assert_eq!(diag.traj_underruns, 1);
    assert_eq!(diag.traj_completed, 0);
}
