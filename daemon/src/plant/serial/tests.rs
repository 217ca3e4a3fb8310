//! Unit tests of the serial plant's conversions.

use super::*;

fn scale() -> Scale {
    Scale::new(&SerialConfig::default())
}

#[test]
fn counts_map_to_angles_from_the_offset() {
    let s = scale();
    let q = s.q(&[0, 1 << 18, -(1 << 19)]);
    // 2^20 counts per revolution: 2^18 is a quarter turn, −2^19 half a turn back.
    assert!((q[0] - 0.0).abs() < 1e-15);
    assert!((q[1] - (std::f64::consts::PI + TAU / 4.0)).abs() < 1e-12);
    assert!((q[2] - (std::f64::consts::FRAC_PI_2 - TAU / 2.0)).abs() < 1e-12);
}

#[test]
fn torques_round_to_dac_counts_and_clip() {
    let s = scale();
    assert_eq!(s.dac(&Joints::new(1.0, -0.00029, 0.0)), [5000, -1, 0]);
    assert_eq!(
        s.dac(&Joints::new(100.0, -100.0, f64::NAN)),
        [32767, -32767, 0]
    );
}

#[test]
fn status_bits_are_named() {
    assert_eq!(
        describe_status(status::ESTOP | status::WATCHDOG),
        "0x06: hardware e-stop, device watchdog tripped"
    );
    assert_eq!(describe_status(0), "0x00: none");
}

#[test]
fn sample_interval_is_the_device_time_between_two_stamps() {
    assert_eq!(sample_interval_us(1_000, 2_000), Some(1_000));
    assert_eq!(sample_interval_us(0, 1), Some(1));
    // A device stalled for 300 ms: real elapsed time, however late the frame came.
    assert_eq!(sample_interval_us(5_000_000, 5_300_000), Some(300_000));
}

#[test]
fn sample_interval_handles_the_u32_wrap() {
    // The counter wraps every 2^32 µs (71.6 min): the difference is modulo 2^32.
    assert_eq!(sample_interval_us(u32::MAX, 999), Some(1_000));
    assert_eq!(sample_interval_us(u32::MAX - 499, 500), Some(1_000));
    assert_eq!(sample_interval_us(u32::MAX, 0), Some(1));
    // The largest forward step, 2^31 − 1 µs, across the wrap too.
    assert_eq!(
        sample_interval_us(u32::MAX - 9, (1 << 31) - 11),
        Some((1 << 31) - 1)
    );
}

#[test]
fn a_sample_not_later_than_the_last_is_no_new_measurement() {
    // The same sample again (a device answering without sampling again).
    assert_eq!(sample_interval_us(1_000, 1_000), None);
    assert_eq!(sample_interval_us(u32::MAX, u32::MAX), None);
    // An older one, also across the wrap: 2^31 µs or more forward reads as backwards.
    assert_eq!(sample_interval_us(2_000, 1_000), None);
    assert_eq!(sample_interval_us(999, u32::MAX), None);
    assert_eq!(sample_interval_us(0, 1 << 31), None);
    assert_eq!(sample_interval_us(0, (1 << 31) - 1), Some((1 << 31) - 1));
}

#[test]
fn a_version_mismatch_names_both_versions_as_major_minor() {
    use armd_serial_proto::version;
    let e = |device| {
        LinkError::Version {
            port: "/dev/ttyUSB0".into(),
            device,
            host: armd_serial_proto::PROTOCOL_VERSION,
        }
        .to_string()
    };
    // Old firmware: refused, and told why there is no fallback.
    let old = e(version(1, 0));
    assert!(
        old.starts_with(
            "serial device on /dev/ttyUSB0 speaks protocol version 1.0, armd speaks version \
             1.1: update the firmware or armd so that they match"
        ),
        "{old}"
    );
    assert!(old.contains("sample time"), "{old}");
    // Another major: just both versions.
    assert_eq!(
        e(version(2, 0)),
        "serial device on /dev/ttyUSB0 speaks protocol version 2.0, armd speaks version 1.1: \
         update the firmware or armd so that they match"
    );
}

#[test]
fn hold_with_zero_torque_still_sends_enable() {
    // Hold at an exact equilibrium commands exactly zero: the amplifiers stay on.
    let s = scale();
    let t = torque_frame(&s, 5, &Joints::zeros(), true);
    assert_eq!(
        (t.seq, t.tau, t.flags),
        (5, [0, 0, 0], torque_flags::ENABLE)
    );
    let t = torque_frame(&s, 6, &Joints::new(1.0, -1.0, 0.5), true);
    assert_eq!(
        (t.tau, t.flags),
        ([5000, -5000, 2500], torque_flags::ENABLE)
    );
}

#[test]
fn without_enable_the_frame_carries_zero_torque_and_enable_clear() {
    // Disabled, faulted, e-stopped: whatever torque the caller passes.
    let t = torque_frame(&scale(), 7, &Joints::new(1.0, -1.0, 0.5), false);
    assert_eq!((t.tau, t.flags), ([0, 0, 0], 0));
}

#[test]
fn torque_rounds_to_the_nearest_count_halves_away_from_zero() {
    // 0.0002 N·m per count: 0.0001 N·m is half a count.
    let s = scale();
    assert_eq!(s.dac(&Joints::new(0.0001, -0.0001, 0.0005)), [1, -1, 3]);
    assert_eq!(s.dac(&Joints::new(0.000099, -0.000099, 0.0)), [0, 0, 0]);
    // Never −32768, the one value the device is told to clip (§3).
    assert_eq!(
        s.dac(&Joints::new(-6.5536, -1e9, f64::NEG_INFINITY)),
        [-32767; 3]
    );
}

#[test]
fn counts_map_to_angles_exactly_without_rounding() {
    // q = offset + counts · 2π / counts_per_rev in f64: no rounding on the host beyond the
    // float product; one count is 2π/2^20 rad.
    let s = scale();
    let one = s.q(&[1, 0, 0]);
    assert_eq!(one[0], TAU / f64::from(1u32 << 20));
    assert_eq!(s.q(&[-1, 0, 0])[0], -one[0]);
}

fn info(rate_hz: u16, watchdog_ms: u16) -> Info {
    Info {
        protocol_version: armd_serial_proto::PROTOCOL_VERSION,
        nonce: 1,
        device_id: 1,
        firmware_version: 1,
        counts_per_rev: [1 << 20; 3],
        rate_hz,
        watchdog_ms,
    }
}

#[test]
fn the_device_rate_must_equal_the_loop_rate() {
    let cfg = SerialConfig::default();
    assert!(handshake::check_info(&cfg, 1000, info(1000, 50)).is_ok());
    let e = handshake::check_info(&cfg, 1000, info(500, 50)).unwrap_err();
    assert!(e.is_refusal());
    assert_eq!(
        e.to_string(),
        "serial device on /dev/ttyUSB0 expects torque frames at 500 Hz (its Info rate_hz), \
         armd's loop runs at 1000 Hz (loop.rate_hz): they must be equal"
    );
}

#[test]
fn the_device_watchdog_must_lie_within_its_bounds() {
    let cfg = SerialConfig::default();
    assert_eq!(cfg.device_watchdog_max_ms, 100);
    assert_eq!(handshake::MIN_WATCHDOG_PERIODS, 5);
    assert_eq!(handshake::min_watchdog_ms(1000), 5);
    assert_eq!(handshake::min_watchdog_ms(300), 17);
    for ms in [5, 50, 100] {
        assert!(
            handshake::check_info(&cfg, 1000, info(1000, ms)).is_ok(),
            "{ms}"
        );
    }
    let long = handshake::check_info(&cfg, 1000, info(1000, 250)).unwrap_err();
    assert!(long.is_refusal());
    assert!(
        long.to_string().contains(
            "command watchdog of 250 ms (its Info watchdog_ms), longer than the maximum of \
             100 ms (serial.device_watchdog_max_ms)"
        ),
        "{long}"
    );
    let short = handshake::check_info(&cfg, 1000, info(1000, 4)).unwrap_err();
    assert!(short.is_refusal());
    assert!(
        short
            .to_string()
            .contains("command watchdog of 4 ms (its Info watchdog_ms), shorter than the minimum of 5 ms (5 control periods)"),
        "{short}"
    );
    // The configuration moves the upper bound.
    let relaxed = SerialConfig {
        device_watchdog_max_ms: 1000,
        ..SerialConfig::default()
    };
    assert!(handshake::check_info(&relaxed, 1000, info(1000, 1000)).is_ok());
}

#[test]
fn a_repeating_reconnect_failure_is_logged_again_at_most_once_per_interval() {
    use std::time::{Duration, Instant};
    let every = Duration::from_secs(10);
    let mut log = helper::FailureLog::new(every);
    let t0 = Instant::now();
    let at = |s: f64| t0 + Duration::from_secs_f64(s);
    let a = "speaks protocol version 2.0";
    let b = "cannot open /dev/ttyUSB0";
    // Each distinct reason when first seen.
    assert_eq!(
        log.note(a, at(0.0)).as_deref(),
        Some("serial reconnect failed (retrying): speaks protocol version 2.0")
    );
    assert!(log.note(a, at(0.5)).is_none());
    assert!(log.note(b, at(1.0)).is_some());
    assert!(log.note(a, at(1.5)).is_none());
    assert!(log.note(b, at(2.0)).is_none());
    // Again after the interval, with the attempts that failed alike meanwhile.
    let again = log.note(a, at(10.0)).expect("due again");
    assert!(
        again.starts_with("serial reconnect failed (retrying): speaks protocol version 2.0")
            && again.contains("2 more attempts failed alike"),
        "{again}"
    );
    assert!(log.note(a, at(19.9)).is_none());
    assert!(log.note(a, at(20.0)).is_some());
    assert!(log.note(b, at(11.0)).is_some());
    // After a success every reason is new again.
    log.clear();
    assert!(log.note(a, at(20.5)).is_some());
}

#[test]
fn a_pseudo_terminal_refuses_low_latency_and_the_warning_names_the_fix() {
    let pty = nix::pty::openpty(None, None).expect("openpty");
    let e = port::set_low_latency(pty.slave).expect_err("a pty has no serial_struct");
    // Our own descriptors.
    let _ = nix::unistd::close(pty.master);
    let _ = nix::unistd::close(pty.slave);
    let w = port::low_latency_warning("/dev/ttyUSB0", &e);
    assert!(w.contains("`setserial /dev/ttyUSB0 low_latency`"), "{w}");
    assert!(w.contains("systemd/99-armd-serial.rules"), "{w}");
    assert_eq!(port::ASYNC_LOW_LATENCY, 0x2000);
}

#[test]
fn the_udev_rule_names_the_port_and_sets_the_latency_timer() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../systemd/99-armd-serial.rules"
    );
    let rules = std::fs::read_to_string(path).expect("systemd/99-armd-serial.rules");
    assert!(rules.contains("ATTR{latency_timer}=\"1\""), "{rules}");
    assert!(rules.contains("SYMLINK+=\"armd-arm\""), "{rules}");
    assert!(rules.contains("ATTRS{idVendor}==\"0403\""), "{rules}");
}

/// docs/serial-protocol.md states the bounds and the rounding that the code applies.
#[test]
fn the_protocol_document_states_the_host_bounds() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/serial-protocol.md");
    let doc = std::fs::read_to_string(path).expect("docs/serial-protocol.md");
    let flat = doc.split_whitespace().collect::<Vec<_>>().join(" ");
    let cfg = SerialConfig::default();
    for fact in [
        format!(
            "at least {} control periods",
            handshake::MIN_WATCHDOG_PERIODS
        ),
        format!(
            "`serial.device_watchdog_max_ms` (default {} ms)",
            cfg.device_watchdog_max_ms
        ),
        "halves away from zero".to_string(),
        "−32768 as −32767".to_string(),
        "99-armd-serial.rules".to_string(),
        format!("at most once every {} s", helper::REPEAT_EVERY.as_secs()),
    ] {
        assert!(
            flat.contains(&fact),
            "docs/serial-protocol.md does not say `{fact}`"
        );
    }
}
