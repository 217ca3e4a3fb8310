//! The serial plant's `read`/`write` allocate nothing, in steady state and on the link
//! timeout path, over a real pseudo-terminal to a minimal scripted device (a thread here).
//! A counting allocator counts only on this thread and only inside the plant's calls.
//!
//! The same rig shows that readings are timed by the device's clock: the scripted device's
//! arm moves at a constant speed on its own clock, so every reading must say exactly that
//! speed, whatever the host's or the device's timing.

use armd::plant::SerialPlant;
use armd_config::SerialConfig;
use armd_core::plant::{Plant, PlantError};
use armd_core::Joints;
use armd_serial_proto::{
    encode, status, torque_flags, Decoder, Info, Message, Sensor, MAX_WIRE, PROTOCOL_VERSION,
};
use nix::poll::{poll, PollFd, PollFlags};
use nix::sys::termios::{cfmakeraw, tcgetattr, tcsetattr, SetArg};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use armd_alloc_count::counted;

/// A pseudo-terminal: (master, slave path). The slave stays open so the path stays valid.
fn pty() -> (OwnedFd, OwnedFd, String) {
    let pty = nix::pty::openpty(None, None).expect("openpty");
    // SAFETY: fresh descriptors from openpty, owned from here on.
    let (m, s) = unsafe {
        (
            OwnedFd::from_raw_fd(pty.master),
            OwnedFd::from_raw_fd(pty.slave),
        )
    };
    let path = nix::unistd::ttyname(s.as_raw_fd())
        .expect("ttyname")
        .to_string_lossy()
        .into_owned();
    // Raw mode: no echo, no byte mangling.
    let mut t = tcgetattr(s.as_raw_fd()).expect("tcgetattr");
    cfmakeraw(&mut t);
    tcsetattr(s.as_raw_fd(), SetArg::TCSANOW, &t).expect("tcsetattr");
    (m, s, path)
}

/// The scripted device's sample clock starts this close to its u32 wrap, so every test
/// here crosses it (150 ms in).
const CLOCK_START_US: u32 = u32::MAX - 150_000;

/// The scripted arm: joint 1 at one encoder count per µs of the device's clock (2π/2²⁰ rad
/// per count: 5.99 rad/s), so a reading's Δq/Δt is exact, with no quantisation.
const SPEED_RAD_S: f64 = std::f64::consts::TAU / 1_048_576.0 * 1e6;

/// What the scripted device does, set by the test.
#[derive(Default)]
struct Script {
    /// Answer torque frames (otherwise ignore them).
    answer: AtomicBool,
    /// Answer with the last sample again instead of sampling anew.
    repeat: AtomicBool,
    /// Hold each answer this long after sampling it (a late frame), ms.
    late_ms: AtomicU64,
    /// Send one unsolicited Info before the next answer.
    stray_info: AtomicBool,
}

/// Answers Hello with Info and each torque frame with a sensor frame, as `script` says:
/// the sample is joint 1 at [`SPEED_RAD_S`] on the device's clock, stamped with that clock.
fn device(master: OwnedFd, script: Arc<Script>, stop: Arc<AtomicBool>) {
    let info = |nonce| {
        Message::Info(Info {
            protocol_version: PROTOCOL_VERSION,
            nonce,
            device_id: 9,
            firmware_version: 1,
            counts_per_rev: SerialConfig::default().encoder_counts_per_rev,
            rate_hz: 1000,
            watchdog_ms: 50,
        })
    };
    let fd = master.as_raw_fd();
    let mut dec = Decoder::new();
    let mut buf = [0u8; 256];
    let mut seq = 0u16;
    let t0 = Instant::now();
    let mut last = (0i32, CLOCK_START_US);
    while !stop.load(Ordering::Relaxed) {
        let _ = poll(&mut [PollFd::new(fd, PollFlags::POLLIN)], 10);
        let n = nix::unistd::read(fd, &mut buf).unwrap_or(0);
        for &b in &buf[..n] {
            let reply = match dec.push(b) {
                Some(Ok(Message::Hello(h))) => info(h.nonce),
                Some(Ok(Message::Torque(t))) if script.answer.load(Ordering::Relaxed) => {
                    if script.stray_info.swap(false, Ordering::Relaxed) {
                        let mut out = [0u8; MAX_WIRE];
                        let k = encode(&info(7), &mut out).unwrap();
                        let _ = nix::unistd::write(fd, &out[..k]);
                    }
                    seq = seq.wrapping_add(1);
                    if !script.repeat.load(Ordering::Relaxed) {
                        let us = t0.elapsed().as_micros() as u32;
                        last = (us as i32, CLOCK_START_US.wrapping_add(us));
                    }
                    let late = script.late_ms.load(Ordering::Relaxed);
                    if late > 0 {
                        std::thread::sleep(Duration::from_millis(late));
                    }
                    Message::Sensor(Sensor {
                        seq,
                        ack: t.seq,
                        counts: [last.0, 2, 3],
                        // Amplifiers that follow ENABLE, as a working board's do.
                        status: if t.flags & torque_flags::ENABLE != 0 {
                            status::ENABLED
                        } else {
                            0
                        },
                        rx_errors: 0,
                        t_us: last.1,
                    })
                }
                _ => continue,
            };
            let mut out = [0u8; MAX_WIRE];
            let k = encode(&reply, &mut out).unwrap();
            let _ = nix::unistd::write(fd, &out[..k]);
        }
    }
}

/// The loop's period the plant is opened with.
const PERIOD_S: f64 = 0.001;

/// This test counts allocations, not time: the link timeout is long enough that the device
/// thread, descheduled for tens of ms on a busy machine, never takes the link down early
/// (a 20-period timeout did, in CI).
const TIMEOUT_PERIODS: u32 = 200;

/// The serial plant after its handshake with [`device`] on a fresh pty.
struct Rig {
    plant: SerialPlant,
    /// What the device does.
    script: Arc<Script>,
    stop: Arc<AtomicBool>,
    dev: std::thread::JoinHandle<()>,
    /// Closing it (with the plant) ends the device's blocking read.
    slave: OwnedFd,
}

fn rig() -> Rig {
    let (master, slave, path) = pty();
    let script = Arc::new(Script::default());
    script.answer.store(true, Ordering::Relaxed);
    let stop = Arc::new(AtomicBool::new(false));
    let dev = {
        let (a, s) = (Arc::clone(&script), Arc::clone(&stop));
        std::thread::spawn(move || device(master, a, s))
    };
    let cfg = SerialConfig {
        port: path,
        link_timeout_periods: TIMEOUT_PERIODS,
        ..SerialConfig::default()
    };
    let plant = SerialPlant::open(&cfg, PERIOD_S).expect("handshake");
    Rig {
        plant,
        script,
        stop,
        dev,
        slave,
    }
}

#[test]
fn serial_read_and_write_allocate_nothing() {
    let Rig {
        mut plant,
        script,
        stop,
        dev,
        slave: _slave,
    } = rig();
    assert_eq!(plant.info().device_id, 9);
    let tau = Joints::new(0.1, -0.2, 0.3);
    // Warm up, then count 1000 periods of read → write.
    for _ in 0..50 {
        let _ = plant.read();
        plant.write(&tau, true).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut total = 0;
    for _ in 0..1000 {
        let (r, n) = counted(|| {
            let r = plant.read();
            plant.write(&tau, true).map(|_| r)
        });
        total += n;
        r.unwrap().unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(total, 0, "allocations in 1000 steady-state periods");
    assert!(plant.counters().sensor_frames > 900);
    // The device goes silent: TIMEOUT_PERIODS unanswered cycles later read fails, still
    // allocation-free.
    script.answer.store(false, Ordering::Relaxed);
    let mut result = Ok(());
    for _ in 0..TIMEOUT_PERIODS + 25 {
        let (r, n) = counted(|| {
            let r = plant.read();
            let _ = plant.write(&tau, true);
            r
        });
        total += n;
        if let Err(e) = r {
            result = Err(e);
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(result, Err(PlantError::Timeout));
    assert_eq!(total, 0, "allocations on the timeout path");
    assert_eq!(plant.counters().timeouts, 1);
    // After the timeout the port stays open and every cycle still sends a frame (zero
    // torque, ENABLE clear), allocation-free, also while the helper thread borrows the port
    // for a handshake (after 500 ms) and gives it back (the device answers no torque frame).
    let frames = plant.counters().torque_frames;
    for _ in 0..800 {
        let ((), n) = counted(|| {
            let _ = plant.read();
            let _ = plant.write(&tau, true);
        });
        total += n;
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(total, 0, "allocations after the link timeout");
    assert!(
        plant.counters().torque_frames - frames >= 400,
        "frames after the timeout: {}",
        plant.counters()
    );
    stop.store(true, Ordering::Relaxed);
    dev.join().unwrap();
}

/// One reading's speed of joint 1 against the previous measurement, if it is a new one.
struct Timed {
    q_prev: f64,
    /// Device time covered by the readings so far, s.
    total_s: f64,
    new: u64,
    repeats: u64,
    longest_periods: f64,
}

impl Timed {
    fn new(q0: f64) -> Self {
        Self {
            q_prev: q0,
            total_s: 0.0,
            new: 0,
            repeats: 0,
            longest_periods: 0.0,
        }
    }

    /// Takes a reading: a new measurement must show the scripted arm's exact speed.
    fn take(&mut self, what: &str, q: f64, periods: f64) {
        if periods == 0.0 {
            assert_eq!(
                q, self.q_prev,
                "{what}: no new measurement, yet the angle moved"
            );
            self.repeats += 1;
            return;
        }
        let dt = periods * PERIOD_S;
        let speed = (q - self.q_prev) / dt;
        assert!(
            (speed / SPEED_RAD_S - 1.0).abs() < 1e-6,
            "{what}: Δq/Δt = {speed} rad/s over {periods} periods, the arm moves at {SPEED_RAD_S}"
        );
        self.q_prev = q;
        self.total_s += dt;
        self.new += 1;
        self.longest_periods = self.longest_periods.max(periods);
    }
}

/// Each reading gives the device time since the previous measurement (its `t_us`, across
/// the u32 wrap): 0 for a read without a new measurement (the previous angles again), the
/// whole gap for the first answer after unanswered frames, and the true gap when the host
/// itself was descheduled between a read and its write, or the device's answers came late
/// and in bursts. So Δq/Δt is the arm's speed in every case: inferring the time from the
/// host's side (which torque frame an answer acknowledges) read 40 ms of motion as one
/// period's after such a host stall, a fake over-speed fault.
#[test]
fn serial_readings_are_timed_by_the_device_clock() {
    let Rig {
        mut plant,
        script,
        stop,
        dev,
        slave,
    } = rig();
    let tau = Joints::new(0.1, -0.2, 0.3);
    let mut timed = Timed::new(plant.q()[0]);
    let first = plant.q()[0];
    for i in 0..400 {
        // Frames 100..130 go unanswered; answers 300..310 are held 15 ms each (a late,
        // then bursty device).
        script
            .answer
            .store(!(100..130).contains(&i), Ordering::Relaxed);
        script.late_ms.store(
            if (300..310).contains(&i) { 15 } else { 0 },
            Ordering::Relaxed,
        );
        let r = plant.read().expect("read");
        let periods = r.periods.expect("the serial plant knows its sample times");
        timed.take(&format!("read {i}"), r.q[0], periods);
        if i == 200 {
            // This thread descheduled between its read and its write.
            std::thread::sleep(Duration::from_millis(40));
        }
        plant.write(&tau, true).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    // The readings' intervals add up to the device time between the first and the last
    // measurement, which the scripted arm's angle also measures.
    let moved_s = (timed.q_prev - first) / SPEED_RAD_S;
    assert!(
        (timed.total_s - moved_s).abs() < 1e-9,
        "intervals add up to {} s, the arm moved for {moved_s} s",
        timed.total_s
    );
    assert!(timed.new > 250, "only {} new measurements", timed.new);
    assert!(
        timed.repeats >= 29,
        "only {} reads without a new measurement",
        timed.repeats
    );
    assert!(
        timed.longest_periods >= 40.0,
        "the longest interval spans {} periods",
        timed.longest_periods
    );
    assert_eq!(plant.counters().stale_time, 0);
    stop.store(true, Ordering::Relaxed);
    // Nothing more is written: closing every slave descriptor ends the device's blocking read.
    drop(plant);
    drop(slave);
    dev.join().unwrap();
}

/// A device that answers every torque frame but with the same sample (a frozen sensor, or
/// one answering faster than it samples): the frames are taken for their status only, no
/// reading is new, and after the link timeout the link faults as if it were silent.
#[test]
fn answers_that_repeat_an_old_sample_are_no_new_measurement_and_time_the_link_out() {
    let Rig {
        mut plant,
        script,
        stop,
        dev,
        slave,
    } = rig();
    let tau = Joints::new(0.1, -0.2, 0.3);
    for _ in 0..20 {
        let _ = plant.read().expect("read");
        plant.write(&tau, true).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    script.repeat.store(true, Ordering::Relaxed);
    let frames_before = plant.counters().sensor_frames;
    let mut result = Ok(());
    // One answer may still be in flight with a new sample.
    let mut fresh = 0;
    for _ in 0..TIMEOUT_PERIODS + 25 {
        match plant.read() {
            Ok(r) => fresh += u32::from(r.periods != Some(0.0)),
            Err(e) => {
                result = Err(e);
                break;
            }
        }
        plant.write(&tau, true).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(result, Err(PlantError::Timeout));
    assert!(fresh <= 1, "{fresh} new measurements from a frozen sample");
    let c = plant.counters();
    assert!(
        c.sensor_frames - frames_before >= u64::from(TIMEOUT_PERIODS) / 2,
        "the device kept answering: {c}"
    );
    assert!(c.stale_time >= u64::from(TIMEOUT_PERIODS) / 2, "{c}");
    assert_eq!(c.timeouts, 1);
    stop.store(true, Ordering::Relaxed);
    drop(plant);
    drop(slave);
    dev.join().unwrap();
}

#[test]
fn an_unsolicited_info_mid_session_is_ignored_and_counted() {
    let Rig {
        mut plant,
        script,
        stop,
        dev,
        slave,
    } = rig();
    let tau = Joints::new(0.1, -0.2, 0.3);
    let cycle = |plant: &mut SerialPlant| {
        plant.read().expect("read: the stray Info faults nothing");
        plant.write(&tau, true).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    };
    for _ in 0..20 {
        cycle(&mut plant);
    }
    assert_eq!(plant.counters().unexpected, 0);
    script.stray_info.store(true, Ordering::Relaxed);
    let deadline = Instant::now() + Duration::from_secs(5);
    while plant.counters().unexpected == 0 && Instant::now() < deadline {
        cycle(&mut plant);
    }
    let c = plant.counters();
    assert_eq!(c.unexpected, 1, "{c}");
    assert_eq!(c.malformed + c.crc_errors + c.framing_errors, 0, "{c}");
    stop.store(true, Ordering::Relaxed);
    drop(plant);
    drop(slave);
    dev.join().unwrap();
}
