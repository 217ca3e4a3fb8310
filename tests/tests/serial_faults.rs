//! Serial faults from the virtual device, end to end: the real `armd --plant serial` over a
//! real pseudo-terminal to `arm-vdev`, which injects the fault. Frames lost on the wire, a
//! device that sends garbage between frames, a device that floods nothing but garbage, a
//! device whose frames come late and in bursts, and a device unplugged and plugged back in
//! at the same path. (serial_e2e.rs has corruption,
//! a stall, a vanished port and a wrong protocol version.)
//!
//! The counters are read where clients read them, in `Diagnostics.link`, and held to what
//! the device says went over the wire: arm-vdev runs a model of the host's decoder on the
//! bytes it wrote (`wire_*` in its stats). Fault windows start on SIGUSR1 (`--after-usr1`),
//! once the arm holds its pose, whatever this machine's speed.
//!
//! The tests run one at a time (see `one_at_a_time`).

use armd_client::Connection;
use armd_ipc_types::{fault, flag, Diagnostics, Mode, State};
use armd_tests::stdout;
use armd_tests::vdev::{
    diagnostics_until, dist_to, log_of, ok, one_at_a_time, serial_armd, states_until,
    states_until_on, SerialArmd, Spikes, Vdev, SPIKE_RAD,
};
use serde_json::Value;
use std::time::{Duration, Instant};

/// The device's own command watchdog, relaxed for the same reason (the stall test checks
/// it).
const DEVICE_WATCHDOG: [&str; 2] = ["--watchdog-ms", "1000"];

/// The link watchdog of the tests that are not about it, cycles.
const RELAXED_TIMEOUT: u32 = 1000;

/// Enables the daemon and moves the arm to a pose it then holds, away from the hanging pose
/// so that every torque frame carries real torque. Unhurried (1.5 s): 0.5 s came close enough
/// to the over-speed limit over the link to trip it now and then.
fn hold(armd: &SerialArmd) {
    must(armd, "enable", &[]);
    // As serial_e2e's moves: the model-based law, which tracks over the link without the
    // integrator's wind-up.
    must(armd, "controller", &["model-ff"]);
    must(
        armd,
        "move",
        &["--joint", "0.3,2.0,1.0", "--duration", "1.5", "--wait"],
    );
}

/// Runs an armctl command that must succeed; on failure shows the daemon's state and log.
fn must(armd: &SerialArmd, sub: &str, args: &[&str]) {
    let out = armd.armctl(sub, args);
    if !out.status.success() {
        let status = stdout(&armd.armctl("status", &["--json"]));
        panic!(
            "armctl {sub} {args:?}: {}\nstatus: {status}\nlog:\n{}",
            armd_tests::stderr(&out),
            armd.log()
        );
    }
}

fn get(stats: &Value, key: &str) -> u64 {
    stats[key]
        .as_u64()
        .unwrap_or_else(|| panic!("no {key} in {stats}"))
}

/// What states said while the device's fault window was open.
struct Window {
    states: u64,
    gaps: u64,
    /// Largest change of a joint angle from the first state of the window, rad.
    worst_drift: f64,
    /// Steps and spikes of the measured angles: a bad reading taken as valid would show
    /// as a spike.
    spikes: Spikes,
}

fn max_diff(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

/// Sends SIGUSR1 (the fault window opens) and watches every state until the window
/// closes: the arm must hold its pose, unfaulted, all along. Returns the window's end.
fn hold_through_faults(vdev: &mut Vdev, conn: &Connection) -> (u64, Window) {
    let sub = conn.state_subscriber().unwrap();
    vdev.signal(libc::SIGUSR1);
    let mut w = Window {
        states: 0,
        gaps: 0,
        worst_drift: 0.0,
        spikes: Spikes::default(),
    };
    let mut last: Option<State> = None;
    let mut first: Option<[f64; 3]> = None;
    let deadline = Instant::now() + Duration::from_secs(60);
    let end = loop {
        assert!(Instant::now() < deadline, "no faults_end from arm-vdev");
        sub.drain(|s| {
            assert_eq!(s.faults, 0, "faulted at seq {}: {s:?}", s.seq);
            assert_eq!(s.mode, Mode::Hold.code(), "{s:?}");
            let q0 = *first.get_or_insert(s.q);
            w.worst_drift = w.worst_drift.max(max_diff(&s.q, &q0));
            if let Some(p) = last {
                w.gaps += s.seq - p.seq - 1;
            }
            w.spikes.push(&s.q);
            last = Some(*s);
            w.states += 1;
        });
        if let Some(e) = vdev.try_event("faults_end") {
            break e["t_ns"].as_u64().unwrap();
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    (end, w)
}

/// The arm held its pose through the window: no reading that was not the arm's, no sag
/// towards the hanging pose (about a radian away per joint).
fn holds(w: &Window) {
    assert!(
        w.spikes.worst_spike < SPIKE_RAD,
        "an angle jumped {} rad and back: {:?}",
        w.spikes.worst_spike,
        w.spikes
    );
    assert!(w.worst_drift < 0.02, "drifted {} rad", w.worst_drift);
}

/// The first diagnostics published at least `after_ms` after `t_ns`: by then the counters
/// of a fault window that ended at `t_ns` have settled.
fn diagnostics_after(conn: &Connection, t_ns: u64, after_ms: u64) -> Diagnostics {
    diagnostics_until(conn, Duration::from_secs(5), "diagnostics", |d| {
        d.t_ns > t_ns + after_ms * 1_000_000
    })
}

#[test]
fn dropped_frames_are_counted_as_sequence_gaps_in_diagnostics_and_the_arm_holds() {
    let _one = one_at_a_time();
    // 2 % of the frames lost in each direction for 5 s.
    let mut vdev = Vdev::start(&[
        "--drop",
        "0.02",
        "--seed",
        "11",
        "--faults-for-s",
        "5",
        "--after-usr1",
        DEVICE_WATCHDOG[0],
        DEVICE_WATCHDOG[1],
    ]);
    let armd = SerialArmd::with_link_timeout("ser_drop", &vdev.path, RELAXED_TIMEOUT);
    hold(&armd);
    let conn = Connection::connect(&armd.prefix, "ser-drop").unwrap();
    let (end, w) = hold_through_faults(&mut vdev, &conn);
    let d = diagnostics_after(&conn, end, 200);
    let log = log_of(armd);
    let stats = vdev.stop();
    eprintln!(
        "device: {stats}\nhost: {:?}\n{} states ({} lost by this subscriber), worst drift \
         {:.2e} rad, worst step {:.2e} rad, worst spike {:.2e} rad",
        d.link, w.states, w.gaps, w.worst_drift, w.spikes.worst_step, w.spikes.worst_spike
    );
    // The device lost sensor frames and torque frames (which it then did not answer).
    let lost = get(&stats, "tx_dropped");
    assert!(lost > 20 && get(&stats, "rx_dropped") > 20, "{stats}");
    // Every lost sensor frame is a gap in the sequence numbers the host saw: exactly.
    assert_eq!(get(&stats, "wire_seq_gaps"), lost, "{stats}");
    assert_eq!(d.link.seq_gaps, lost, "{:?}\n{stats}", d.link);
    // Losses are counted, nothing else: no rejected frame, no watchdog expiry.
    assert_eq!((d.link.crc_errors, d.link.framing_errors), (0, 0));
    assert_eq!((d.link.timeouts, d.link.reconnects), (0, 0));
    // Every sensor frame the host took was one the device sent whole.
    assert!(
        d.link.sensor_frames <= get(&stats, "wire_frames"),
        "{stats}"
    );
    // The arm held its pose all through.
    holds(&w);
    assert!(log.contains("serial link counters at shutdown"), "{log}");
}

#[test]
fn garbage_between_frames_is_rejected_and_counted_exactly_and_the_decoder_resynchronises() {
    let _one = one_at_a_time();
    // 50 bursts a second of 1–64 random bytes (0x00 among them) for 4 s: each burst costs
    // the frame it runs into, unless it happens to end on a 0x00.
    let mut vdev = Vdev::start(&[
        "--garbage-bursts",
        "50",
        "--seed",
        "5",
        "--faults-for-s",
        "4",
        "--after-usr1",
        DEVICE_WATCHDOG[0],
        DEVICE_WATCHDOG[1],
    ]);
    let armd = SerialArmd::with_link_timeout("ser_garbage", &vdev.path, RELAXED_TIMEOUT);
    hold(&armd);
    let conn = Connection::connect(&armd.prefix, "ser-garbage").unwrap();
    let (end, w) = hold_through_faults(&mut vdev, &conn);
    let d = diagnostics_after(&conn, end, 200);
    // After the garbage, clean frames again: the decoder is back in sync.
    let later = diagnostics_after(&conn, end, 700);
    drop(log_of(armd));
    let stats = vdev.stop();
    eprintln!("device: {stats}\nhost: {:?}", d.link);
    let bursts = get(&stats, "garbage_bursts");
    assert!(bursts >= 100, "{stats}");
    // The host rejected exactly what the device's model of the host's decoder rejected on
    // the bytes it wrote, and counted the lost frames as sequence gaps.
    assert_eq!(d.link.crc_errors, get(&stats, "wire_crc_errors"), "{stats}");
    assert_eq!(
        d.link.framing_errors,
        get(&stats, "wire_framing_errors"),
        "{stats}"
    );
    assert_eq!(d.link.seq_gaps, get(&stats, "wire_seq_gaps"), "{stats}");
    let rejected = d.link.crc_errors + d.link.framing_errors;
    assert!(
        rejected >= bursts * 9 / 10,
        "{bursts} bursts, {rejected} rejected"
    );
    // Rejections alone never fault the link.
    assert_eq!((d.link.timeouts, d.link.reconnects), (0, 0));
    holds(&w);
    assert_eq!(
        (later.link.crc_errors, later.link.framing_errors),
        (d.link.crc_errors, d.link.framing_errors)
    );
    // Answers flow again: a decoder out of sync would take none. (Not every cycle's
    // answer need be in by then: a busy machine holds some back in the pty.)
    let cycles = later.cycles - d.cycles;
    let answers = later.link.sensor_frames - d.link.sensor_frames;
    assert!(
        answers * 2 >= cycles,
        "{answers} answers in {cycles} cycles"
    );
}

#[test]
fn a_device_flooding_garbage_faults_the_link_with_zero_torque_and_recovers_after_reset() {
    flood_faults_the_link_and_recovers("ser_flood", false);
}

#[test]
fn a_device_flooding_bytes_without_a_delimiter_faults_the_link_and_recovers_after_reset() {
    // One endless frame: the decoder must drop it, not buffer it.
    flood_faults_the_link_and_recovers("ser_flood_nz", true);
}

/// 800 ms of nothing but random bytes at 200 kB/s (twice what 921 600 baud carries), no
/// answer to anything, against a link watchdog of 300 cycles (longer than the pty's stalls
/// on this machine when busy, see `SerialArmd::with_link_timeout`): the link faults with zero torque,
/// the loop runs on, and after the flood the daemon reconnects, stays faulted until reset,
/// and then moves the arm again.
fn flood_faults_the_link_and_recovers(test: &str, nonzero: bool) {
    let _one = one_at_a_time();
    let mut args = vec![
        "--flood-ms",
        "800",
        "--flood-after-s",
        "0",
        "--after-usr1",
        DEVICE_WATCHDOG[0],
        DEVICE_WATCHDOG[1],
    ];
    if nonzero {
        args.push("--flood-nonzero");
    }
    let mut vdev = Vdev::start(&args);
    let armd = SerialArmd::with_link_timeout(test, &vdev.path, 300);
    hold(&armd);
    let conn = Connection::connect(&armd.prefix, "ser-flood").unwrap();
    let before = diagnostics_after(&conn, 0, 0);
    let states = conn.state_subscriber().unwrap();
    vdev.signal(libc::SIGUSR1);
    let got = states_until_on(&states, Duration::from_secs(5), "link fault", |s| {
        s.faults & fault::LINK != 0
    });
    let begin = vdev.event("flood_begin", Duration::from_secs(1));
    let last_answer = begin["last_sensor_ns"].as_u64().unwrap();
    let faulted = got.last().unwrap();
    assert_eq!(got[got.len() - 2].faults, 0, "healthy until the flood");
    // 300 cycles the daemon ran without a new measurement after the one that read the
    // device's last answer, whatever the time they took (cycles the daemon skipped do not
    // count). `a` is the last cycle due before that answer went out: it was read in cycle
    // a or a + 1, and the fault comes 300 cycles later, or a few more if the
    // pseudo-terminal's kernel worker passed the answer on late.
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
    eprintln!("link fault {cycles} cycles after the cycle before the last answer");
    assert_eq!(faulted.mode, Mode::Faulted.code());
    assert_eq!(faulted.tau, [0.0; 3], "zero torque in the faulting cycle");
    // The loop ran on through the flood, with zero torque.
    let end = vdev.event_t_ns("flood_end", Duration::from_secs(5));
    let through = states_until_on(&states, Duration::from_secs(2), "after the flood", |s| {
        s.t_ns > end
    });
    assert!(through.iter().all(|s| s.tau == [0.0; 3]));
    // After the flood the helper thread reconnects, and the daemon stays faulted until
    // reset.
    let d = diagnostics_until(&conn, Duration::from_secs(10), "reconnected", |d| {
        d.link.reconnects == 1
    });
    eprintln!("before {:?}\nafter  {:?}", before.link, d.link);
    let rejected = |d: &Diagnostics| d.link.crc_errors + d.link.framing_errors;
    if nonzero {
        // The endless frame never ended before the port was closed (it counts as one
        // framing error only at a delimiter); nothing is taken from it either.
        assert!(rejected(&d) >= rejected(&before), "{:?}", d.link);
    } else {
        // Short garbage frames, each rejected and counted.
        assert!(rejected(&d) > rejected(&before) + 5, "{:?}", d.link);
    }
    assert_eq!(d.link.timeouts, before.link.timeouts + 1);
    let status = armd.armctl("status", &["--json"]);
    ok(&status);
    assert!(stdout(&status).contains("faulted"), "{}", stdout(&status));
    must(&armd, "reset", &[]);
    move_reaches_the_target(&armd, &conn);
    let log = log_of(armd);
    assert!(log.contains("serial link re-established"), "{log}");
    let stats = vdev.stop();
    assert!(get(&stats, "garbage_bytes") > 20_000, "{stats}");
}

/// Enables the daemon and moves the tip to 13.5, 0, 8 in: it gets there, unfaulted.
/// The controller is still the one [`hold`] selected (a reset keeps it).
fn move_reaches_the_target(armd: &SerialArmd, conn: &Connection) {
    must(armd, "enable", &[]);
    must(
        armd,
        "move",
        &["--xyz", "13.5,0,8", "--duration", "2", "--wait"],
    );
    let got = states_until(conn, Duration::from_secs(5), "tip within 0.01 in", |s| {
        dist_to(s, [13.5, 0.0, 8.0]) < 0.01
    });
    let s = got.last().unwrap();
    assert_eq!((s.mode, s.faults), (Mode::Hold.code(), 0), "{s:?}");
}

#[test]
fn an_unplugged_device_plugged_back_at_the_same_path_reconnects_and_works_after_reset() {
    let _one = one_at_a_time();
    // The daemon opens a stable link (like /dev/serial/by-id/…), not the pty itself.
    let dir = armd_tests::scratch_dir("ser_replug");
    let link = dir.join("ttyARM");
    let link_s = link.to_str().unwrap();
    let mut first = Vdev::start(&["--link", link_s, DEVICE_WATCHDOG[0], DEVICE_WATCHDOG[1]]);
    let armd = SerialArmd::with_link_timeout("ser_replug", link_s, RELAXED_TIMEOUT);
    hold(&armd);
    let conn = Connection::connect(&armd.prefix, "ser-replug").unwrap();
    // Unplugged: the device and its link go.
    let gone = first.stop();
    assert!(!link.exists(), "the link outlived its device");
    let got = states_until(&conn, Duration::from_secs(2), "link fault", |s| {
        s.faults & fault::LINK != 0
    });
    assert_eq!(got.last().unwrap().tau, [0.0; 3]);
    armd.wait_log("serial reconnect failed", Duration::from_secs(5));
    // Status tells a link that is down from one that is back but still faulted.
    let down: serde_json::Value =
        serde_json::from_str(&stdout(&armd.armctl("status", &["--json"]))).unwrap();
    assert_eq!(down["link_up"], false, "{down}");
    assert!(
        states_until(&conn, Duration::from_secs(2), "link down", |s| {
            s.flags & flag::LINK_DOWN != 0
        })
        .last()
        .is_some()
    );
    // Plugged back in: a new device (a fresh arm at the hanging pose) at the same path.
    let mut second = Vdev::start(&["--link", link_s, DEVICE_WATCHDOG[0], DEVICE_WATCHDOG[1]]);
    let d = diagnostics_until(&conn, Duration::from_secs(10), "reconnected", |d| {
        d.link.reconnects == 1
    });
    // Faulted until reset, whatever the new device reports: zero torque all along.
    let after = states_until(&conn, Duration::from_secs(2), "300 states", {
        let t = d.t_ns;
        move |s| s.t_ns > t + 300_000_000
    });
    assert!(
        after
            .iter()
            .all(|s| s.tau == [0.0; 3] && s.mode == Mode::Faulted.code()),
        "moved before reset"
    );
    assert!(
        after.iter().all(|s| s.flags & flag::LINK_DOWN == 0),
        "the link is back"
    );
    let back: serde_json::Value =
        serde_json::from_str(&stdout(&armd.armctl("status", &["--json"]))).unwrap();
    assert_eq!(back["link_up"], true, "{back}");
    assert_eq!(back["faults"], serde_json::json!(["link"]), "{back}");
    must(&armd, "reset", &[]);
    move_reaches_the_target(&armd, &conn);
    let log = log_of(armd);
    assert!(log.contains("serial link re-established"), "{log}");
    let stats = second.stop();
    eprintln!("first device: {gone}\nsecond device: {stats}");
    assert!(get(&stats, "hellos") >= 1, "{stats}");
    assert!(get(&stats, "torque_frames") > 500, "{stats}");
}

/// Peak speed of the daemon's rest-to-rest quintic move over `dq` in `t_s`, rad/s.
fn quintic_peak(dq: f64, t_s: f64) -> f64 {
    1.875 * dq.abs() / t_s
}

/// The velocity estimate may exceed the arm's true peak speed by this much, rad/s: two
/// encoder counts (6 µrad each) over one period, and the speed's rise within a period
/// (the device records it at each period's end).
const ESTIMATE_SLACK: f64 = 0.015;

#[test]
fn late_and_bursty_sensor_frames_are_not_motion_no_over_speed_and_the_estimate_stays_honest() {
    let _one = one_at_a_time();
    // From SIGUSR1, for 7 s: every 250 ms the device holds back everything it sends for
    // 40 ms and then sends it at once (40 answers in one burst, each with its own sample
    // time), and once it stalls for 30 ms (its clock jumps: real elapsed time). Its sample
    // clock wraps 5 s after it starts, while the daemon drives the arm.
    let wrap_in = 5_000_000u32;
    let clock_start = (u32::MAX - wrap_in).to_string();
    let mut vdev = Vdev::start(&[
        "--late-ms",
        "40",
        "--late-every-s",
        "0.25",
        "--stall-ms",
        "30",
        "--stall-after-s",
        "3",
        "--faults-for-s",
        "7",
        "--after-usr1",
        "--clock-start-us",
        &clock_start,
        DEVICE_WATCHDOG[0],
        DEVICE_WATCHDOG[1],
    ]);
    // The holds (40 cycles without an answer, more when this machine also delays the pty)
    // must not be a dead link here: this test is about the speed the daemon infers, not
    // about the watchdog.
    let armd = SerialArmd::with_link_timeout("ser_late", &vdev.path, RELAXED_TIMEOUT);
    hold(&armd);
    // Soft gains: for 40 ms in every 250 the controller acts on old angles, and the
    // default ones (Kp 60 on a joint with ω ≈ 68 rad/s) shake the arm then, so that its
    // true speed would have nothing to do with the move's. The feed-forward of the exact
    // model does the tracking.
    must(&armd, "gains", &["--kp", "10", "--kd", "0.5", "--ki", "0"]);
    let conn = Connection::connect(&armd.prefix, "ser-late").unwrap();
    let sub = conn.state_subscriber().unwrap();
    vdev.signal(libc::SIGUSR1);
    // Held still for a second of bursts, then a slow move (through the stall), then held.
    let from = [0.3, 2.0, 1.0];
    let to = [0.45, 1.85, 1.15];
    let move_s = 3.0;
    let mut seen: Vec<State> = Vec::new();
    let mut moving = false;
    let started = Instant::now();
    let deadline = started + Duration::from_secs(60);
    let end = loop {
        assert!(Instant::now() < deadline, "no faults_end from arm-vdev");
        sub.drain(|s| {
            // No over-speed (nor any other) fault, ever.
            assert_eq!(s.faults, 0, "faulted at seq {}: {s:?}", s.seq);
            assert!(
                s.mode == Mode::Hold.code() || s.mode == Mode::Moving.code(),
                "{s:?}"
            );
            seen.push(*s);
        });
        if !moving && started.elapsed() > Duration::from_secs(1) {
            let target = format!("{},{},{}", to[0], to[1], to[2]);
            must(&armd, "move", &["--joint", &target, "--duration", "3"]);
            moving = true;
        }
        if let Some(e) = vdev.try_event("faults_end") {
            break e["t_ns"].as_u64().unwrap();
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let begin = vdev.event_t_ns("faults_begin", Duration::from_secs(1));
    // The move ended where it was going, unfaulted.
    let after = states_until_on(&sub, Duration::from_secs(2), "after the window", |s| {
        s.t_ns > end + 100_000_000
    });
    let last = after.last().unwrap();
    assert_eq!((last.mode, last.faults), (Mode::Hold.code(), 0), "{last:?}");
    assert!(
        last.q.iter().zip(&to).all(|(q, t)| (q - t).abs() < 0.01),
        "{last:?}"
    );
    let d = diagnostics_after(&conn, end, 100);
    drop(log_of(armd));
    let stats = vdev.stop();
    // The truth: the simulated arm's peak speed while the window was open, from the device.
    let peak: Vec<f64> = (0..3)
        .map(|i| stats["peak_speed_rad_s"][i].as_f64().unwrap())
        .collect();
    let window: Vec<&State> = seen
        .iter()
        .filter(|s| (begin..=end).contains(&s.t_ns))
        .collect();
    let worst: Vec<f64> = (0..3)
        .map(|i| window.iter().map(|s| s.qd[i].abs()).fold(0.0, f64::max))
        .collect();
    eprintln!(
        "device: {stats}\nhost: {:?}\n{} states in the window; worst |qd| {worst:.3?} rad/s, \
         true peak {peak:.3?}, the quintic's peak {:.3?}",
        d.link,
        window.len(),
        (0..3)
            .map(|i| quintic_peak(to[i] - from[i], move_s))
            .collect::<Vec<_>>()
    );
    // The estimate is an average of the arm's mean speeds between samples, each taken over
    // the device's time between them: never above the arm's true peak. A burst of 40
    // answers read as one period's motion would show up to 40 times that.
    for s in &window {
        for (i, (qd, peak)) in s.qd.iter().zip(&peak).enumerate() {
            assert!(
                qd.abs() <= peak + ESTIMATE_SLACK,
                "joint {}: estimated {qd} rad/s, the arm's true peak was {peak}: {s:?}",
                i + 1
            );
        }
    }
    // And to the command, independently of the device: the move peaks at 1.875·Δq/T
    // (0.094 rad/s). The arm runs somewhat faster while the controller acts on 40 ms old
    // angles during each hold (measured: the estimate up to 1.9 times the quintic's peak,
    // the truth up to 2.3 times); a burst of 40 answers read as one period's motion would
    // show over 10 times, even through the filter's average of three.
    for s in &window {
        for (i, qd) in s.qd.iter().enumerate() {
            let bound = 3.0 * quintic_peak(to[i] - from[i], move_s) + 0.05;
            assert!(
                qd.abs() <= bound,
                "joint {}: estimated {qd} rad/s, 3 × the move's peak + 0.05 is {bound}: {s:?}",
                i + 1
            );
        }
    }
    assert!(window.len() > 5000, "{} states", window.len());
    // The bursts happened: holds of about 40 answers each (fewer if the machine kept the
    // daemon from sending), and the stall.
    let holds = get(&stats, "late_holds");
    assert!(holds >= 20, "{stats}");
    assert!(get(&stats, "late_frames") >= holds * 20, "{stats}");
    // Each held answer left a cycle without a new measurement, and each burst's newest
    // sample came several periods after the last: flagged for whoever differentiates the
    // logged angles (armctl identify leaves those rows out).
    let off_grid = window
        .iter()
        .filter(|s| s.flags & flag::SAMPLE_OFF_GRID != 0)
        .count() as u64;
    assert!(
        off_grid >= holds * 10,
        "{off_grid} states flagged off the sample grid in {holds} holds"
    );
    assert!(vdev.try_event("stall_end").is_some());
    assert_eq!((d.link.timeouts, d.link.reconnects), (0, 0));
}

/// Torque frames with ENABLE clear the device handled after its `enable_off` event `off`.
fn disabled_since(stats: &Value, off: &Value) -> u64 {
    get(stats, "torque_disabled") - get(off, "torque_disabled")
}

/// Every cycle the loop runs, the open port gets a torque frame: when the daemon does not
/// control the arm, with zero torque and ENABLE clear. Counted by the device (`enable_off`
/// and its stats) against the cycles the daemon ran (the states' `seq`).
#[test]
fn a_disabled_then_e_stopped_daemon_sends_zero_torque_with_enable_clear_every_cycle() {
    let _one = one_at_a_time();
    let mut vdev = Vdev::start(&[DEVICE_WATCHDOG[0], DEVICE_WATCHDOG[1]]);
    let armd = SerialArmd::with_link_timeout("ser_disabled", &vdev.path, RELAXED_TIMEOUT);
    hold(&armd);
    let conn = Connection::connect(&armd.prefix, "ser-disabled").unwrap();
    let sub = conn.state_subscriber().unwrap();
    must(&armd, "disable", &[]);
    let got = states_until_on(&sub, Duration::from_secs(5), "disabled", |s| {
        s.mode == Mode::Disabled.code()
    });
    let first = got.last().unwrap().seq;
    let mut seen = states_until_on(&sub, Duration::from_secs(5), "500 cycles disabled", |s| {
        s.seq >= first + 500
    });
    must(&armd, "estop", &[]);
    let stopped = states_until_on(&sub, Duration::from_secs(5), "e-stopped", |s| {
        s.mode == Mode::EStopped.code()
    });
    let at = stopped.last().unwrap().seq;
    seen.extend(stopped);
    seen.extend(states_until_on(
        &sub,
        Duration::from_secs(5),
        "500 cycles e-stopped",
        |s| s.seq >= at + 500,
    ));
    let last = seen.last().unwrap().seq;
    assert!(
        seen.iter().all(|s| s.tau == [0.0; 3]),
        "zero torque all along"
    );
    drop(log_of(armd));
    let stats = vdev.stop();
    let on = vdev.events("enable_on");
    let off = vdev.events("enable_off");
    eprintln!("device: {stats}\non: {on:?}\noff: {off:?}\ncycles {first}..={last}");
    // Enabled once (the hold), then ENABLE clear from the disable on, never set again.
    assert_eq!((on.len(), off.len()), (1, 1), "{on:?} {off:?}");
    // One frame per cycle the daemon ran since the disable, each with zero torque.
    let since = disabled_since(&stats, &off[0]);
    assert!(
        since > last - first,
        "{since} disabled frames in {} cycles",
        last - first + 1
    );
    assert_eq!(get(&stats, "torque_disabled_nonzero"), 0, "{stats}");
}

/// A device fault (the device's own watchdog, tripped by a 1 s stall while the arm is held)
/// faults the daemon; the port stays open and gets zero torque with ENABLE clear every
/// cycle, which also clears the device's watchdog latch, as §5 says.
#[test]
fn after_a_device_fault_the_device_gets_zero_torque_with_enable_clear_every_cycle() {
    let _one = one_at_a_time();
    // A link timeout longer than the stall: the fault is the device's, not the link's.
    let mut vdev = Vdev::start(&[
        "--watchdog-ms",
        "500",
        "--stall-ms",
        "1000",
        "--stall-after-s",
        "0",
        "--after-usr1",
    ]);
    let armd = SerialArmd::with_link_timeout("ser_dev_fault", &vdev.path, 5000);
    hold(&armd);
    let conn = Connection::connect(&armd.prefix, "ser-dev-fault").unwrap();
    let sub = conn.state_subscriber().unwrap();
    vdev.signal(libc::SIGUSR1);
    let got = states_until_on(&sub, Duration::from_secs(10), "device fault", |s| {
        s.faults & fault::DEVICE != 0
    });
    let faulted = *got.last().unwrap();
    assert_eq!(faulted.mode, Mode::Faulted.code(), "{faulted:?}");
    let after = states_until_on(&sub, Duration::from_secs(5), "1000 cycles faulted", |s| {
        s.seq >= faulted.seq + 1000
    });
    let last = after.last().unwrap().seq;
    assert!(after
        .iter()
        .all(|s| s.tau == [0.0; 3] && s.mode == Mode::Faulted.code()));
    let log = log_of(armd);
    let stats = vdev.stop();
    let off = vdev.events("enable_off");
    eprintln!("device: {stats}\noff: {off:?}");
    assert_eq!(get(&stats, "watchdog_trips"), 1, "{stats}");
    // The fault has its line, though the status cleared at the next frame (the fault's
    // ENABLE clear resets the device's latch) before the helper thread looked.
    assert!(
        log.contains(
            "reports a fault (status 0x04: device watchdog tripped): device fault latched"
        ),
        "{log}"
    );
    assert_eq!(off.len(), 1, "{off:?}");
    assert_eq!(vdev.events("enable_on").len(), 1);
    // The fault's cycle and every one after sent a disabled frame, and the device got them.
    let since = disabled_since(&stats, &off[0]);
    assert!(
        since > last - faulted.seq,
        "{since} disabled frames in {} cycles\n{log}",
        last - faulted.seq + 1
    );
    assert_eq!(get(&stats, "torque_disabled_nonzero"), 0, "{stats}");
}

/// Amplifiers that do not follow ENABLE (the board reports ENABLED clear while the host
/// sends ENABLE) are a device fault after 10 frames of grace: zero torque, `device` latched,
/// a log line that says what happened, and the arm works again after reset once the
/// amplifiers follow.
#[test]
fn amplifiers_that_do_not_follow_enable_are_a_device_fault() {
    let _one = one_at_a_time();
    let mut vdev = Vdev::start(&[
        "--amps-off-ms",
        "500",
        "--amps-off-after-s",
        "0",
        "--after-usr1",
    ]);
    let armd = serial_armd("ser_amps_off", &vdev);
    hold(&armd);
    let conn = Connection::connect(&armd.prefix, "ser-amps-off").unwrap();
    let sub = conn.state_subscriber().unwrap();
    vdev.signal(libc::SIGUSR1);
    let begun = vdev.event_t_ns("amps_off_begin", Duration::from_secs(5));
    let got = states_until_on(&sub, Duration::from_secs(10), "device fault", |s| {
        s.faults & fault::DEVICE != 0
    });
    let faulted = *got.last().unwrap();
    assert_eq!(faulted.mode, Mode::Faulted.code(), "{faulted:?}");
    assert_eq!(faulted.tau, [0.0; 3]);
    // Within the grace and a few periods of the pipeline, not hundreds of milliseconds.
    let after_ms = faulted.t_ns.saturating_sub(begun) as f64 / 1e6;
    assert!(
        after_ms < 100.0,
        "faulted {after_ms} ms after the amplifiers went off"
    );
    armd.wait_log("does not enable its amplifiers", Duration::from_secs(5));
    // Counted where a user looks: `armctl status` (Diagnostics.link_detail, 10 Hz).
    let counted = (0..50).find_map(|_| {
        let out = armd.armctl("status", &["--json"]);
        let s: serde_json::Value = serde_json::from_str(&stdout(&out)).ok()?;
        let n = s["link"]["device_faults"].as_u64()?;
        if n == 0 {
            std::thread::sleep(Duration::from_millis(100));
        }
        (n > 0).then_some(n)
    });
    assert_eq!(counted, Some(1), "device_faults in armctl status --json");
    // Once the amplifiers follow again, reset and enable work.
    vdev.event("amps_off_end", Duration::from_secs(5));
    must(&armd, "reset", &[]);
    must(&armd, "enable", &[]);
    let ok = states_until_on(&sub, Duration::from_secs(5), "hold again", |s| {
        s.mode == Mode::Hold.code()
    });
    assert_eq!(ok.last().unwrap().faults, 0);
    vdev.stop();
}
