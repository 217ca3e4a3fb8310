//! Prints the test vectors of `docs/serial-protocol.md` (payload, CRC, wire bytes).

use armd_serial_proto::{encode, Hello, Info, Message, Sensor, Torque, MAX_WIRE};

fn hex(b: &[u8]) -> String {
    b.iter()
        .map(|x| format!("{x:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn main() {
    let msgs = [
        Message::Hello(Hello {
            protocol_version: 1,
            nonce: 0x1234_5678,
        }),
        Message::Info(Info {
            protocol_version: 1,
            nonce: 0x1234_5678,
            device_id: 42,
            firmware_version: 0x0103,
            counts_per_rev: [1_048_576; 3],
            rate_hz: 1000,
            watchdog_ms: 50,
        }),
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
        }),
    ];
    for m in msgs {
        let mut buf = [0u8; MAX_WIRE];
        let n = encode(&m, &mut buf).unwrap();
        println!("{m:?}\n  wire ({n}): {}", hex(&buf[..n]));
    }
}
