//! The byte-exact test vectors of `docs/serial-protocol.md` §8: each message encodes to
//! exactly these bytes and the bytes decode back to it, and the table in the document says
//! the same bytes (it is read and compared here, so the document cannot drift from the
//! code). The same bytes were produced independently by `serial-proto/tests/vectors.py`
//! (Python's `struct`, `zlib.crc32` and a textbook COBS).

use armd_serial_proto::{
    encode, version, Decoder, Hello, Info, Message, Sensor, Torque, Version, MAX_WIRE,
    PROTOCOL_VERSION,
};

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

fn info(protocol_version: u16) -> Message {
    Message::Info(Info {
        protocol_version,
        nonce: 0x1234_5678,
        device_id: 42,
        firmware_version: 0x0103,
        counts_per_rev: [1_048_576; 3],
        rate_hz: 1000,
        watchdog_ms: 50,
    })
}

/// Each message with its payload, CRC (as sent, little-endian) and wire bytes, in the order
/// of the document's table.
fn vectors() -> Vec<(Message, [Vec<u8>; 3])> {
    vec![
        (
            Message::Hello(Hello {
                protocol_version: version(1, 1),
                nonce: 0x1234_5678,
            }),
            [
                hex("01 01 01 78 56 34 12"),
                hex("11 76 0E 43"),
                hex("0C 01 01 01 78 56 34 12 11 76 0E 43 00"),
            ],
        ),
        (
            info(version(1, 1)),
            [
                hex("81 01 01 78 56 34 12 2A 00 00 00 03 01 00 00 10 00 00 00 10 00 00 00 10 00 E8 03 32 00"),
                hex("A8 EB 59 1E"),
                hex(
                    "09 81 01 01 78 56 34 12 2A 01 01 03 03 01 01 02 10 01 01 02 10 \
                     01 01 02 10 04 E8 03 32 05 A8 EB 59 1E 00",
                ),
            ],
        ),
        (
            // What a version 1.0 device answers (these bytes were the Info vector of 1.0).
            info(version(1, 0)),
            [
                hex("81 01 00 78 56 34 12 2A 00 00 00 03 01 00 00 10 00 00 00 10 00 00 00 10 00 E8 03 32 00"),
                hex("E9 F0 D5 70"),
                hex(
                    "03 81 01 06 78 56 34 12 2A 01 01 03 03 01 01 02 10 01 01 02 10 \
                     01 01 02 10 04 E8 03 32 05 E9 F0 D5 70 00",
                ),
            ],
        ),
        (
            Message::Torque(Torque {
                seq: 0,
                tau: [0, 0, 0],
                flags: 0,
            }),
            [
                hex("02 00 00 00 00 00 00 00 00 00"),
                hex("4B B8 7F E7"),
                hex("02 02 01 01 01 01 01 01 01 01 05 4B B8 7F E7 00"),
            ],
        ),
        (
            Message::Torque(Torque {
                seq: 7,
                tau: [1000, -2500, 0],
                flags: 1,
            }),
            [
                hex("02 07 00 E8 03 3C F6 00 00 01"),
                hex("36 63 1E 85"),
                hex("03 02 07 05 E8 03 3C F6 01 06 01 36 63 1E 85 00"),
            ],
        ),
        (
            Message::Sensor(Sensor {
                seq: 7,
                ack: 7,
                counts: [0, 524_288, -1],
                status: 0x08,
                rx_errors: 3,
                t_us: 1_000_000,
            }),
            [
                hex("82 07 00 07 00 00 00 00 00 00 00 08 00 FF FF FF FF 08 03 00 40 42 0F 00"),
                hex("58 51 8F 3C"),
                hex(
                    "03 82 07 02 07 01 01 01 01 01 01 02 08 07 FF FF FF FF 08 03 04 \
                     40 42 0F 05 58 51 8F 3C 00",
                ),
            ],
        ),
        (
            Message::Sensor(Sensor {
                seq: 8,
                ack: 8,
                counts: [1, 524_287, -1],
                status: 0x08,
                rx_errors: 3,
                t_us: u32::MAX,
            }),
            [
                hex("82 08 00 08 00 01 00 00 00 FF FF 07 00 FF FF FF FF 08 03 00 FF FF FF FF"),
                hex("F7 6C FA 64"),
                hex(
                    "03 82 08 02 08 02 01 01 01 04 FF FF 07 07 FF FF FF FF 08 03 09 \
                     FF FF FF FF F7 6C FA 64 00",
                ),
            ],
        ),
    ]
}

#[test]
fn messages_encode_to_the_documented_bytes() {
    for (msg, [payload, crc, wire]) in vectors() {
        let mut buf = [0u8; MAX_WIRE];
        let n = encode(&msg, &mut buf).unwrap();
        assert_eq!(&buf[..n], &wire[..], "{msg:?}");
        // Unstuffed, the frame is the payload and then the CRC.
        let raw = cobs::decode_in_place(&mut buf[..n - 1]).unwrap();
        assert_eq!(&buf[..raw], [&payload[..], &crc[..]].concat(), "{msg:?}");
    }
}

#[test]
fn documented_bytes_decode_to_the_messages() {
    let mut dec = Decoder::new();
    for (msg, [_, _, wire]) in vectors() {
        let got: Vec<_> = wire.iter().filter_map(|&b| dec.push(b)).collect();
        assert_eq!(got, vec![Ok(msg)]);
    }
    assert_eq!(dec.counters().frames, vectors().len() as u32);
    assert_eq!(dec.counters().rejected(), 0);
}

/// The document's §8 table, row by row: message, payload, CRC, wire.
fn doc_rows() -> Vec<[Vec<u8>; 3]> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/serial-protocol.md");
    let doc = std::fs::read_to_string(path).expect("docs/serial-protocol.md");
    let section = doc
        .split("\n## ")
        .find(|s| s.starts_with("8. Test vectors"))
        .expect("a section `## 8. Test vectors`");
    section
        .lines()
        .filter(|l| l.starts_with("| ") && l.contains('`'))
        .map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            // | message | payload | CRC-32 (LE) | wire |
            let bytes = |c: &str| hex(c.trim_matches('`'));
            [bytes(cells[2]), bytes(cells[3]), bytes(cells[4])]
        })
        .collect()
}

#[test]
fn the_documents_table_holds_exactly_these_vectors() {
    let doc = doc_rows();
    let ours: Vec<[Vec<u8>; 3]> = vectors().into_iter().map(|(_, b)| b).collect();
    assert_eq!(doc.len(), ours.len(), "rows in the document's §8 table");
    for (i, (d, o)) in doc.iter().zip(&ours).enumerate() {
        assert_eq!(d, o, "row {} of the §8 table", i + 1);
    }
}

#[test]
fn documented_frame_sizes() {
    // Wire bytes per frame (delimiter included), as in the bandwidth table of the doc.
    let sizes: Vec<usize> = vectors().iter().map(|(_, [_, _, w])| w.len()).collect();
    assert_eq!(sizes, [13, 35, 35, 16, 16, 30, 30]);
    assert_eq!(MAX_WIRE, 35);
}

#[test]
fn the_version_field_is_major_then_minor() {
    assert_eq!(PROTOCOL_VERSION, 0x0101);
    assert_eq!(Version(PROTOCOL_VERSION).to_string(), "1.1");
    // Version 1, before major and minor, sent `01 00`: 1.0.
    assert_eq!(Version(1).to_string(), "1.0");
    assert_eq!(Version(version(2, 0)).to_string(), "2.0");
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
fn a_version_1_0_sensor_frame_is_malformed() {
    // 1.0's 20-byte sensor frame (no t_us; its test vector) has a valid CRC but the wrong
    // length for 1.1. A 1.0 device never gets this far (the handshake refuses it), but the
    // decoder must not take it either.
    let old = hex("03 82 07 02 07 01 01 01 01 01 01 02 08 07 FF FF FF FF 08 03 05 CF DA 33 38 00");
    let mut dec = Decoder::new();
    let got: Vec<_> = old.iter().filter_map(|&b| dec.push(b)).collect();
    assert_eq!(got, vec![Err(armd_serial_proto::FrameError::Malformed)]);
}

#[test]
fn a_foreign_version_info_still_names_its_version() {
    // A version-2 device that grew its Info: only the common header is read.
    let msg = Message::Foreign {
        kind: 0x81,
        protocol_version: version(2, 0),
        nonce: 0x1234_5678,
    };
    let mut buf = [0u8; MAX_WIRE];
    let n = encode(&msg, &mut buf).unwrap();
    let mut dec = Decoder::new();
    let got: Vec<_> = buf[..n].iter().filter_map(|&b| dec.push(b)).collect();
    assert_eq!(got, vec![Ok(msg)]);
}
