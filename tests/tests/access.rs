//! Access: a process of another user cannot reach the daemon. iceoryx2 keeps its files
//! owner-only, so a client running as `nobody` can neither connect, read state, command nor
//! publish setpoints, and the daemon sees nothing of it; the same helper run as the
//! daemon's user gets through (the positive control, so the test can fail).
//!
//! Needs root (to start the daemon as one user and the client as another): not root, the
//! tests are skipped, or fail where `ARMD_TEST_REQUIRE` requires root (`armd_tests::need`).

use armd_client::Connection;
use armd_ipc_types::{Diagnostics, Mode};
use armd_tests::daemon::Armd;
use armd_tests::need::{require, Need};
use armd_tests::{bin, stderr, stdout};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::process::Command;
use std::time::{Duration, Instant};

const NOBODY: u32 = 65534;

/// Diagnostics published after now (after the helper exited), so they count all it did.
fn diagnostics(conn: &Connection) -> Diagnostics {
    let now = conn
        .state_subscriber_with_buffer(1)
        .unwrap()
        .fresh(Duration::from_secs(2))
        .unwrap()
        .t_ns;
    let sub = conn.diagnostics_subscriber().unwrap();
    let deadline = Instant::now() + Duration::from_secs(3);
    while Instant::now() < deadline {
        match sub.next(Duration::from_millis(50)) {
            Some(d) if d.t_ns > now => return d,
            _ => {}
        }
    }
    panic!("no diagnostics after t = {now} ns");
}

fn as_user(uid: u32, prefix: &str) -> String {
    let out = Command::new(bin("as_user"))
        .args([&uid.to_string(), &uid.to_string(), prefix])
        .output()
        .unwrap();
    assert!(out.status.success(), "as_user {uid}: {}", stderr(&out));
    println!("as uid {uid}:\n{}", stdout(&out));
    stdout(&out)
}

#[test]
fn a_client_of_another_user_can_neither_command_nor_stream_and_the_daemon_sees_nothing() {
    if !require(Need::Root) {
        return;
    }
    let armd = Armd::start("access", &[]);
    let conn = Connection::connect(&armd.prefix, "access-test").unwrap();
    let before = diagnostics(&conn);
    let out = as_user(NOBODY, &armd.prefix);
    // Not even a node: iceoryx2's directory is not writable for another user.
    assert!(out.contains("connect: refused"), "{out}");
    // ... and the refusal tells the operator whom to run as (the daemon's user, root here).
    assert!(out.contains("run the client as root"), "{out}");
    assert!(!out.contains(": ok"), "something got through: {out}");
    // Nor can it open the shared memory directly (at least the daemon's files exist).
    let line = out
        .lines()
        .find(|l| l.starts_with("open /dev/shm"))
        .unwrap();
    assert!(
        line.contains(": 0 of ") && !line.ends_with(" 0 of 0 opened"),
        "{line}"
    );
    let after = diagnostics(&conn);
    assert_eq!(
        (after.commands_ok, after.commands_refused),
        (before.commands_ok, before.commands_refused),
        "no command processed"
    );
    assert_eq!(after.setpoints_accepted, 0);
    assert_eq!(after.setpoints_rejected, [0; 7], "no setpoint seen");
    let r = conn
        .request(
            armd_client::command(armd_ipc_types::CommandCode::GetStatus),
            Duration::from_secs(2),
        )
        .unwrap();
    assert_eq!((r.mode, r.holder_pid), (Mode::Disabled.code(), 0));

    // Positive control: the same helper as the daemon's user reaches everything.
    let out = as_user(0, &armd.prefix);
    for what in [
        "connect: ok",
        "state: ok",
        "enable: ok status 0",
        "take-control: ok status 0",
        "setpoint: ok",
    ] {
        assert!(out.contains(what), "{what}: {out}");
    }
    let after = diagnostics(&conn);
    assert!(after.commands_ok >= before.commands_ok + 2, "{after:?}");
    assert_eq!(
        after.setpoints_rejected.iter().sum::<u64>(),
        1,
        "its NaN setpoint"
    );
}

#[test]
fn iceoryx2_files_and_directories_are_closed_to_other_users() {
    if !require(Need::Root) {
        return;
    }
    let armd = Armd::start("access_files", &[]);
    let _conn = Connection::connect(&armd.prefix, "access-files").unwrap();
    let root = std::path::Path::new("/tmp/iceoryx2");
    let mut checked = 0;
    for dir in [
        root.to_path_buf(),
        root.join("nodes"),
        root.join("services"),
    ] {
        let m = std::fs::metadata(&dir).unwrap();
        let mode = m.permissions().mode() & 0o777;
        assert_eq!(
            mode & 0o002,
            0,
            "{}: world-writable ({mode:o})",
            dir.display()
        );
        assert_eq!(
            mode & 0o005,
            0,
            "{}: open to others ({mode:o})",
            dir.display()
        );
        checked += 1;
    }
    // Every iceoryx2 shared-memory file: owner-only.
    for e in std::fs::read_dir("/dev/shm").unwrap().flatten() {
        if !e.file_name().to_string_lossy().starts_with("iox2_") {
            continue;
        }
        let Ok(m) = e.metadata() else { continue }; // removed meanwhile
        let mode = m.permissions().mode() & 0o777;
        assert_eq!(mode & 0o077, 0, "{:?}: mode {mode:o}", e.path());
        assert_eq!(m.uid(), 0, "{:?}", e.path());
        checked += 1;
    }
    assert!(checked > 3, "the daemon's shared memory exists");
}
