//! Every client ends quietly when the reader of its standard output has gone away, as Unix
//! tools do (`armctl ik 13.5 0 8 | head -0`, `armctl sim --out - | head`): exit status 0
//! and nothing on stderr. Status 0, not death by SIGPIPE, is the clients' choice (see
//! `armd_client::out`): a closed stdout comes back as an error that goes out through the
//! same code that drops the iceoryx2 ports and releases control, so each case here asserts
//! exactly `code() == Some(0)`.
//!
//! Each command writes into a pipe whose read end is closed before it starts (its first
//! write fails), or, for the commands that write on, whose reader takes a first chunk and
//! then closes (a later write fails). Waits are bounded only as a guard against a hang.

use armd_tests::daemon::Armd;
use armd_tests::{bin, scratch_dir, stderr, stdout};
use serde_json::Value;
use std::fs::File;
use std::io::Read;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// Longest a command may take here before the test calls it hung.
const GUARD: Duration = Duration::from_secs(60);

/// A pipe: its read end and its write end, both close-on-exec (the child gets the write
/// end as its stdout by dup2, which clears the flag there).
fn pipe() -> (File, OwnedFd) {
    let mut fds = [0; 2];
    // SAFETY: pipe2 writes two descriptors into the array it is given.
    let r = unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) };
    assert_eq!(r, 0, "pipe2: {}", std::io::Error::last_os_error());
    // SAFETY: both descriptors are new and owned by nothing else.
    unsafe { (File::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) }
}

/// Waits until `reader` has something to read (a guard against a command that writes
/// nothing), then reads up to `n` bytes of it.
fn read_some(reader: &mut File, n: usize) -> Vec<u8> {
    let mut fd = libc::pollfd {
        fd: reader.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd.
    let ready = unsafe { libc::poll(&mut fd, 1, GUARD.as_millis() as libc::c_int) };
    assert_eq!(ready, 1, "nothing to read within {GUARD:?}");
    let mut buf = vec![0; n];
    let got = reader.read(&mut buf).expect("read the pipe");
    buf.truncate(got);
    buf
}

/// How the reader of the command's stdout behaves.
enum Reader {
    /// Closed before the command starts.
    Gone,
    /// Reads this many bytes (at least one), then closes.
    Takes(usize),
}

/// Runs `name args…` with its stdout into a pipe whose reader behaves as `reader`, and
/// returns its exit status and its stderr.
fn run_into_closed_pipe(name: &str, args: &[&str], reader: Reader) -> (ExitStatus, String) {
    let (read_end, write_end) = pipe();
    let mut read_end = match reader {
        Reader::Gone => {
            drop(read_end);
            None
        }
        Reader::Takes(_) => Some(read_end),
    };
    let child = Command::new(bin(name))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::from(write_end))
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    // The `Command` and its copy of the write end are gone: the child holds the only one.
    let pid = child.id();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    if let (Reader::Takes(n), Some(r)) = (reader, read_end.as_mut()) {
        let first = read_some(r, n);
        assert!(!first.is_empty(), "{name} {args:?} wrote nothing");
    }
    drop(read_end);
    let out = match rx.recv_timeout(GUARD) {
        Ok(out) => out.expect("wait"),
        Err(_) => {
            armd_tests::signal(pid, libc::SIGKILL);
            panic!("{name} {args:?} did not exit within {GUARD:?} after its reader closed");
        }
    };
    (out.status, stderr(&out))
}

/// Exit status 0 and not a word on stderr.
fn quiet(what: &str, (status, err): (ExitStatus, String)) {
    assert_eq!(
        status.code(),
        Some(0),
        "{what}: {status:?} (a signal: {:?}); stderr: {err}",
        std::os::unix::process::ExitStatusExt::signal(&status)
    );
    assert!(err.is_empty(), "{what} wrote on stderr: {err}");
}

#[test]
fn offline_commands_end_quietly_when_stdout_closes() {
    for args in [
        &["ik", "13.5", "0", "8"][..],
        &["ik", "13.5", "0", "8", "--json"],
        &["fk", "0", "0.367124", "0.133762"],
        &["help"],
        &["man"],
        &["completions", "bash"],
        &["sim", "--controller", "pd", "--traj", "step", "--metrics"],
        &["sim", "--controller", "pd", "--traj", "step", "--out", "-"],
    ] {
        quiet(
            &format!("armctl {args:?}"),
            run_into_closed_pipe("armctl", args, Reader::Gone),
        );
    }
    // `armctl sim --out - | head`: 2 s at 1 kHz is 2000 rows, far more than the pipe
    // holds, so the rows after the first chunk meet a closed pipe.
    quiet(
        "armctl sim --out - | head",
        run_into_closed_pipe(
            "armctl",
            &["sim", "--controller", "pd", "--traj", "step", "--out", "-"],
            Reader::Takes(4096),
        ),
    );
}

#[test]
fn arm_logger_inspect_ends_quietly_when_stdout_closes() {
    let dir = scratch_dir("pipes-inspect");
    let file = dir.join("log.csv");
    // An arm-logger CSV file as `inspect` reads it (a header from `t,seq,` on).
    let mut csv = String::from("t,seq,t_ns,cycle_us,cycle_cpu_us\n");
    for seq in 0..20_000u64 {
        csv.push_str(&format!(
            "{},{seq},{},21.5,9.25\n",
            seq as f64 * 1e-3,
            seq * 1_000_000
        ));
    }
    std::fs::write(&file, csv).unwrap();
    let path = file.to_str().unwrap();
    quiet(
        "arm-logger inspect",
        run_into_closed_pipe("arm-logger", &["inspect", path], Reader::Gone),
    );
    // `--messages`: one line per row, about 1.5 MB; the reader takes the first chunk.
    for reader in [Reader::Gone, Reader::Takes(1000)] {
        quiet(
            "arm-logger inspect --messages",
            run_into_closed_pipe("arm-logger", &["inspect", path, "--messages"], reader),
        );
    }
}

#[test]
fn arm_vdev_stops_as_on_sigterm_when_stdout_closes() {
    let dir = scratch_dir("pipes-vdev");
    let link = dir.join("ttyARM");
    let link = link.to_str().unwrap();
    // Nobody reads the path: the device does not start serving.
    quiet(
        "arm-vdev",
        run_into_closed_pipe("arm-vdev", &["--link", link], Reader::Gone),
    );
    assert!(
        std::fs::symlink_metadata(link).is_err(),
        "{link} left behind"
    );
    // The path is read, then the reader goes: the next event line (`usr1`, sent on the
    // signal) meets the closed pipe and the device stops, removing its link.
    let (mut read_end, write_end) = pipe();
    let child = Command::new(bin("arm-vdev"))
        .args(["--link", link, "--after-usr1"])
        .stdin(Stdio::null())
        .stdout(Stdio::from(write_end))
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn arm-vdev");
    let pid = child.id();
    let first = read_some(&mut read_end, 256);
    assert!(
        String::from_utf8_lossy(&first).starts_with("/dev/"),
        "{first:?}"
    );
    assert!(std::fs::symlink_metadata(link).is_ok(), "no {link}");
    drop(read_end);
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    armd_tests::signal(pid, libc::SIGUSR1);
    let out = rx
        .recv_timeout(GUARD)
        .unwrap_or_else(|_| {
            armd_tests::signal(pid, libc::SIGKILL);
            panic!("arm-vdev did not exit after its reader closed");
        })
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{:?}", out.status);
    // Its stderr says where it runs (its normal start-up line) and nothing about the pipe.
    let err = stderr(&out);
    assert!(
        err.lines()
            .all(|l| l.starts_with("arm-vdev: virtual device on ")),
        "{err}"
    );
    assert!(
        std::fs::symlink_metadata(link).is_err(),
        "{link} left behind"
    );
}

/// The daemon's clients, against one simulated daemon.
#[test]
fn daemon_clients_end_quietly_when_stdout_closes() {
    // As in arm_traj_e2e.rs: the defaults but a speed limit that a busy machine's skipped
    // deadlines cannot trip during the trajectory.
    let dir = scratch_dir("pipes-daemon");
    let config = dir.join("armd.toml");
    std::fs::write(&config, "[limits]\nqd_max_rad_s = [40.0, 40.0, 40.0]\n").unwrap();
    let config = config.to_str().unwrap();
    let armd = Armd::start("pipes", &["--config", config]);
    let p = armd.prefix.as_str();
    for (args, reader) in [
        (&["status", "--prefix", p][..], Reader::Gone),
        (&["status", "--prefix", p, "--json"], Reader::Gone),
        (&["watch", "--prefix", p], Reader::Gone),
        (&["watch", "--prefix", p, "--json"], Reader::Gone),
        // `armctl watch | head -1`: the first line is read, a later one meets the closed pipe.
        (&["watch", "--prefix", p, "--rate", "50"], Reader::Takes(1)),
    ] {
        quiet(
            &format!("armctl {args:?}"),
            run_into_closed_pipe("armctl", args, reader),
        );
    }
    // The recording ends by --duration; only the summary is lost. Its stderr has the
    // recording's own report (the segment's first sequence number), nothing more.
    let logs = dir.join("logs");
    let (status, err) = run_into_closed_pipe(
        "arm-logger",
        &[
            "--prefix",
            p,
            "--out",
            logs.to_str().unwrap(),
            "--format",
            "csv",
            "--duration",
            "0.5",
            "--json",
        ],
        Reader::Gone,
    );
    let err: String = err
        .lines()
        .filter(|l| !l.starts_with("arm-logger: segment 1: recording from seq "))
        .collect();
    quiet("arm-logger --json", (status, err));
    assert!(
        std::fs::read_dir(&logs).unwrap().count() > 0,
        "arm-logger wrote no file"
    );
    // arm-traj takes control, runs the trajectory, releases control and then meets the
    // closed pipe with its report: exit 0, and the daemon is left holding the arm with
    // nobody in control.
    quiet(
        "arm-traj --json",
        run_into_closed_pipe(
            "arm-traj",
            &[
                "--prefix",
                p,
                "--config",
                config,
                "--no-progress",
                "--enable",
                "--json",
                "cubic",
                "--amplitude",
                "0.2",
            ],
            Reader::Gone,
        ),
    );
    let status = armd.armctl("status", &["--json"]);
    assert!(status.status.success(), "{}", stderr(&status));
    let s: Value = serde_json::from_str(&stdout(&status)).unwrap();
    assert_eq!(s["control"], Value::Null, "{s}");
    assert_eq!(s["mode"], "hold", "{s}");
    assert_eq!(s["faults"], serde_json::json!([]), "{s}");
}
