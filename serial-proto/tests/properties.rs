//! Property tests of the codec: round trips, the frame layout around the `cobs` crate, and
//! garbage that never yields a frame that was not sent, never panics.

use armd_serial_proto::{
    encode, encode_payload, Decoder, FrameError, Hello, Info, Message, Sensor, Torque, MAX_RECEIVE,
    MAX_WIRE,
};
use proptest::prelude::*;

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        (any::<u16>(), any::<u32>()).prop_map(|(v, n)| Message::Hello(Hello {
            protocol_version: v,
            nonce: n
        })),
        (
            any::<u32>(),
            any::<u32>(),
            any::<u16>(),
            any::<[u32; 3]>(),
            any::<u16>(),
            any::<u16>()
        )
            .prop_map(|(n, id, fw, cpr, rate, wd)| Message::Info(Info {
                protocol_version: armd_serial_proto::PROTOCOL_VERSION,
                nonce: n,
                device_id: id,
                firmware_version: fw,
                counts_per_rev: cpr,
                rate_hz: rate,
                watchdog_ms: wd
            })),
        (any::<u16>(), any::<[i16; 3]>(), any::<u8>())
            .prop_map(|(seq, tau, flags)| Message::Torque(Torque { seq, tau, flags })),
        (
            any::<u16>(),
            any::<u16>(),
            any::<[i32; 3]>(),
            any::<u8>(),
            any::<u16>(),
            any::<u32>()
        )
            .prop_map(
                |(seq, ack, counts, status, rx_errors, t_us)| Message::Sensor(Sensor {
                    seq,
                    ack,
                    counts,
                    status,
                    rx_errors,
                    t_us
                })
            ),
    ]
}

fn wire(m: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_WIRE];
    let n = encode(m, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// `payload ‖ CRC-32(payload) as u32 LE`: what a frame stuffs.
fn raw(payload: &[u8]) -> Vec<u8> {
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(payload);
    [payload, &crc.to_le_bytes()[..]].concat()
}

/// A frame whose raw bytes end in 0x00 (the CRC's top byte) ends in a one-byte COBS block,
/// whose code byte is the last one written: every buffer too short for it is refused too.
#[test]
fn a_frame_ending_in_a_zero_block_needs_its_whole_buffer() {
    let payload = (0u32..)
        .map(|i| [&[0x7F][..], &i.to_le_bytes()[..]].concat())
        .find(|p| raw(p)[p.len() + 3] == 0)
        .unwrap();
    let mut w = [0u8; MAX_RECEIVE + 1];
    let n = encode_payload(&payload, &mut w).unwrap();
    assert_eq!(&w[n - 2..n], [0x01, 0x00]);
    let k = cobs::decode_in_place(&mut w[..n - 1]).unwrap();
    assert_eq!(&w[..k], &raw(&payload)[..]);
    for short in 0..n {
        assert_eq!(
            encode_payload(&payload, &mut vec![0u8; short]),
            None,
            "{short}"
        );
    }
}

/// Bytes that are not COBS (a block running past the delimiter) are a framing error, and
/// the decoder takes the next frame.
#[test]
fn invalid_cobs_is_a_framing_error() {
    let m = Message::Hello(Hello {
        protocol_version: 0x0101,
        nonce: 7,
    });
    let mut dec = Decoder::new();
    let mut got: Vec<_> = [0x05, 0x11, 0x22, 0x00]
        .iter()
        .filter_map(|&b| dec.push(b))
        .collect();
    got.extend(wire(&m).iter().filter_map(|&b| dec.push(b)));
    assert_eq!(got, vec![Err(FrameError::Cobs), Ok(m)]);
    assert_eq!(dec.counters().framing_errors, 1);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn frames_round_trip(msgs in proptest::collection::vec(message(), 1..20)) {
        let mut dec = Decoder::new();
        let mut got = Vec::new();
        for m in &msgs {
            dec.feed(&wire(m), |f| got.push(f));
        }
        prop_assert_eq!(got, msgs);
        prop_assert_eq!(dec.counters().rejected(), 0);
    }

    /// Any payload a receiver takes frames as COBS(payload ‖ CRC LE) ‖ 0x00, one COBS byte
    /// of overhead, no other 0x00; and every buffer shorter than the frame is refused.
    #[test]
    fn a_payload_frames_as_stuffed_payload_and_crc(
        payload in proptest::collection::vec(any::<u8>(), 1..=MAX_RECEIVE - 5)
    ) {
        let mut w = [0u8; MAX_RECEIVE + 1];
        let n = encode_payload(&payload, &mut w).unwrap();
        prop_assert_eq!(n, payload.len() + 4 + 2);
        prop_assert_eq!(w[..n].iter().position(|&b| b == 0), Some(n - 1));
        let k = cobs::decode_in_place(&mut w[..n - 1]).unwrap();
        prop_assert_eq!(&w[..k], &raw(&payload)[..]);
        for short in 0..n {
            prop_assert_eq!(encode_payload(&payload, &mut vec![0u8; short]), None);
        }
    }

    /// Valid frames with random garbage between them: every frame that comes out is one
    /// that was sent (in order), and every frame sent intact after a delimiter comes out.
    #[test]
    fn garbage_never_yields_a_frame_that_was_not_sent(
        parts in proptest::collection::vec(
            (message(), proptest::collection::vec(any::<u8>(), 0..80)), 1..30)
    ) {
        let mut stream = Vec::new();
        for (m, garbage) in &parts {
            stream.extend_from_slice(garbage);
            // A delimiter before each frame, so that garbage cannot swallow its start.
            stream.push(0);
            stream.extend_from_slice(&wire(m));
        }
        let mut dec = Decoder::new();
        let mut got = Vec::new();
        dec.feed(&stream, |f| got.push(f));
        let sent: Vec<Message> = parts.iter().map(|(m, _)| *m).collect();
        // Garbage yields a frame only if it contains a valid CRC by chance (2^-32).
        prop_assert_eq!(got, sent);
    }

    /// Garbage glued to the front of a frame (no delimiter between) costs that frame only:
    /// what comes out is a subsequence of what was sent, and every frame that starts right
    /// after a delimiter arrives.
    #[test]
    fn the_decoder_resynchronises_at_the_next_delimiter(
        parts in proptest::collection::vec(
            (message(), proptest::collection::vec(any::<u8>(), 0..80)), 1..30)
    ) {
        let mut stream = Vec::new();
        let mut must_arrive = 0;
        for (m, garbage) in &parts {
            stream.extend_from_slice(garbage);
            if stream.last().is_none_or(|&b| b == 0) {
                must_arrive += 1;
            }
            stream.extend_from_slice(&wire(m));
        }
        let mut dec = Decoder::new();
        let mut got = Vec::new();
        dec.feed(&stream, |f| got.push(f));
        let sent: Vec<Message> = parts.iter().map(|(m, _)| *m).collect();
        let mut it = sent.iter();
        for g in &got {
            prop_assert!(it.any(|m| m == g), "{:?} was not sent (or out of order)", g);
        }
        prop_assert!(got.len() >= must_arrive, "{} of {} arrived", got.len(), must_arrive);
    }

    /// Flipping any one byte of a frame never lets a different frame through.
    #[test]
    fn a_corrupted_frame_is_never_accepted(m in message(), at in any::<prop::sample::Index>(),
                                           x in 1u8..=255) {
        let mut w = wire(&m);
        let i = at.index(w.len());
        w[i] ^= x;
        let mut dec = Decoder::new();
        let mut got = Vec::new();
        dec.feed(&w, |f| got.push(f));
        dec.feed(&[0], |f| got.push(f));
        prop_assert!(got.is_empty(), "corrupted frame accepted: {:?}", got);
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
        let mut dec = Decoder::new();
        let mut n = 0u32;
        for &b in &bytes {
            if let Some(Ok(_)) = dec.push(b) {
                n += 1;
            }
        }
        prop_assert_eq!(n, dec.counters().frames);
    }
}
