//! Prints the test vectors of `docs/serial-protocol.md` §8 (payload, CRC, wire bytes) as
//! the codec produces them: `cargo run -p armd-serial-proto --example vectors`.
//! `serial-proto/tests/vectors.rs` checks the document's table against the codec, and
//! `serial-proto/tests/vectors.py` computes the same bytes without it.

use armd_serial_proto::{encode, version, Hello, Info, Message, Sensor, Torque, MAX_WIRE};

fn hex(b: &[u8]) -> String {
    b.iter()
        .map(|x| format!("{x:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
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

fn main() {
    let msgs = [
        Message::Hello(Hello {
            protocol_version: version(1, 1),
            nonce: 0x1234_5678,
        }),
        info(version(1, 1)),
        info(version(1, 0)),
        Message::Torque(Torque {
            seq: 0,
            tau: [0, 0, 0],
            flags: 0,
        }),
        Message::Torque(Torque {
            seq: 7,
            tau: [1000, -2500, 0],
            flags: 1,
        }),
        Message::Sensor(Sensor {
            seq: 7,
            ack: 7,
            counts: [0, 524_288, -1],
            status: 0x08,
            rx_errors: 3,
            t_us: 1_000_000,
        }),
        Message::Sensor(Sensor {
            seq: 8,
            ack: 8,
            counts: [1, 524_287, -1],
            status: 0x08,
            rx_errors: 3,
            t_us: u32::MAX,
        }),
    ];
    for m in msgs {
        let mut wire = [0u8; MAX_WIRE];
        let n = encode(&m, &mut wire).unwrap();
        let mut raw = wire;
        let k = cobs::decode_in_place(&mut raw[..n - 1]).unwrap();
        let (payload, crc) = raw[..k].split_at(k - 4);
        println!(
            "{m:?}\n| `{}` | `{}` | `{}` |",
            hex(payload),
            hex(crc),
            hex(&wire[..n])
        );
    }
}
