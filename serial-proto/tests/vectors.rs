//! The byte-exact test vectors of `docs/serial-protocol.md`: each message encodes to
//! exactly these bytes and the bytes decode back to it. (The same bytes were also produced
//! independently with Python's `struct` and `zlib.crc32` and a textbook COBS.)

use armd_serial_proto::{encode, Decoder, Hello, Info, Message, Sensor, Torque, MAX_WIRE};

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

fn vectors() -> Vec<(Message, Vec<u8>)> {
    vec![
        (
            Message::Hello(Hello {
                protocol_version: 1,
                nonce: 0x1234_5678,
            }),
            hex("03 01 01 09 78 56 34 12 A1 5F 6E 7E 00"),
        ),
        (
            Message::Info(Info {
                protocol_version: 1,
                nonce: 0x1234_5678,
                device_id: 42,
                firmware_version: 0x0103,
                counts_per_rev: [1_048_576; 3],
                rate_hz: 1000,
                watchdog_ms: 50,
            }),
            hex(
                "03 81 01 06 78 56 34 12 2A 01 01 03 03 01 01 02 10 01 01 02 10 \
                 01 01 02 10 04 E8 03 32 05 E9 F0 D5 70 00",
            ),
        ),
        (
            Message::Torque(Torque {
                seq: 0,
                tau: [0, 0, 0],
                flags: 0,
            }),
            hex("02 02 01 01 01 01 01 01 01 01 05 4B B8 7F E7 00"),
        ),
        (
            Message::Torque(Torque {
                seq: 7,
                tau: [1000, -2500, 0],
                flags: 1,
            }),
            hex("03 02 07 05 E8 03 3C F6 01 06 01 36 63 1E 85 00"),
        ),
        (
            Message::Sensor(Sensor {
                seq: 7,
                ack: 7,
                counts: [0, 524_288, -1],
                status: 0x08,
                rx_errors: 3,
            }),
            hex(
                "03 82 07 02 07 01 01 01 01 01 01 02 08 07 FF FF FF FF 08 03 05 \
                 CF DA 33 38 00",
            ),
        ),
    ]
}

#[test]
fn messages_encode_to_the_documented_bytes() {
    for (msg, wire) in vectors() {
        let mut buf = [0u8; MAX_WIRE];
        let n = encode(&msg, &mut buf).unwrap();
        assert_eq!(&buf[..n], &wire[..], "{msg:?}");
    }
}

#[test]
fn documented_bytes_decode_to_the_messages() {
    let mut dec = Decoder::new();
    for (msg, wire) in vectors() {
        let got: Vec<_> = wire.iter().filter_map(|&b| dec.push(b)).collect();
        assert_eq!(got, vec![Ok(msg)]);
    }
    assert_eq!(dec.counters().frames, 5);
    assert_eq!(dec.counters().rejected(), 0);
}

#[test]
fn documented_frame_sizes() {
    // Wire bytes per frame (delimiter included), as in the bandwidth table of the doc.
    let sizes: Vec<usize> = vectors().iter().map(|(_, w)| w.len()).collect();
    assert_eq!(sizes, [13, 35, 16, 16, 26]);
    assert_eq!(MAX_WIRE, 35);
}

#[test]
fn a_flipped_bit_is_rejected_as_a_crc_error() {
    // The doc's example of a rejected frame: the Torque vector with bit 0 of byte 4 flipped.
    let mut wire = hex("03 02 07 05 E8 03 3C F6 01 06 01 36 63 1E 85 00");
    wire[4] ^= 0x01;
    let mut dec = Decoder::new();
    let got: Vec<_> = wire.iter().filter_map(|&b| dec.push(b)).collect();
    assert_eq!(got, vec![Err(armd_serial_proto::FrameError::Crc)]);
    assert_eq!(dec.counters().crc_errors, 1);
}

#[test]
fn a_foreign_version_info_still_names_its_version() {
    // A version-2 device that grew its Info: only the common header is read.
    let msg = Message::Foreign {
        kind: 0x81,
        protocol_version: 2,
        nonce: 0x1234_5678,
    };
    let mut buf = [0u8; MAX_WIRE];
    let n = encode(&msg, &mut buf).unwrap();
    let mut dec = Decoder::new();
    let got: Vec<_> = buf[..n].iter().filter_map(|&b| dec.push(b)).collect();
    assert_eq!(got, vec![Ok(msg)]);
}
