//! `armctl jog` against a real armd on the simulated plant: it moves the joint at the asked
//! speed, Ctrl-C (SIGINT) stops it smoothly into Hold, and a client that stops sending
//! (SIGSTOP) makes the daemon stop the arm by itself.

use armd_client::Connection;
use armd_config::Config;
use armd_ipc_types::{EventKind, Mode, State};
use armd_tests::daemon::{wait_state, Armd};
use armd_tests::{bin, finish, signal, stderr, stdout};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Generous: the machine is shared.
const T: Duration = Duration::from_secs(20);

fn ok(out: &std::process::Output) {
    assert!(out.status.success(), "{}", stderr(out));
}

fn spawn_jog(armd: &Armd, args: &[&str]) -> Child {
    Command::new(bin("armctl"))
        .args(["jog", "--prefix", &armd.prefix])
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn armctl jog")
}

/// Every state from now until `until` holds (or `T` passes), oldest first.
fn record(conn: &Connection, until: impl Fn(&State) -> bool) -> Vec<State> {
    let sub = conn.state_subscriber_with_buffer(256).unwrap();
    let deadline = Instant::now() + T;
    let mut out: Vec<State> = Vec::new();
    while Instant::now() < deadline {
        let mut done = false;
        armd_client::StateFeed::drain(&sub, &mut |s| {
            out.push(*s);
            done |= until(s);
        });
        if done {
            return out;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!(
        "not reached within {T:?}; last state {:?}",
        out.last().copied()
    );
}

/// Waits until joint 1's desired speed is `speed` and the measured one follows it.
fn wait_cruising(conn: &Connection, speed: f64) -> State {
    wait_state(conn, T, "cruising at the jog speed", |s| {
        s.mode == Mode::Moving.code()
            && (s.qd_des[0] - speed).abs() < 1e-9
            && s.qdd_des[0].abs() < 1e-9
            && (s.qd[0] - speed).abs() < 0.1 * speed.abs()
    })
}

#[test]
fn armctl_jog_moves_the_joint_at_the_asked_speed_and_sigint_stops_it_smoothly_into_hold() {
    let armd = Armd::start("jog_sigint", &[]);
    ok(&armd.armctl("enable", &[]));
    let conn = Connection::connect(&armd.prefix, "jog-sigint-test").unwrap();
    let speed = 0.5;
    let child = spawn_jog(&armd, &["--joint", "1", "--speed", "0.5"]);
    let cruising = wait_cruising(&conn, speed);
    // At the speed for a while: the desired angle advances by speed × time, exactly, and
    // joints 2 and 3 stay put.
    let states: Vec<State> = record(&conn, |s| s.t_ns >= cruising.t_ns + 300_000_000)
        .into_iter()
        .filter(|s| s.t_ns >= cruising.t_ns)
        .collect();
    let (a, b) = (states.first().unwrap(), states.last().unwrap());
    let dt = (b.t_ns - a.t_ns) as f64 * 1e-9;
    let rate = (b.q_des[0] - a.q_des[0]) / dt;
    assert!((rate - speed).abs() < 1e-6, "{rate} rad/s over {dt} s");
    assert_eq!((a.q_des[1], a.q_des[2]), (b.q_des[1], b.q_des[2]));
    assert!(states.iter().all(|s| s.mode == Mode::Moving.code()));
    signal(child.id(), libc::SIGINT);
    let stop = record(&conn, |s| s.mode == Mode::Hold.code());
    let out = finish(child, T, "armctl jog");
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stdout(&out).contains("stopped (interrupted) at q = "),
        "{}",
        stdout(&out)
    );
    // Smoothly: the desired speed falls from the jog's to 0 without reversing, the
    // acceleration within the motion limit, and the arm holds where the stop ended.
    let l = Config::default().limits;
    for s in &stop {
        assert!(s.qd_des[0] >= -1e-9 && s.qd_des[0] <= speed + 1e-9, "{s:?}");
        assert!(s.qdd_des[0].abs() <= l.qdd_max_rad_s2[0] * 1.001, "{s:?}");
    }
    let held = stop.last().unwrap();
    assert_eq!(held.qd_des, [0.0; 3]);
    let after = wait_state(&conn, T, "holding", |s| s.seq > held.seq + 100);
    assert_eq!(after.mode, Mode::Hold.code());
    assert_eq!(after.q_des, held.q_des);
    // armctl gave control back.
    let status = conn
        .request(
            armd_client::command(armd_ipc_types::CommandCode::GetStatus),
            T,
        )
        .unwrap();
    assert_eq!(status.holder_pid, 0);
}

#[test]
fn a_jogging_client_that_stops_sending_makes_the_daemon_stop_the_arm_by_itself() {
    let armd = Armd::start("jog_sigstop", &[]);
    ok(&armd.armctl("enable", &[]));
    let conn = Connection::connect(&armd.prefix, "jog-sigstop-test").unwrap();
    let events = conn.event_subscriber().unwrap();
    let child = spawn_jog(&armd, &["--joint", "1", "--speed", "-0.4"]);
    let cruising = wait_cruising(&conn, -0.4);
    signal(child.id(), libc::SIGSTOP);
    // The daemon's own watchdog: the lapse event, then Hold, while armctl is frozen.
    let held = wait_state(&conn, T, "held after the lapse", |s| {
        s.mode == Mode::Hold.code() && s.seq > cruising.seq
    });
    let deadline = Instant::now() + T;
    let lapse = loop {
        assert!(Instant::now() < deadline, "no jog keep-alive lapsed event");
        let found = events
            .wait(Duration::from_millis(100))
            .into_iter()
            .find(|e| e.kind == EventKind::JogTimeout.code());
        if let Some(e) = found {
            break e;
        }
    };
    assert_eq!(lapse.mode, Mode::Moving.code());
    assert!(lapse.t_ns > cruising.t_ns && lapse.t_ns <= held.t_ns);
    // Woken, armctl sees that its keep-alive came too late and ends without starting the
    // arm again.
    signal(child.id(), libc::SIGCONT);
    let out = finish(child, T, "armctl jog");
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stdout(&out).contains("keep-alive late"), "{}", stdout(&out));
    let after = wait_state(&conn, T, "still holding", |s| s.seq > held.seq + 100);
    assert_eq!(after.mode, Mode::Hold.code());
    assert_eq!(after.q_des, held.q_des);
}
