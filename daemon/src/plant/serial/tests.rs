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
