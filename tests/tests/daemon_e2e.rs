//! The real `armd` on the simulated plant, driven by real clients over real iceoryx2
//! services: state stream, moves, e-stop, the setpoint watchdog, setpoint validation,
//! control ownership, sd_notify and shutdown.

use armd_client::{check, command, take_control, Connection};
use armd_ipc_types::{CommandCode, EventKind, Mode, ReplyStatus, Setpoint, State};
use armd_tests::daemon::{wait_state, Armd};
use armd_tests::{bin, stderr, stdout};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const T: Duration = Duration::from_secs(2);

fn ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "stdout: {}\nstderr: {}",
        stdout(out),
        stderr(out)
    );
}

#[test]
fn state_arrives_every_period_with_contiguous_sequence_numbers() {
    let armd = Armd::start("rate", &[]);
    let conn = Connection::connect(&armd.prefix, "rate-test").unwrap();
    let sub = conn.state_subscriber().unwrap();
    let mut got: Vec<State> = Vec::with_capacity(3000);
    let deadline = Instant::now() + Duration::from_secs(10);
    while got.len() < 2000 && Instant::now() < deadline {
        sub.drain(|s| got.push(*s));
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(got.len() >= 2000, "only {} samples", got.len());
    for w in got.windows(2) {
        assert_eq!(w[1].seq, w[0].seq + 1, "gap in sequence numbers");
        // Deadlines lie on the 1 ms grid; skipped ones are counted as overruns.
        let skipped = w[1].overruns - w[0].overruns;
        assert_eq!(w[1].t_ns - w[0].t_ns, 1_000_000 * (1 + skipped));
    }
    let s = got.last().unwrap();
    assert_eq!(s.protocol_version, armd_ipc_types::PROTOCOL_VERSION);
    assert_eq!(s.mode, Mode::Disabled.code());
    assert_eq!(s.tau, [0.0; 3], "disabled means zero torque");
}

#[test]
fn move_xyz_ends_at_the_target() {
    let armd = Armd::start("move", &[]);
    ok(&armd.armctl("enable", &[]));
    ok(&armd.armctl("controller", &["model-ff"]));
    ok(&armd.armctl("move", &["--xyz", "13.5,0,8", "--duration", "2", "--wait"]));
    let conn = Connection::connect(&armd.prefix, "move-test").unwrap();
    let dist = |s: &State| {
        let d = [s.tip_in[0] - 13.5, s.tip_in[1], s.tip_in[2] - 8.0];
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    };
    let s = wait_state(
        &conn,
        Duration::from_secs(5),
        "tip within 0.01 in of (13.5, 0, 8)",
        |s| dist(s) < 0.01,
    );
    assert_eq!(s.mode, Mode::Hold.code());
    // The held pose is the IK solution of the target (DESIGN.md's check values).
    assert!(
        (s.q_des[1] - 0.367124246170104).abs() < 1e-9
            && (s.q_des[2] - 0.1337619330526).abs() < 1e-9
    );
    let status = armd.armctl("status", &["--json"]);
    ok(&status);
    assert!(stdout(&status).contains("hold"), "{}", stdout(&status));
}

#[test]
fn estop_zeroes_torque_in_the_cycle_that_handles_it_and_stays_latched() {
    let armd = Armd::start("estop", &[]);
    ok(&armd.armctl("enable", &[]));
    ok(&armd.armctl(
        "move",
        &["--joint", "0.3,2.0,1.0", "--duration", "1", "--wait"],
    ));
    let conn = Connection::connect(&armd.prefix, "estop-test").unwrap();
    let sub = conn.state_subscriber().unwrap();
    let before = sub.fresh(T).unwrap();
    assert!(
        before.tau.iter().any(|t| t.abs() > 0.05),
        "holding against gravity: {:?}",
        before.tau
    );
    let reply = conn.request(command(CommandCode::EStop), T).unwrap();
    check(&reply).unwrap();
    // Every state from the cycle that handled the e-stop on has zero torque.
    let deadline = Instant::now() + T;
    let mut seen_after = 0;
    while seen_after < 100 && Instant::now() < deadline {
        sub.drain(|s| {
            if s.seq >= reply.seq {
                assert_eq!(s.tau, [0.0; 3], "seq {} (e-stop at {})", s.seq, reply.seq);
                assert_eq!(s.mode, Mode::EStopped.code());
                seen_after += 1;
            }
        });
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(seen_after >= 100);
    let refused = armd.armctl("enable", &[]);
    assert_eq!(refused.status.code(), Some(2), "{}", stderr(&refused));
    assert!(
        stderr(&refused).contains("reset first"),
        "{}",
        stderr(&refused)
    );
    ok(&armd.armctl("reset", &[]));
    ok(&armd.armctl("enable", &[]));
}

#[test]
fn a_killed_setpoint_client_leads_to_hold_and_control_can_be_taken_again() {
    let armd = Armd::start("watchdog", &[]);
    ok(&armd.armctl("enable", &[]));
    let conn = Connection::connect(&armd.prefix, "watchdog-test").unwrap();
    let events = conn.event_subscriber().unwrap();
    let mut streamer = Command::new(bin("setpoint-stream"))
        .arg(&armd.prefix)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let tracking = wait_state(&conn, T * 2, "tracking", |s| {
        s.mode == Mode::Tracking.code()
    });
    assert_ne!(tracking.flags & armd_ipc_types::flag::CONTROL_HELD, 0);
    // A second client is refused while the streamer lives.
    let refused = conn.request(take_control(), T).unwrap();
    assert_eq!(refused.status, ReplyStatus::ControlHeld.code());
    assert_eq!(refused.holder_pid, streamer.id());
    let sub = conn.state_subscriber().unwrap();
    // Let the stream run for a while so that its setpoints show in q_des, then kill it.
    let mut states: Vec<State> = Vec::new();
    let deadline = Instant::now() + T * 2;
    while states
        .iter()
        .filter(|s| s.mode == Mode::Tracking.code())
        .count()
        < 100
        && Instant::now() < deadline
    {
        sub.drain(|s| states.push(*s));
        std::thread::sleep(Duration::from_millis(2));
    }
    streamer.kill().unwrap();
    streamer.wait().unwrap();
    let deadline = Instant::now() + T * 2;
    while !states.iter().any(|s| s.mode == Mode::Hold.code()) && Instant::now() < deadline {
        sub.drain(|s| states.push(*s));
        std::thread::sleep(Duration::from_millis(2));
    }
    let hold = states
        .iter()
        .position(|s| s.mode == Mode::Hold.code())
        .expect("hold after the kill");
    // The last new setpoint is the last change of q_des before the hold.
    let last_sp = (1..hold)
        .rev()
        .find(|&i| states[i].q_des != states[i - 1].q_des)
        .expect("setpoints before the kill");
    let waited_ms = (states[hold].t_ns - states[last_sp].t_ns) as f64 / 1e6;
    // Timeout 50 ms = 50 cycles: the 51st cycle after the last setpoint holds. Deadlines the
    // daemon skipped in between (a loaded machine) add to the time, not to the count.
    let skipped = (states[hold].overruns - states[last_sp].overruns) as f64;
    assert!(
        (51.0..=51.0 + skipped).contains(&waited_ms),
        "hold {waited_ms} ms after the last setpoint ({skipped} deadlines skipped)"
    );
    assert_eq!(
        states[hold].q_des,
        states[hold - 1].q_des,
        "holds the last setpoint's pose"
    );
    let kinds: Vec<u32> = events.wait(T).iter().map(|e| e.kind).collect();
    assert!(
        kinds.contains(&EventKind::SetpointTimeout.code()),
        "{kinds:?}"
    );
    let again = conn.request(take_control(), T).unwrap();
    check(&again).expect("control can be taken after the holder died");
}

#[test]
fn a_nan_setpoint_is_rejected_and_counted() {
    let armd = Armd::start("nan", &[]);
    ok(&armd.armctl("enable", &[]));
    let conn = Connection::connect(&armd.prefix, "nan-test").unwrap();
    let token = check(&conn.request(take_control(), T).unwrap())
        .unwrap()
        .token;
    let publisher = conn.setpoint_publisher().unwrap();
    let before = conn
        .state_subscriber_with_buffer(1)
        .unwrap()
        .fresh(T)
        .unwrap();
    let bad = Setpoint {
        token,
        seq: 1,
        q: [f64::NAN, before.q_des[1], before.q_des[2]],
        ..Setpoint::default()
    };
    let deadline = Instant::now() + T;
    while !publisher.has_subscriber() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    publisher.send(bad).unwrap();
    let s = wait_state(&conn, T, "rejection counted", |s| s.setpoints_rejected >= 1);
    assert_eq!(s.setpoints_rejected, 1);
    assert_eq!(
        s.mode,
        Mode::Hold.code(),
        "a rejected setpoint does not start tracking"
    );
    assert!(s.q_des.iter().all(|v| v.is_finite()));
}

#[test]
fn sd_notify_ready_watchdog_and_stopping_then_exit_0_on_sigterm() {
    let mut armd = Armd::start("notify", &[]);
    assert!(armd.notices().iter().any(|n| n.contains("READY=1")));
    // WATCHDOG_USEC = 200 ms: pings every 100 ms while the loop runs.
    armd.wait_notice("WATCHDOG=1", Duration::from_secs(5));
    let status = armd.terminate();
    assert_eq!(status.code(), Some(0), "exit after SIGTERM");
    armd.wait_notice("STOPPING=1", Duration::from_secs(1));
}

#[test]
fn a_second_daemon_on_the_same_prefix_is_refused() {
    let armd = Armd::start("second", &[]);
    let out = Command::new(bin("armd"))
        .args([
            "--prefix",
            &armd.prefix,
            "--priority",
            "0",
            "--cpu",
            "-1",
            "--no-mlock",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    assert!(stderr(&out).contains("already running"), "{}", stderr(&out));
    // The first daemon is unaffected.
    ok(&armd.armctl("status", &[]));
}

#[test]
fn clients_without_a_daemon_get_a_clear_error() {
    let out = Command::new(bin("armctl"))
        .args([
            "status",
            "--prefix",
            &format!("t_nodaemon_{}/", std::process::id()),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("no armd is running"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn refused_commands_name_the_reason_and_change_nothing() {
    let armd = Armd::start("refuse", &[]);
    let cases: &[(&str, &[&str], &str)] = &[
        (
            "move",
            &["--joint", "0,3.14,1.57", "--duration", "1"],
            "not enabled",
        ),
        ("reset", &[], "nothing to reset"),
    ];
    for (sub, args, why) in cases {
        let out = armd.armctl(sub, args);
        assert_eq!(out.status.code(), Some(2), "{sub}: {}", stderr(&out));
        assert!(stderr(&out).contains(why), "{sub}: {}", stderr(&out));
    }
    ok(&armd.armctl("enable", &[]));
    for (args, why) in [
        (&["--xyz", "25,0,0", "--duration", "1"][..], "reach"),
        (&["--joint", "0,5,0", "--duration", "1"][..], "joint limits"),
        (
            &["--joint", "1.5,3.14,1.57", "--duration", "0.2"][..],
            "the time-optimal move takes",
        ),
    ] {
        let out = armd.armctl("move", args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(why), "{args:?}: {}", stderr(&out));
    }
    let conn = Connection::connect(&armd.prefix, "refuse-test").unwrap();
    let mut gains = command(CommandCode::SetGains);
    gains.values = [f64::NAN; 9];
    let r = conn.request(gains, T).unwrap();
    assert_eq!(r.status, ReplyStatus::BadValue.code());
    let mut unknown = command(CommandCode::GetStatus);
    unknown.code = 999;
    assert_eq!(
        conn.request(unknown, T).unwrap().status,
        ReplyStatus::UnknownCommand.code()
    );
    let s = conn.request(command(CommandCode::GetStatus), T).unwrap();
    assert_eq!(s.mode, Mode::Hold.code());
    assert_eq!(&s.gains[0..3], &[60.0; 3], "gains unchanged");
}

#[test]
fn check_config_validates_and_names_the_key() {
    let ok_out = Command::new(bin("armd"))
        .args(["--check-config", "../config/armd.toml"])
        .output()
        .unwrap();
    assert!(ok_out.status.success(), "{}", stderr(&ok_out));
    let dir = armd_tests::scratch_dir("check-config");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[daemon]\nsetpoint_timeout_ms = -5.0\n").unwrap();
    let out = Command::new(bin("armd"))
        .arg("--check-config")
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(
        err.contains("bad.toml") && err.contains("daemon.setpoint_timeout_ms"),
        "{err}"
    );
}

#[test]
fn the_daemon_selecting_flags_go_before_or_after_the_subcommand() {
    let armd = Armd::start("e2e_global", &[]);
    let before = Command::new(bin("armctl"))
        .args([
            "--prefix",
            &armd.prefix,
            "--timeout-ms",
            "2000",
            "status",
            "--json",
        ])
        .output()
        .unwrap();
    ok(&before);
    let after = armd.armctl("status", &["--json"]);
    ok(&after);
    let mode = |o: &std::process::Output| -> serde_json::Value {
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["mode"].clone()
    };
    assert_eq!(mode(&before), mode(&after));
    // A prefix that names no daemon is said so, wherever the flag stands.
    let none = Command::new(bin("armctl"))
        .args(["--prefix", "t_nobody/", "enable"])
        .output()
        .unwrap();
    assert_eq!(none.status.code(), Some(1));
    assert!(stderr(&none).contains("t_nobody/"), "{}", stderr(&none));
    // Offline subcommands refuse them by name instead of ignoring them.
    let ik = Command::new(bin("armctl"))
        .args(["--prefix", &armd.prefix, "ik", "13.5", "0", "8"])
        .output()
        .unwrap();
    assert_eq!(ik.status.code(), Some(2));
    assert!(stderr(&ik).contains("--prefix does not apply to `armctl ik`"));
}

#[test]
fn the_limits_the_daemon_runs_with_reach_every_client() {
    let dir = armd_tests::scratch_dir("e2e_limits");
    let cfg = dir.join("armd.toml");
    std::fs::write(
        &cfg,
        "[limits]\nq_min_rad = [-2.0, -0.5, -2.0]\nqd_max_rad_s = [9.0, 8.0, 7.0]\n\
         [controller]\ntau_max_nm = [4.0, 4.5, 3.0]\n[daemon]\nmax_step_rad = 0.4\n\
         setpoint_timeout_ms = 20.4\n",
    )
    .unwrap();
    let armd = Armd::start("e2e_limits", &["--config", cfg.to_str().unwrap()]);
    // A client that connects long after the daemon published them still gets them.
    std::thread::sleep(Duration::from_millis(300));
    let out = armd.armctl("status", &["--json"]);
    ok(&out);
    let status: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let l = &status["limits"];
    assert_eq!(l["q_min_rad"], serde_json::json!([-2.0, -0.5, -2.0]), "{l}");
    assert_eq!(
        l["q_max_rad"],
        serde_json::json!([3.0, 4.0, 2.5]),
        "the default: {l}"
    );
    assert_eq!(l["qd_max_rad_s"], serde_json::json!([9.0, 8.0, 7.0]), "{l}");
    assert_eq!(l["tau_max_nm"], serde_json::json!([4.0, 4.5, 3.0]), "{l}");
    assert_eq!(l["max_step_rad"], 0.4, "{l}");
    // 20.4 ms is 21 whole cycles at 1 kHz, as the daemon counts it.
    assert_eq!(l["setpoint_timeout_ms"], 21.0, "{l}");
    assert_eq!(l["rate_hz"], 1000, "{l}");
    // The same bytes for a raw client of the service.
    let conn = Connection::connect(&armd.prefix, "t-limits").unwrap();
    let raw = conn.limits(T).unwrap().expect("limits within the timeout");
    assert_eq!(raw.qd_max_rad_s, [9.0, 8.0, 7.0]);
    assert_eq!(raw.protocol_version, armd_ipc_types::PROTOCOL_VERSION);
}
