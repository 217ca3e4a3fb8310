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
