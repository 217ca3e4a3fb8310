//! Property tests of the codec: round trips, agreement with an independent COBS, and
//! garbage that never yields a frame that was not sent, never panics.

use armd_serial_proto::cobs;
use armd_serial_proto::{encode, Decoder, Hello, Info, Message, Sensor, Torque, MAX_WIRE};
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

    #[test]
    fn cobs_agrees_with_the_cobs_crate(data in proptest::collection::vec(any::<u8>(), 0..800)) {
        let mut ours = vec![0u8; cobs::max_encoded_len(data.len())];
        let n = cobs::encode(&data, &mut ours).unwrap();
        prop_assert_eq!(&ours[..n], &::cobs::encode_vec(&data)[..]);
        let m = cobs::decode_in_place(&mut ours[..n]).unwrap();
        prop_assert_eq!(&ours[..m], &data[..]);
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
