//! The real `armd` on the serial plant, over a real pseudo-terminal to `arm-vdev` (the
//! simulated arm behind the device side of docs/serial-protocol.md): a Cartesian move,
//! corruption that is counted but never applied, a device stall that trips the link
//! watchdog, a device that disappears, and a device of the wrong protocol version (or the
//! old 1.0 firmware).
//!
//! The tests run one at a time (a lock): each runs a 1 kHz daemon and a 1 kHz device, and
//! the watchdogs must not see this machine's scheduling as a dead link; tests that run the
//! arm give both watchdogs more room than a vCPU stall of this VM (about 100 ms).
//! `ARMD_LONG_TESTS=1` runs the corruption test for 100 000 frames instead of 5 000.

use armd_client::{Connection, StateSubscriber};
use armd_ipc_types::{fault, Mode, State};
use armd_tests::vdev::{
    counter, diagnostics_until, dist_to, log_of, ok, one_at_a_time, serial_armd, states_until,
    states_until_on, SerialArmd, Spikes, Vdev, SPIKE_RAD,
};
use armd_tests::{bin, stderr, stdout};
use serde_json::Value;
use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn move_xyz_over_the_serial_link_reaches_the_target() {
    let _one = one_at_a_time();
    // This test is about the move, not the watchdogs: this VM stalls a vCPU for about
    // 100 ms at a time when busy, and the pty's kernel worker (normal priority) for up to
    // 500 ms when four CPU-bound processes and builds run beside the tests, which a 20 ms
    // link timeout or a 50 ms device watchdog would rightly call a dead link. Both get
    // room for that here.
    let mut vdev = Vdev::start(&["--watchdog-ms", "1000"]);
    let armd = SerialArmd::with_link_timeout("ser_move", &vdev.path, 1000);
    ok(&armd.armctl("enable", &[]));
    ok(&armd.armctl("controller", &["model-ff"]));
    ok(&armd.armctl("move", &["--xyz", "13.5,0,8", "--duration", "2", "--wait"]));
    let conn = Connection::connect(&armd.prefix, "ser-move").unwrap();
    let got = states_until(&conn, Duration::from_secs(5), "tip within 0.01 in", |s| {
        dist_to(s, [13.5, 0.0, 8.0]) < 0.01
    });
    let s = got.last().unwrap();
    assert_eq!(s.mode, Mode::Hold.code());
    assert_eq!(s.faults, 0);
    // State flows every period, with contiguous sequence numbers.
    let more = states_until(&conn, Duration::from_secs(2), "500 states", {
        let first = s.seq;
        move |x| x.seq >= first + 500
    });
    assert!(more.windows(2).all(|w| w[1].seq == w[0].seq + 1));
    assert!(more.iter().all(|x| x.faults == 0));
    let log = log_of(armd);
    let stats = vdev.stop();
    // Frames flowed all along (how many depends on how long the move and checks took on
    // this machine), and the sensor frames the device sent were received, but for the few
    // in flight when armd stopped first.
    let sent = stats["sensor_sent"].as_u64().unwrap();
    assert!(stats["torque_frames"].as_u64().unwrap() > 1000, "{stats}");
    let received = counter(&log, "sensor_frames");
    assert!(
        received <= sent && sent - received <= 10,
        "device sent {sent}, daemon got {received}\n{log}"
    );
    assert_eq!(counter(&log, "crc_errors"), 0);
}

#[test]
fn corrupted_frames_are_counted_never_applied_and_never_fault_the_daemon() {
    let _one = one_at_a_time();
    let long = std::env::var_os("ARMD_LONG_TESTS").is_some_and(|v| v == "1");
    let frames: u64 = if long { 100_000 } else { 5_000 };
    // This test is about corruption, not scheduling: a loaded machine can take the CPU from
    // either process for tens of milliseconds, which the two watchdogs would rightly call a
    // dead link. Both get room for that here (the stall test checks the watchdogs).
    // (Measured: stalls of the pty path up to 500 ms with four CPU-bound processes and
    // builds beside the tests on this 2-vCPU VM.)
    let mut vdev = Vdev::start(&["--corrupt", "0.01", "--seed", "7", "--watchdog-ms", "1000"]);
    let armd = SerialArmd::with_link_timeout("ser_corrupt", &vdev.path, 1000);
    ok(&armd.armctl("enable", &[]));
    ok(&armd.armctl("controller", &["model-ff"]));
    // Held away from the hanging pose, so that every torque frame carries real torque.
    ok(&armd.armctl(
        "move",
        &["--joint", "0.3,2.0,1.0", "--duration", "1", "--wait"],
    ));
    let conn = Connection::connect(&armd.prefix, "ser-corrupt").unwrap();
    let sub = conn.state_subscriber().unwrap();
    let start = sub.fresh(Duration::from_secs(2)).unwrap().seq;
    let mut spikes = Spikes::default();
    let mut n = 0u64;
    let deadline = Instant::now() + Duration::from_secs(frames / 1000 + 30);
    while n < frames {
        assert!(Instant::now() < deadline, "only {n} of {frames} cycles");
        sub.drain(|s| {
            assert_eq!(s.faults, 0, "faulted at seq {}: {s:?}", s.seq);
            assert_eq!(s.mode, Mode::Hold.code());
            // A corrupted angle taken as valid would show as a spike.
            spikes.push(&s.q);
            n = s.seq - start;
        });
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        spikes.worst_spike < SPIKE_RAD,
        "an angle jumped {} rad and back: {spikes:?}",
        spikes.worst_spike
    );
    eprintln!(
        "worst step {:.2e} rad, worst spike {:.2e} rad",
        spikes.worst_step, spikes.worst_spike
    );
    let log = log_of(armd);
    let stats = vdev.stop();
    let get = |k: &str| stats[k].as_u64().unwrap();
    // The device's side: it corrupted about 1 % of the torque frames it received, the CRC
    // rejected them all (a flipped delimiter merges two frames into one rejection), and
    // none of the corrupted frames was applied.
    assert!(get("torque_frames") >= frames, "{stats}");
    let corrupted = get("rx_corrupted");
    assert!(
        corrupted as f64 > 0.005 * get("torque_frames") as f64,
        "{stats}"
    );
    assert_eq!(get("corrupt_accepted"), 0, "{stats}");
    assert!(get("rx_rejected") >= corrupted / 2, "{stats}");
    // The host's side: about as many sensor frames rejected as the device corrupted.
    let host_rejected = counter(&log, "crc_errors") + counter(&log, "framing_errors");
    let tx_corrupted = get("tx_corrupted");
    let host = log.lines().find(|l| l.contains("counters at shutdown"));
    eprintln!("device: {stats}\nhost: {host:?}");
    assert!(
        host_rejected >= tx_corrupted / 2 && host_rejected <= tx_corrupted * 2,
        "host rejected {host_rejected}, device corrupted {tx_corrupted}\n{log}"
    );
    assert_eq!(counter(&log, "timeouts"), 0);
}

/// A device stall that begins `after_s` after SIGUSR1, sent once a move has ended and the
/// states are watched (however long this machine took to get there).
struct Stall {
    ms: &'static str,
    after_s: &'static str,
    watchdog_ms: &'static str,
    timeout_periods: u32,
}

impl Stall {
    /// Starts device and daemon, moves, starts the stall and returns once the link faulted,
    /// with the states seen up to the fault.
    fn after_a_move(
        &self,
        test: &str,
    ) -> (Vdev, SerialArmd, Connection, StateSubscriber, Vec<State>) {
        let vdev = Vdev::start(&[
            "--stall-ms",
            self.ms,
            "--stall-after-s",
            self.after_s,
            "--after-usr1",
            "--watchdog-ms",
            self.watchdog_ms,
        ]);
        let armd = SerialArmd::with_link_timeout(test, &vdev.path, self.timeout_periods);
        ok(&armd.armctl("enable", &[]));
        ok(&armd.armctl(
            "move",
            &["--joint", "0.3,2.0,1.0", "--duration", "1.5", "--wait"],
        ));
        let conn = Connection::connect(&armd.prefix, test).unwrap();
        let sub = conn.state_subscriber().unwrap();
        vdev.signal(libc::SIGUSR1);
        let got = states_until_on(&sub, Duration::from_secs(6), "link fault", |s| {
            s.faults & fault::LINK != 0
        });
        (vdev, armd, conn, sub, got)
    }
}

#[test]
fn a_device_stall_faults_the_link_within_the_timeout_with_zero_torque() {
    let _one = one_at_a_time();
    // A link timeout of 300 cycles and a device watchdog of 500 ms, both longer than the
    // stalls of this VM's vCPUs and of the pty's kernel worker when busy (the defaults, 20
    // cycles and 50 ms, would trip on them before the stall), and a 1 s stall beyond both,
    // half a second after SIGUSR1, which comes once the move has ended and the states are
    // watched, however long this machine took to get there.
    let stall = Stall {
        ms: "1000",
        after_s: "0.5",
        watchdog_ms: "500",
        timeout_periods: 300,
    };
    let (mut vdev, armd, conn, _sub, got) = stall.after_a_move("ser_stall");
    let begin = vdev.event("stall_begin", Duration::from_secs(1));
    let stall = begin["t_ns"].as_u64().unwrap();
    let last_answer = begin["last_sensor_ns"].as_u64().unwrap();
    let faulted = got.last().unwrap();
    let before = &got[got.len() - 2];
    assert_eq!(before.faults, 0, "healthy until the stall");
    assert!(
        before.tau.iter().any(|t| t.abs() > 0.05),
        "holding: {before:?}"
    );
    // The link watchdog counts cycles the daemon ran, not time: 300 cycles without a new
    // measurement after the one that read the device's last answer. Both clocks are
    // CLOCK_MONOTONIC; `a` is the last cycle due before that answer went out, so the answer
    // was read in cycle a or a + 1 (a cycle runs a little after its deadline), and the
    // fault comes 300 cycles later, or a few more if the pseudo-terminal's kernel worker
    // (normal priority) passed that answer on late.
    let a = got
        .iter()
        .rev()
        .find(|s| s.t_ns <= last_answer)
        .expect("a state before the last answer")
        .seq;
    let cycles = faulted.seq - a;
    assert!(
        (300..=311).contains(&cycles),
        "faulted {cycles} cycles after the cycle before the last answer"
    );
    let after_ms = (faulted.t_ns as f64 - stall as f64) / 1e6;
    eprintln!(
        "link fault {cycles} cycles after the last answer, {after_ms:.1} ms after the device \
         stalled"
    );
    assert_eq!(faulted.mode, Mode::Faulted.code());
    assert_eq!(faulted.tau, [0.0; 3], "zero torque in the faulting cycle");
    let later = states_until(&conn, Duration::from_secs(2), "after the stall", |s| {
        s.t_ns > stall + 800_000_000
    });
    // The device is back after its stall and the helper thread reconnects.
    armd.wait_log("serial link re-established", Duration::from_secs(5));
    assert!(later
        .iter()
        .all(|s| s.tau == [0.0; 3] && s.faults & fault::LINK != 0));
    // The device came back and the link reconnected, but the fault stays latched until
    // reset; after the reset the arm can be enabled again.
    let status = armd.armctl("status", &["--json"]);
    ok(&status);
    assert!(stdout(&status).contains("faulted"), "{}", stdout(&status));
    ok(&armd.armctl("reset", &[]));
    ok(&armd.armctl("enable", &[]));
    let s = states_until(&conn, Duration::from_secs(1), "hold", |s| {
        s.mode == Mode::Hold.code()
    });
    assert_eq!(s.last().unwrap().faults, 0);
    let log = log_of(armd);
    assert!(log.contains("new measurement for 300 cycles"), "{log}");
    assert!(log.contains("serial link re-established"), "{log}");
    let stats = vdev.stop();
    assert_eq!(
        stats["watchdog_trips"], 1,
        "the device's own watchdog: {stats}"
    );
}

#[test]
fn a_vanished_port_leaves_the_daemon_alive_and_faulted() {
    let _one = one_at_a_time();
    // Unplugged on SIGUSR1, once the daemon runs (however long its start takes).
    let mut vdev = Vdev::start(&["--close-after-s", "0", "--after-usr1"]);
    let armd = serial_armd("ser_close", &vdev);
    ok(&armd.armctl("enable", &[]));
    vdev.signal(libc::SIGUSR1);
    vdev.event("closed", Duration::from_secs(5));
    let conn = Connection::connect(&armd.prefix, "ser-close").unwrap();
    let got = states_until(&conn, Duration::from_secs(1), "link fault", |s| {
        s.faults & fault::LINK != 0
    });
    assert_eq!(got.last().unwrap().tau, [0.0; 3]);
    // Reconnection attempts fail (the device is gone); the daemon keeps running.
    std::thread::sleep(Duration::from_millis(1200));
    let status = armd.armctl("status", &["--json"]);
    ok(&status);
    let v: Value = serde_json::from_str(&stdout(&status)).unwrap();
    assert_eq!(v["mode"], "faulted", "{v}");
    assert!(v["faults"].to_string().contains("link"), "{v}");
    let log = log_of(armd);
    assert!(log.contains("serial port"), "{log}");
    assert!(log.contains("serial reconnect failed"), "{log}");
}

#[test]
fn a_device_of_another_protocol_version_is_refused_naming_both_versions() {
    let _one = one_at_a_time();
    let vdev = Vdev::start(&["--version", "2"]);
    let out = Command::new(bin("armd"))
        .args([
            "--prefix",
            &format!("t_ser_version_{}/", std::process::id()),
        ])
        .args(["--priority", "0", "--cpu", "-1", "--no-mlock"])
        .args(["--plant", "serial", "--port", &vdev.path])
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("protocol version 2.0, armd speaks version 1.1"),
        "{err}"
    );
}

#[test]
fn old_firmware_of_protocol_1_0_is_refused_naming_both_versions_and_why() {
    // 1.0 sensor frames have no sample time, and armd has no fallback for them.
    let _one = one_at_a_time();
    let vdev = Vdev::start(&["--version", "1.0"]);
    let out = Command::new(bin("armd"))
        .args(["--prefix", &format!("t_ser_v10_{}/", std::process::id())])
        .args(["--priority", "0", "--cpu", "-1", "--no-mlock"])
        .args(["--plant", "serial", "--port", &vdev.path])
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("speaks protocol version 1.0, armd speaks version 1.1"),
        "{err}"
    );
    assert!(err.contains("sample time"), "{err}");
}

#[test]
fn a_missing_port_is_a_clear_runtime_failure() {
    let out = Command::new(bin("armd"))
        .args([
            "--prefix",
            &format!("t_ser_missing_{}/", std::process::id()),
        ])
        .args(["--priority", "0", "--cpu", "-1", "--no-mlock"])
        .args(["--plant", "serial", "--port", "/dev/does-not-exist"])
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot open /dev/does-not-exist"), "{err}");
}

/// armd refusing the device that `vdev_args` makes, at start-up: exit code 2 and stderr.
fn refused(test: &str, vdev_args: &[&str]) -> String {
    let _one = one_at_a_time();
    let vdev = Vdev::start(vdev_args);
    let out = Command::new(bin("armd"))
        .args(["--prefix", &format!("t_{test}_{}/", std::process::id())])
        .args(["--priority", "0", "--cpu", "-1", "--no-mlock"])
        .args(["--plant", "serial", "--port", &vdev.path])
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    err
}

#[test]
fn a_newer_device_with_a_longer_info_is_refused_naming_its_version() {
    // 1.2 appended fields to Info (37 bytes instead of 29): still read for its version.
    let err = refused("ser_newer", &["--version", "1.2", "--info-len", "37"]);
    assert!(
        err.contains("speaks protocol version 1.2, armd speaks version 1.1"),
        "{err}"
    );
    // The longest Info any version may send.
    let err = refused("ser_newer_max", &["--version", "2.0", "--info-len", "59"]);
    assert!(
        err.contains("speaks protocol version 2.0, armd speaks version 1.1"),
        "{err}"
    );
}

#[test]
fn an_info_of_the_own_version_but_the_wrong_length_is_reported_as_malformed() {
    // The Info arrived, of version 1.1 but 33 bytes long: not "no answer", not "is the
    // device on", but what it is.
    let err = refused("ser_bad_info", &["--info-len", "33"]);
    assert!(
        err.contains("malformed frame(s) but no valid Info in answer to Hello"),
        "{err}"
    );
    assert!(!err.contains("is the device on"), "{err}");
}

#[test]
fn a_device_of_another_rate_or_with_a_watchdog_out_of_bounds_is_refused() {
    let err = refused("ser_rate", &["--rate", "500"]);
    assert!(
        err.contains(
            "expects torque frames at 500 Hz (its Info rate_hz), armd's loop runs at 1000 Hz"
        ),
        "{err}"
    );
    let err = refused("ser_wd_long", &["--watchdog-ms", "250"]);
    assert!(
        err.contains(
            "command watchdog of 250 ms (its Info watchdog_ms), longer than the maximum of 100 ms"
        ),
        "{err}"
    );
    let err = refused("ser_wd_short", &["--watchdog-ms", "4"]);
    assert!(
        err.contains(
            "command watchdog of 4 ms (its Info watchdog_ms), shorter than the minimum of 5 ms"
        ),
        "{err}"
    );
}

#[test]
fn after_a_link_timeout_the_open_port_keeps_getting_zero_torque_with_enable_clear() {
    let _one = one_at_a_time();
    // The device stalls (deaf) for 600 ms while the arm is held: after 200 cycles without
    // an answer the link faults; the port stays open and every cycle still sends a frame,
    // zero torque with ENABLE clear, which the device reads when its stall ends, before
    // the helper thread borrows the port for the new handshake (500 ms after the fault).
    let stall = Stall {
        ms: "600",
        after_s: "0.2",
        watchdog_ms: "1000",
        timeout_periods: 200,
    };
    let (mut vdev, armd, conn, sub, got) = stall.after_a_move("ser_open_port");
    let fault_seq = got.last().unwrap().seq;
    let end = vdev.event_t_ns("stall_end", Duration::from_secs(3));
    // The cycles from the fault to the stall's end: all before the port was lent.
    let through = states_until_on(&sub, Duration::from_secs(3), "the stall's end", |s| {
        s.t_ns >= end
    });
    let to_end = through.last().unwrap().seq - fault_seq;
    // The control thread adopted the new link by the diagnostics that count it.
    let d = diagnostics_until(&conn, Duration::from_secs(5), "reconnected", |d| {
        d.link.reconnects == 1
    });
    let from = states_until_on(&sub, Duration::from_secs(2), "the reconnection", |s| {
        s.t_ns >= d.t_ns
    })
    .last()
    .unwrap()
    .seq;
    let after = states_until_on(&sub, Duration::from_secs(3), "500 cycles", |s| {
        s.seq >= from + 500
    });
    assert!(through
        .iter()
        .chain(&after)
        .all(|s| s.tau == [0.0; 3] && s.faults & fault::LINK != 0));
    let log = log_of(armd);
    let stats = vdev.stop();
    let off = vdev.events("enable_off");
    eprintln!("device: {stats}\noff: {off:?}\n{to_end} cycles from the fault to the stall's end");
    assert_eq!(off.len(), 1, "{off:?}");
    assert_eq!(vdev.events("enable_on").len(), 1);
    let since = get_u64(&stats, "torque_disabled") - get_u64(&off[0], "torque_disabled");
    assert!(
        since >= to_end + 500,
        "{since} disabled frames; {to_end} cycles before the stall's end and 500 after the \
         reconnection\n{log}"
    );
    assert_eq!(get_u64(&stats, "torque_disabled_nonzero"), 0, "{stats}");
    // The new handshake ran on the port armd kept open: no reopening, so no failure.
    assert!(!log.contains("serial reconnect failed"), "{log}");
}

fn get_u64(v: &Value, key: &str) -> u64 {
    v[key].as_u64().unwrap_or_else(|| panic!("no {key} in {v}"))
}

#[test]
fn a_reconnect_that_keeps_failing_is_logged_again_rate_limited() {
    let _one = one_at_a_time();
    // Unplugged, and a device of another protocol version plugged in at the same path:
    // every reconnection attempt (each 500 ms) fails alike. The failure is logged at once
    // and again at most every 10 s, with how many attempts failed alike meanwhile.
    let dir = armd_tests::scratch_dir("ser_refail");
    let link = dir.join("ttyARM");
    let link_s = link.to_str().unwrap();
    let mut first = Vdev::start(&["--link", link_s]);
    let armd = SerialArmd::start_on("ser_refail", link_s, &[]);
    first.stop();
    armd.wait_log("serial port", Duration::from_secs(5));
    let _second = Vdev::start(&["--link", link_s, "--version", "2.0"]);
    let line = "serial reconnect failed (retrying): serial device on";
    let version = "speaks protocol version 2.0, armd speaks version 1.1";
    let count = |log: &str| {
        log.lines()
            .filter(|l| l.contains(line) && l.contains(version))
            .count()
    };
    let deadline = Instant::now() + Duration::from_secs(30);
    while count(&armd.log()) < 2 {
        assert!(
            Instant::now() < deadline,
            "the version failure was not logged twice:\n{}",
            armd.log()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let log = log_of(armd);
    let repeat = log
        .lines()
        .filter(|l| l.contains(line) && l.contains(version))
        .nth(1)
        .unwrap();
    assert!(repeat.contains("more attempts failed alike"), "{repeat}");
    // Not every attempt: about 20 of them in 10 s, at most 3 lines.
    assert!(count(&log) <= 3, "{log}");
    // The port was reopened several times; the low-latency warning came once.
    assert_eq!(
        log.lines()
            .filter(|l| l.contains("cannot set it to low latency"))
            .count(),
        1,
        "{log}"
    );
}
