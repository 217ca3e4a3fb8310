//! A newer device is recognised by its Hello or Info, whatever it appended, and named by
//! its version: every receiver takes frames of up to `MAX_RECEIVE` bytes before the
//! delimiter (docs/serial-protocol.md §2, §3), which is more than this version's longest.

use armd_serial_proto::msg::kind;
use armd_serial_proto::{
    encode_payload, version, Decoder, FrameError, Message, MAX_ENCODED, MAX_RECEIVE, MAX_WIRE,
    PROTOCOL_VERSION,
};

/// An Info of `v` with `len` payload bytes: this version's 29 and then appended fields.
fn info_payload(v: u16, len: usize) -> Vec<u8> {
    let mut p = vec![0x5Au8; len];
    p[0] = kind::INFO;
    p[1..3].copy_from_slice(&v.to_le_bytes());
    p[3..7].copy_from_slice(&0x1234_5678u32.to_le_bytes());
    p
}

fn decode(payload: &[u8]) -> Vec<Result<Message, FrameError>> {
    let mut wire = [0u8; MAX_RECEIVE + 2];
    let n = encode_payload(payload, &mut wire).expect("fits");
    let mut dec = Decoder::new();
    wire[..n].iter().filter_map(|&b| dec.push(b)).collect()
}

#[test]
fn the_longest_info_of_a_newer_version_is_decoded_for_its_version() {
    // 59 payload bytes: 63 with the CRC, 64 stuffed, the most a receiver takes.
    for v in [version(1, 2), version(2, 0)] {
        assert_eq!(
            decode(&info_payload(v, 59)),
            vec![Ok(Message::Foreign {
                kind: kind::INFO,
                protocol_version: v,
                nonce: 0x1234_5678,
            })]
        );
    }
}

#[test]
fn a_frame_longer_than_the_receive_limit_is_a_framing_error() {
    // One byte more cannot be encoded by the codec, and a receiver drops it.
    let p = info_payload(version(2, 0), 60);
    let mut buf = [0u8; 128];
    assert_eq!(encode_payload(&p, &mut buf), None);
    let mut dec = Decoder::new();
    let mut got = Vec::new();
    for _ in 0..=MAX_RECEIVE {
        got.extend(dec.push(0x11));
    }
    got.extend(dec.push(0));
    assert_eq!(got, vec![Err(FrameError::Oversized)]);
    assert_eq!(dec.counters().framing_errors, 1);
}

#[test]
fn our_own_version_with_a_wrong_length_is_malformed() {
    assert_eq!(
        decode(&info_payload(PROTOCOL_VERSION, 37)),
        vec![Err(FrameError::Malformed)]
    );
}

/// The document states the receive limit and this version's longest frame in bytes.
#[test]
fn the_document_states_the_receive_limit() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/serial-protocol.md");
    let doc = std::fs::read_to_string(path).expect("docs/serial-protocol.md");
    let flat = doc.split_whitespace().collect::<Vec<_>>().join(" ");
    for fact in [
        format!("more than {MAX_RECEIVE} bytes before the delimiter"),
        format!("payload of up to {} bytes", MAX_RECEIVE - 5),
        format!("at most {MAX_ENCODED} bytes before the delimiter"),
    ] {
        assert!(
            flat.contains(&fact),
            "docs/serial-protocol.md does not say `{fact}`"
        );
    }
    assert_eq!(MAX_WIRE, MAX_ENCODED + 1);
    // The ENABLE flag and the status bits, as the tables give them.
    assert!(flat.contains("bit 0 ENABLE"));
    assert_eq!(armd_serial_proto::torque_flags::ENABLE, 1);
}
