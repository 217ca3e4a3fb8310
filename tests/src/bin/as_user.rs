//! Test support (access.rs): `as_user UID GID PREFIX` drops to UID/GID (when they differ
//! from its own; needs root), then tries everything a client does: connect, read state,
//! command, take control, publish setpoints, and open iceoryx2's files directly. Prints one
//! line per attempt, `<what>: ok …` or `<what>: refused …`, so the test can tell what got
//! through; run as the daemon's own user it is the positive control.

use armd_client::{check, command, take_control, Connection};
use armd_ipc_types::{CommandCode, Setpoint};
use std::time::Duration;

const T: Duration = Duration::from_secs(2);

fn drop_to(uid: u32, gid: u32) {
    // SAFETY: plain system calls on this single-threaded process, before any other work.
    unsafe {
        if libc::getuid() == uid && libc::getgid() == gid {
            return;
        }
        assert_eq!(libc::setgroups(0, std::ptr::null()), 0, "setgroups");
        assert_eq!(libc::setgid(gid), 0, "setgid {gid}");
        assert_eq!(libc::setuid(uid), 0, "setuid {uid}");
        // Dropped for good: getting root back must fail.
        assert_ne!(libc::setuid(0), 0, "could regain root");
        assert_eq!((libc::getuid(), libc::geteuid()), (uid, uid));
    }
}

/// Tries to open every file under `dir` whose name starts with `prefix` for reading and
/// writing; prints how many there were and how many opened.
fn open_files(dir: &str, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        println!("list {dir}: refused (cannot list)");
        return;
    };
    let (mut seen, mut opened) = (0, 0);
    for e in entries.flatten() {
        if !e.file_name().to_string_lossy().starts_with(prefix) {
            continue;
        }
        seen += 1;
        let rw = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(e.path());
        opened += usize::from(rw.is_ok());
    }
    println!("open {dir}/{prefix}*: {opened} of {seen} opened");
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let [_, uid, gid, prefix] = &args[..] else {
        panic!("usage: as_user UID GID PREFIX");
    };
    drop_to(uid.parse().unwrap(), gid.parse().unwrap());
    open_files("/dev/shm", "iox2_");
    open_files("/tmp/iceoryx2", "");
    let conn = match Connection::connect(prefix, "as-user") {
        Ok(c) => {
            println!("connect: ok");
            c
        }
        Err(e) => {
            println!("connect: refused: {e}");
            return;
        }
    };
    match conn.state_subscriber().map(|s| s.fresh(T)) {
        Ok(Some(s)) => println!("state: ok seq {}", s.seq),
        Ok(None) => println!("state: refused: no sample"),
        Err(e) => println!("state: refused: {e}"),
    }
    match conn.request(command(CommandCode::Enable), T) {
        Ok(r) => println!("enable: ok status {}", r.status),
        Err(e) => println!("enable: refused: {e}"),
    }
    let token = match conn.request(take_control(), T) {
        Ok(r) => {
            println!("take-control: ok status {}", r.status);
            check(&r).map_or(0, |r| r.token)
        }
        Err(e) => {
            println!("take-control: refused: {e}");
            0
        }
    };
    match conn.setpoint_publisher() {
        Ok(p) => {
            // Never a valid setpoint (it would move the arm): counted as rejected.
            let sp = Setpoint {
                token,
                seq: 1,
                q: [f64::NAN; 3],
                ..Setpoint::default()
            };
            let deadline = std::time::Instant::now() + T;
            while !p.has_subscriber() && std::time::Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(1));
            }
            let states = conn.state_subscriber_with_buffer(1).ok();
            let rejected = || states.as_ref()?.fresh(T).map(|s| s.setpoints_rejected);
            let before = rejected();
            match p.send(sp) {
                // Stay until the daemon has taken (and counted) it.
                Ok(()) => {
                    let deadline = std::time::Instant::now() + T;
                    while rejected() <= before && std::time::Instant::now() < deadline {}
                    println!(
                        "setpoint: ok, rejected count {before:?} -> {:?}",
                        rejected()
                    );
                }
                Err(e) => println!("setpoint: refused: {e}"),
            }
        }
        Err(e) => println!("setpoint: refused: {e}"),
    }
}
