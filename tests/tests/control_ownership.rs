//! Who may command the arm, against the real armd: while a client holds control, every
//! command that changes the motion, the controller, the gains or the mode is refused unless
//! it carries the holder's token, and the refusal names the holder; e-stop is accepted from
//! anyone; status and monitors are unaffected; a holder that died blocks nobody.

use armd_client::{check, command, move_joint, set_gains, take_control, Connection, Gains};
use armd_ipc_types::{CommandCode as C, ControllerCode, Mode, ReplyStatus};
use armd_tests::daemon::{assert_settings_unchanged, wait_state, Armd};
use armd_tests::stderr;
use std::io::{BufRead, BufReader};
use std::time::Duration;

const T: Duration = Duration::from_secs(3);

/// `armctl` commands a second operator might type, each of which would change the arm.
const CHANGES: &[(&str, &[&str])] = &[
    ("move", &["--xyz", "12,0,6", "--duration", "2"]),
    ("move", &["--joint", "0.1,1.4,-0.3", "--duration", "2"]),
    ("controller", &["off"]),
    ("gains", &["--kp", "1"]),
    ("disable", &[]),
    ("enable", &[]),
    ("hold", &[]),
    ("reset", &[]),
    ("step", &["--joint", "2", "--size", "0.05"]),
];

fn status(conn: &Connection) -> armd_ipc_types::Reply {
    conn.request(command(C::GetStatus), T).expect("status")
}

#[test]
fn while_a_client_holds_control_other_clients_cannot_change_the_arm_but_can_e_stop_it() {
    let armd = Armd::start("ownership", &[]);
    let holder = Connection::connect(&armd.prefix, "t-holder").unwrap();
    check(&holder.request(command(C::Enable), T).unwrap()).unwrap();
    let token = check(&holder.request(take_control(), T).unwrap())
        .unwrap()
        .token;
    let before = status(&holder);
    let named = format!("held by t-holder (pid {})", std::process::id());
    for (sub, args) in CHANGES {
        let out = armd.armctl(sub, args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "armctl {sub} {args:?}: {err}");
        assert!(
            err.contains("control is held by another client"),
            "{sub}: {err}"
        );
        assert!(
            err.contains(&named),
            "armctl {sub}: the refusal names the holder: {err}"
        );
        assert_settings_unchanged(&holder, &before, &format!("armctl {sub}"));
    }
    // Reads are never affected.
    let st = armd.armctl("status", &["--json"]);
    assert!(st.status.success(), "{}", stderr(&st));
    // Every refusal is counted (status shows the diagnostics at 10 Hz: wait for them).
    let refused = |out: &std::process::Output| -> u64 {
        let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        j["ipc"]["commands_refused"].as_u64().unwrap_or(0)
    };
    let mut counted = refused(&st);
    let deadline = std::time::Instant::now() + T;
    while counted < CHANGES.len() as u64 && std::time::Instant::now() < deadline {
        counted = refused(&armd.armctl("status", &["--json"]));
    }
    assert_eq!(
        counted,
        CHANGES.len() as u64,
        "commands_refused in status --json"
    );

    // The holder's own commands, carrying its token, are accepted.
    let with_token = |mut c: armd_ipc_types::Command| {
        c.token = token;
        holder.request(c, T).unwrap()
    };
    let moved = with_token(move_joint([0.1, 1.4, -0.3], 1.0));
    assert_eq!(moved.status, ReplyStatus::Ok.code(), "{moved:?}");
    let mut pd = command(C::SelectController);
    pd.arg = ControllerCode::Pd.code();
    assert_eq!(with_token(pd).status, ReplyStatus::Ok.code());
    assert_eq!(with_token(command(C::Hold)).status, ReplyStatus::Ok.code());
    // Held mid-move, the arm first stops (jerk-limited, mode moving), then holds.
    wait_state(&holder, T, "held after the stop", |s| {
        s.mode == Mode::Hold.code()
    });
    let gains = set_gains(&Gains::from_values(&status(&holder).gains));
    assert_eq!(with_token(gains).status, ReplyStatus::Ok.code());
    let step = armd_client::with_values(command(C::Step), &[2.0, 0.05]);
    assert_eq!(with_token(step).status, ReplyStatus::Ok.code());
    assert_eq!(
        with_token(command(C::Enable)).status,
        ReplyStatus::Ok.code()
    );
    assert_eq!(
        with_token(command(C::Disable)).status,
        ReplyStatus::Ok.code()
    );
    assert_eq!(
        with_token(command(C::Enable)).status,
        ReplyStatus::Ok.code()
    );

    // E-stop from a client that does not hold control.
    let out = armd.armctl("estop", &[]);
    assert!(out.status.success(), "estop: {}", stderr(&out));
    assert_eq!(status(&holder).mode, Mode::EStopped.code());
    let refused = armd.armctl("reset", &[]);
    assert_eq!(refused.status.code(), Some(2), "{}", stderr(&refused));
    assert_eq!(with_token(command(C::Reset)).status, ReplyStatus::Ok.code());
    assert_eq!(status(&holder).mode, Mode::Disabled.code());
}

#[test]
fn a_holder_that_died_blocks_nobody() {
    let armd = Armd::start("ownership_dead", &[]);
    // A separate process takes control and is killed without releasing it.
    let mut holder = std::process::Command::new(armd_tests::bin("lifecycle-client"))
        .args(["hold", &armd.prefix])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("spawn the holder");
    // Its first line comes once control is granted (or the pipe closes if it failed).
    let mut line = String::new();
    BufReader::new(holder.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert_eq!(line.trim(), "holding");
    let conn = Connection::connect(&armd.prefix, "t-observer").unwrap();
    let refused = armd.armctl("enable", &[]);
    assert_eq!(refused.status.code(), Some(2), "{}", stderr(&refused));
    assert!(stderr(&refused).contains("lc-hold"), "{}", stderr(&refused));
    holder.kill().unwrap();
    holder.wait().unwrap();
    let out = armd.armctl("enable", &[]);
    assert!(
        out.status.success(),
        "enable after the holder died: {}",
        stderr(&out)
    );
    let r = status(&conn);
    assert_eq!((r.mode, r.holder_pid), (Mode::Hold.code(), 0));
}
