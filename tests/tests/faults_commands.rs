//! Command abuse against the real armd: unknown codes, bad gains, bad move targets and
//! durations, bad steps, and commands while e-stopped. Each gets a reply whose status and
//! message name the reason, is counted as refused, and changes nothing: mode, controller,
//! gains, faults, control holder and the held pose read back the same.
//! (daemon_e2e.rs `refused_commands_name_the_reason_and_change_nothing` covers the
//! armctl side of a few of these.)

use armd_client::{check, command, take_control, Connection};
use armd_ipc_types::{
    text_str, Command, CommandCode as C, Mode, Reply, ReplyStatus as S, State, PROTOCOL_VERSION,
};
use armd_tests::daemon::Armd;
use std::time::{Duration, Instant};

const T: Duration = Duration::from_secs(3);

fn cmd(code: C, values: &[f64], arg: u32) -> Command {
    let mut c = command(code);
    c.values[..values.len()].copy_from_slice(values);
    c.arg = arg;
    c
}

fn raw(code: u32) -> Command {
    let mut c = command(C::GetStatus);
    c.code = code;
    c
}

/// What a refusal must leave alone, as read back over the command service and the state.
#[derive(Debug, PartialEq)]
struct Snapshot {
    mode: u32,
    controller: u32,
    gains: [f64; 9],
    faults: u32,
    holder_pid: u32,
    q_des: [f64; 3],
}

fn snapshot(conn: &Connection) -> Snapshot {
    let r = conn.request(command(C::GetStatus), T).unwrap();
    let s = latest_state(conn);
    Snapshot {
        mode: r.mode,
        controller: r.controller,
        gains: r.gains,
        faults: r.faults,
        holder_pid: r.holder_pid,
        q_des: s.q_des,
    }
}

fn latest_state(conn: &Connection) -> State {
    conn.state_subscriber_with_buffer(1)
        .unwrap()
        .fresh(T)
        .unwrap()
}

fn message(r: &Reply) -> String {
    text_str(&r.message).into_owned()
}

fn commands_refused(conn: &Connection, at_least: u64) -> u64 {
    let diag = conn.diagnostics_subscriber().unwrap();
    let deadline = Instant::now() + T;
    while Instant::now() < deadline {
        if let Some(d) = diag.next(Duration::from_millis(50)) {
            if d.commands_refused >= at_least {
                return d.commands_refused;
            }
        }
    }
    panic!("commands_refused never reached {at_least}");
}

/// `c` carrying the control token (while this client holds control, only its commands
/// change the arm); a command with a token of its own keeps it.
fn held(token: u64, mut c: Command) -> Command {
    if c.token == 0 {
        c.token = token;
    }
    c
}

/// Sends each command with `token`, checks the reply's status and message, and that
/// nothing changed.
fn refuse_all(conn: &Connection, token: u64, cases: &[(&str, Command, S, &str)]) {
    let before = snapshot(conn);
    for (what, c, status, why) in cases {
        let r = conn.request(held(token, *c), T).unwrap();
        assert_eq!(
            r.status,
            status.code(),
            "{what}: got {} ({})",
            r.status,
            message(&r)
        );
        assert_eq!(r.code, c.code, "{what}: the reply names the command");
        assert!(message(&r).contains(why), "{what}: `{}`", message(&r));
        assert_eq!(snapshot(conn), before, "{what} changed the state");
    }
}

#[test]
fn malformed_commands_get_a_reply_naming_the_reason_and_change_nothing() {
    let armd = Armd::start("cmd_bad", &[]);
    let conn = Connection::connect(&armd.prefix, "cmd-bad").unwrap();
    check(&conn.request(command(C::Enable), T).unwrap()).unwrap();
    let token = check(&conn.request(take_control(), T).unwrap())
        .unwrap()
        .token;
    let g = |kp: f64, kd: f64, ki: f64| [kp, 60.0, 60.0, kd, 2.0, 2.0, ki, 10.0, 10.0];
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    let mut release = command(C::ReleaseControl);
    release.token = token ^ 2;
    let unknown = "unknown command code";
    let bad_gain = "gains must be finite and >= 0";
    let cases: Vec<(&str, Command, S, &str)> = vec![
        ("code 0", raw(0), S::UnknownCommand, unknown),
        ("code 99", raw(99), S::UnknownCommand, unknown),
        ("code 999", raw(999), S::UnknownCommand, unknown),
        ("code u32::MAX", raw(u32::MAX), S::UnknownCommand, unknown),
        (
            "controller 6",
            cmd(C::SelectController, &[], 6),
            S::BadValue,
            "unknown controller",
        ),
        (
            "controller 9999",
            cmd(C::SelectController, &[], 9999),
            S::BadValue,
            "unknown controller",
        ),
        (
            "kp < 0",
            cmd(C::SetGains, &g(-1.0, 2.0, 10.0), 0),
            S::BadValue,
            bad_gain,
        ),
        (
            "kd NaN",
            cmd(C::SetGains, &g(60.0, nan, 10.0), 0),
            S::BadValue,
            bad_gain,
        ),
        (
            "ki inf",
            cmd(C::SetGains, &g(60.0, 2.0, inf), 0),
            S::BadValue,
            bad_gain,
        ),
        (
            "kd -0.1",
            cmd(C::SetGains, &g(60.0, -0.1, 10.0), 0),
            S::BadValue,
            bad_gain,
        ),
        (
            "kp 1e12",
            cmd(C::SetGains, &g(1e12, 2.0, 10.0), 0),
            S::BadValue,
            "out of range",
        ),
        (
            "kd 1e12",
            cmd(C::SetGains, &g(60.0, 1e12, 10.0), 0),
            S::BadValue,
            "out of range",
        ),
        (
            "ki 1e12",
            cmd(C::SetGains, &g(60.0, 2.0, 1e12), 0),
            S::BadValue,
            "out of range",
        ),
        (
            "move NaN",
            cmd(C::MoveJoint, &[nan, 3.0, 1.5, 2.0], 0),
            S::BadValue,
            "not finite",
        ),
        (
            "move inf",
            cmd(C::MoveJoint, &[0.0, inf, 1.5, 2.0], 0),
            S::BadValue,
            "not finite",
        ),
        (
            "move T NaN",
            cmd(C::MoveJoint, &[0.0, 3.0, 1.5, nan], 0),
            S::BadValue,
            "duration",
        ),
        (
            "move T -1 (0 is the time-optimal move)",
            cmd(C::MoveJoint, &[0.0, 3.0, 1.5, -1.0], 0),
            S::BadValue,
            "duration",
        ),
        (
            "move T < 0",
            cmd(C::MoveJoint, &[0.0, 3.0, 1.5, -1.0], 0),
            S::BadValue,
            "duration",
        ),
        (
            "move T 1e9",
            cmd(C::MoveJoint, &[0.0, 3.0, 1.5, 1e9], 0),
            S::BadValue,
            "max_move_s",
        ),
        (
            "move q2 > max",
            cmd(C::MoveJoint, &[0.0, 4.5, 1.5, 5.0], 0),
            S::OutsideLimits,
            "soft joint limits",
        ),
        (
            "move q1 < min",
            cmd(C::MoveJoint, &[-3.2, 3.0, 1.5, 5.0], 0),
            S::OutsideLimits,
            "soft joint limits",
        ),
        (
            "xyz NaN",
            cmd(C::MoveCartesian, &[nan, 0.0, 8.0, 2.0], 0),
            S::BadValue,
            "not finite",
        ),
        (
            "xyz far",
            cmd(C::MoveCartesian, &[25.0, 0.0, 0.0, 2.0], 0),
            S::Unreachable,
            "reach",
        ),
        (
            "xyz 1e12",
            cmd(C::MoveCartesian, &[1e12, 0.0, 0.0, 2.0], 0),
            S::Unreachable,
            "reach",
        ),
        (
            "xyz below the volume",
            cmd(C::MoveCartesian, &[10.0, 0.0, -8.0, 2.0], 0),
            S::OutsideLimits,
            "safe volume",
        ),
        (
            "step joint 0",
            cmd(C::Step, &[0.0, 0.1], 0),
            S::BadValue,
            "joint must be",
        ),
        (
            "step joint 4",
            cmd(C::Step, &[4.0, 0.1], 0),
            S::BadValue,
            "joint must be",
        ),
        (
            "step NaN",
            cmd(C::Step, &[2.0, nan], 0),
            S::BadValue,
            "not finite",
        ),
        (
            "step 0.7",
            cmd(C::Step, &[2.0, 0.7], 0),
            S::OutsideLimits,
            "max_step_rad",
        ),
        (
            "release, wrong token",
            release,
            S::NotInControl,
            "does not hold control",
        ),
    ];
    refuse_all(&conn, token, &cases);
    // ctc: its own bounds, and no integral term.
    let select_ctc = held(token, cmd(C::SelectController, &[], 5));
    check(&conn.request(select_ctc, T).unwrap()).unwrap();
    let ctc = |kp: f64, ki: f64| [kp, 1600.0, 1600.0, 80.0, 80.0, 80.0, ki, 0.0, 0.0];
    refuse_all(
        &conn,
        token,
        &[
            (
                "ctc ki > 0",
                cmd(C::SetGains, &ctc(1600.0, 1.0), 0),
                S::BadValue,
                "no integral",
            ),
            (
                "ctc kp 1e12",
                cmd(C::SetGains, &ctc(1e12, 0.0), 0),
                S::BadValue,
                "out of range",
            ),
        ],
    );
    // Every refusal was counted; the daemon still obeys a good command.
    let refused = (cases.len() + 2) as u64;
    assert_eq!(commands_refused(&conn, refused), refused);
    check(
        &conn
            .request(held(token, cmd(C::SetGains, &ctc(900.0, 0.0), 0)), T)
            .unwrap(),
    )
    .unwrap();
    assert_eq!(snapshot(&conn).gains[0], 900.0);
}

#[test]
fn while_e_stopped_only_reset_and_status_are_obeyed_and_torque_stays_zero() {
    let armd = Armd::start("cmd_estop", &[]);
    let conn = Connection::connect(&armd.prefix, "cmd-estop").unwrap();
    check(&conn.request(command(C::Enable), T).unwrap()).unwrap();
    let q = latest_state(&conn).q;
    check(&conn.request(command(C::EStop), T).unwrap()).unwrap();
    let states = conn.state_subscriber().unwrap();
    let latched = "latched fault or e-stop: reset first";
    let here = [q[0], q[1], q[2], 2.0];
    let cases: Vec<(&str, Command, S, &str)> = vec![
        ("enable", command(C::Enable), S::WrongMode, latched),
        ("disable", command(C::Disable), S::WrongMode, latched),
        ("hold", command(C::Hold), S::WrongMode, latched),
        (
            "move-joint",
            cmd(C::MoveJoint, &here, 0),
            S::WrongMode,
            latched,
        ),
        (
            "move-cartesian",
            cmd(C::MoveCartesian, &[13.5, 0.0, 8.0, 2.0], 0),
            S::WrongMode,
            latched,
        ),
        (
            "select ctc",
            cmd(C::SelectController, &[], 5),
            S::WrongMode,
            latched,
        ),
        (
            "set gains",
            cmd(
                C::SetGains,
                &[30.0, 30.0, 30.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
                0,
            ),
            S::WrongMode,
            latched,
        ),
        ("step", cmd(C::Step, &[2.0, 0.1], 0), S::WrongMode, latched),
    ];
    // Nobody holds control here: no token needed.
    refuse_all(&conn, 0, &cases);
    let mut seen = 0;
    states.drain(|s| {
        assert_eq!(s.mode, Mode::EStopped.code(), "seq {}", s.seq);
        assert_eq!(s.tau, [0.0; 3], "seq {}: torque while e-stopped", s.seq);
        seen += 1;
    });
    assert!(seen > 0);
    // A repeated e-stop is accepted (it is always safe); reset leads to disabled, and the
    // commands refused above work again.
    check(&conn.request(command(C::EStop), T).unwrap()).unwrap();
    check(&conn.request(command(C::Reset), T).unwrap()).unwrap();
    check(&conn.request(cmd(C::SelectController, &[], 1), T).unwrap()).unwrap();
    let r = conn.request(command(C::Enable), T).unwrap();
    check(&r).unwrap();
    assert_eq!((r.mode, r.controller, r.faults), (Mode::Hold.code(), 1, 0));
}

/// Sends `cmd` exactly as given (no protocol version, pid or name filled in), over a raw
/// iceoryx2 client, and waits for the reply.
fn raw_request(prefix: &str, cmd: Command) -> Reply {
    use iceoryx2::prelude::*;
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap();
    let name = armd_ipc_types::service::name(prefix, armd_ipc_types::service::COMMAND);
    let svc = node
        .service_builder(&ServiceName::new(&name).unwrap())
        .request_response::<Command, Reply>()
        .open()
        .unwrap();
    let client = svc.client_builder().create().unwrap();
    let pending = client.send_copy(cmd).unwrap();
    let deadline = Instant::now() + T;
    while Instant::now() < deadline {
        if let Some(r) = pending.receive().unwrap() {
            return *r.payload();
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    panic!("no reply to the raw command");
}

#[test]
fn a_command_of_another_protocol_version_is_refused_naming_it_and_changes_nothing() {
    let armd = Armd::start("cmd_proto", &[]);
    let conn = Connection::connect(&armd.prefix, "cmd-proto").unwrap();
    let before = snapshot(&conn);
    for version in [0, PROTOCOL_VERSION - 1, PROTOCOL_VERSION + 1, u32::MAX] {
        let mut enable = command(C::Enable);
        enable.protocol_version = version;
        let r = raw_request(&armd.prefix, enable);
        assert_eq!(r.status, S::ProtocolMismatch.code(), "version {version}");
        assert!(
            message(&r).contains("another armd protocol version"),
            "{}",
            message(&r)
        );
        assert_eq!(r.protocol_version, armd_ipc_types::PROTOCOL_VERSION);
        assert_eq!(
            snapshot(&conn),
            before,
            "version {version} changed the state"
        );
    }
    assert_eq!(commands_refused(&conn, 4), 4);
}
