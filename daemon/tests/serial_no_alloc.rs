//! The serial plant's `read`/`write` allocate nothing, in steady state and on the link
//! timeout path, over a real pseudo-terminal to a minimal scripted device (a thread here).
//! A counting allocator counts only on this thread and only inside the plant's calls.

use armd::plant::{Plant, PlantError, SerialPlant};
use armd::Joints;
use armd_config::SerialConfig;
use armd_serial_proto::{encode, Decoder, Info, Message, Sensor, MAX_WIRE, PROTOCOL_VERSION};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

mod support;
use support::counted;

/// A pseudo-terminal: (master, slave path). The slave stays open so the path stays valid.
fn pty() -> (OwnedFd, OwnedFd, String) {
    let (mut m, mut s) = (-1, -1);
    // SAFETY: out-pointers to two ints; the rest may be null.
    let r = unsafe {
        libc::openpty(
            &mut m,
            &mut s,
            std::ptr::null_mut(),
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    assert_eq!(r, 0);
    // SAFETY: fresh descriptors from openpty.
    let (m, s) = unsafe { (OwnedFd::from_raw_fd(m), OwnedFd::from_raw_fd(s)) };
    let mut name = [0 as libc::c_char; 128];
    // SAFETY: valid buffer; then a NUL-terminated string; raw mode on a valid termios.
    let path = unsafe {
        assert_eq!(libc::ttyname_r(s.as_raw_fd(), name.as_mut_ptr(), 128), 0);
        let mut t: libc::termios = std::mem::zeroed();
        libc::tcgetattr(s.as_raw_fd(), &mut t);
        libc::cfmakeraw(&mut t);
        libc::tcsetattr(s.as_raw_fd(), libc::TCSANOW, &t);
        std::ffi::CStr::from_ptr(name.as_ptr())
            .to_string_lossy()
            .into_owned()
    };
    (m, s, path)
}

/// Answers Hello with Info and each torque frame with a sensor frame, while `answer`.
fn device(master: OwnedFd, answer: Arc<AtomicBool>, stop: Arc<AtomicBool>) {
    let fd = master.as_raw_fd();
    let mut dec = Decoder::new();
    let mut buf = [0u8; 256];
    let mut seq = 0u16;
    while !stop.load(Ordering::Relaxed) {
        let mut pfd = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd; `buf` valid for its length.
        let n = unsafe {
            libc::poll(&mut pfd, 1, 10);
            libc::read(fd, buf.as_mut_ptr().cast(), buf.len())
        };
        for &b in &buf[..n.max(0) as usize] {
            let reply = match dec.push(b) {
                Some(Ok(Message::Hello(h))) => Message::Info(Info {
                    protocol_version: PROTOCOL_VERSION,
                    nonce: h.nonce,
                    device_id: 9,
                    firmware_version: 1,
                    counts_per_rev: SerialConfig::default().encoder_counts_per_rev,
                    rate_hz: 1000,
                    watchdog_ms: 50,
                }),
                Some(Ok(Message::Torque(t))) if answer.load(Ordering::Relaxed) => {
                    seq = seq.wrapping_add(1);
                    Message::Sensor(Sensor {
                        seq,
                        ack: t.seq,
                        counts: [seq as i32, 2, 3],
                        status: 0,
                        rx_errors: 0,
                    })
                }
                _ => continue,
            };
            let mut out = [0u8; MAX_WIRE];
            let k = encode(&reply, &mut out).unwrap();
            // SAFETY: `out` valid for `k` bytes.
            unsafe { libc::write(fd, out.as_ptr().cast(), k) };
        }
    }
}

/// This test counts allocations, not time: the link timeout is long enough that the device
/// thread, descheduled for tens of ms on a busy machine, never takes the link down early
/// (a 20-period timeout did, in CI).
const TIMEOUT_PERIODS: u32 = 200;

/// The serial plant after its handshake with [`device`] on a fresh pty.
struct Rig {
    plant: SerialPlant,
    /// Whether the device answers torque frames.
    answer: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    dev: std::thread::JoinHandle<()>,
    /// Closing it (with the plant) ends the device's blocking read.
    slave: OwnedFd,
}

fn rig() -> Rig {
    let (master, slave, path) = pty();
    let answer = Arc::new(AtomicBool::new(true));
    let stop = Arc::new(AtomicBool::new(false));
    let dev = {
        let (a, s) = (Arc::clone(&answer), Arc::clone(&stop));
        std::thread::spawn(move || device(master, a, s))
    };
    let cfg = SerialConfig {
        port: path,
        link_timeout_periods: TIMEOUT_PERIODS,
        ..SerialConfig::default()
    };
    let plant = SerialPlant::open(&cfg).expect("handshake");
    Rig {
        plant,
        answer,
        stop,
        dev,
        slave,
    }
}

#[test]
fn serial_read_and_write_allocate_nothing() {
    let Rig {
        mut plant,
        answer,
        stop,
        dev,
        slave: _slave,
    } = rig();
    assert_eq!(plant.info().device_id, 9);
    let tau = Joints::new(0.1, -0.2, 0.3);
    // Warm up, then count 1000 periods of read → write.
    for _ in 0..50 {
        let _ = plant.read();
        plant.write(&tau).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut total = 0;
    for _ in 0..1000 {
        let (r, n) = counted(|| {
            let r = plant.read();
            plant.write(&tau).map(|_| r)
        });
        total += n;
        r.unwrap().unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(total, 0, "allocations in 1000 steady-state periods");
    assert!(plant.counters().sensor_frames > 900);
    // The device goes silent: TIMEOUT_PERIODS unanswered cycles later read fails, still
    // allocation-free.
    answer.store(false, Ordering::Relaxed);
    let mut result = Ok(());
    for _ in 0..TIMEOUT_PERIODS + 25 {
        let (r, n) = counted(|| {
            let r = plant.read();
            let _ = plant.write(&tau);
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
    stop.store(true, Ordering::Relaxed);
    dev.join().unwrap();
}

/// Each reading says how many periods separate it from the previous measurement: 0 for a
/// read that found no answer (the previous angles again), and the whole gap for the first
/// answer after unanswered frames, so the velocity estimate divides motion by the time it
/// took (a late frame once made the loop see a whole gap's motion in one period: a fake
/// over-speed fault). Whatever the device's timing, the periods of all readings add up to
/// the reads done, less the age of the newest measurement.
#[test]
fn serial_readings_carry_the_periods_between_measurements() {
    let Rig {
        mut plant,
        answer,
        stop,
        dev,
        slave,
    } = rig();
    let tau = Joints::new(0.1, -0.2, 0.3);
    let (mut reads, mut sum, mut longest, mut repeats) = (0u64, 0u64, 0u64, 0u64);
    for i in 0..300 {
        // Frames 100..130 go unanswered.
        answer.store(!(100..130).contains(&i), Ordering::Relaxed);
        let r = plant.read().expect("read");
        reads += 1;
        let periods = r.periods.expect("the serial plant knows its sample times");
        sum += periods;
        longest = longest.max(periods);
        repeats += u64::from(periods == 0);
        plant.write(&tau).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    let age = reads - sum;
    assert!(
        age < u64::from(TIMEOUT_PERIODS),
        "{reads} reads, periods add up to {sum}"
    );
    assert!(
        repeats >= 29,
        "only {repeats} reads without a new measurement"
    );
    assert!(
        longest >= 31,
        "the first answer after the gap spans {longest} periods"
    );
    stop.store(true, Ordering::Relaxed);
    // Nothing more is written: closing every slave descriptor ends the device's blocking read.
    drop(plant);
    drop(slave);
    dev.join().unwrap();
}
