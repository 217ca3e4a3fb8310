//! Payload bytes and their Zenoh encodings. Every payload is the shared-memory struct's own
//! bytes, little-endian, the layout of ipc-types/README.md; the encoding names the struct
//! and the protocol version (`application/octet-stream;armd.State.v5`) so a receiver can
//! tell a payload it cannot read before reading it.

use armd_ipc_types::{Command, Diagnostics, Event, Reply, State, TrajectoryPoint};
use bytemuck::Pod;
use zenoh::bytes::Encoding;

// The bytes are the host's layout: every machine armd runs on is little-endian (x86-64,
// aarch64). A big-endian host would have to swap every field, which nothing here does.
#[cfg(target_endian = "big")]
compile_error!("armd-remote sends the payloads' native bytes, which are little-endian only");

/// A struct sent over Zenoh as its bytes.
pub trait Payload: Pod {
    /// Its name in the encoding's schema.
    const NAME: &'static str;
}

impl Payload for State {
    const NAME: &'static str = "State";
}
impl Payload for Event {
    const NAME: &'static str = "Event";
}
impl Payload for Diagnostics {
    const NAME: &'static str = "Diagnostics";
}
impl Payload for Command {
    const NAME: &'static str = "Command";
}
impl Payload for Reply {
    const NAME: &'static str = "Reply";
}
impl Payload for TrajectoryPoint {
    const NAME: &'static str = "TrajectoryPoint";
}

/// The schema part of `T`'s encoding, e.g. `armd.State.v5`.
pub fn schema<T: Payload>() -> String {
    format!("armd.{}.v{}", T::NAME, armd_ipc_types::PROTOCOL_VERSION)
}

/// `application/octet-stream` with [`schema`].
pub fn encoding<T: Payload>() -> Encoding {
    Encoding::APPLICATION_OCTET_STREAM.with_schema(schema::<T>())
}

/// `value`'s bytes.
pub fn encode<T: Payload>(value: &T) -> Vec<u8> {
    bytemuck::bytes_of(value).to_vec()
}

/// A payload that is not the expected struct.
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    /// A payload of the wrong size.
    #[error("a {name} is {want} bytes, this payload {got} (another protocol version?)")]
    Size {
        /// The struct expected.
        name: &'static str,
        /// Its size, bytes.
        want: usize,
        /// The payload's size, bytes.
        got: usize,
    },
    /// A sample of another encoding.
    #[error("expected encoding `{want}`, got `{got}`")]
    Encoding {
        /// The encoding of the struct expected.
        want: String,
        /// The sample's.
        got: String,
    },
}

/// Reads `T` from `bytes` (any alignment), checking the size.
pub fn decode<T: Payload>(bytes: &[u8]) -> Result<T, WireError> {
    bytemuck::try_pod_read_unaligned(bytes).map_err(|_| WireError::Size {
        name: T::NAME,
        want: std::mem::size_of::<T>(),
        got: bytes.len(),
    })
}

/// Reads `T` from a sample's payload, checking its encoding first.
pub fn decode_sample<T: Payload>(got: &Encoding, bytes: &[u8]) -> Result<T, WireError> {
    let want = encoding::<T>();
    if *got != want {
        return Err(WireError::Encoding {
            want: want.to_string(),
            got: got.to_string(),
        });
    }
    decode(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_payload_is_its_struct_bytes_and_a_wrong_size_or_encoding_is_named() {
        let s = State {
            seq: 7,
            q: [1.0, -2.0, 0.5],
            ..Default::default()
        };
        let b = encode(&s);
        assert_eq!(b.len(), 288);
        // seq at offset 0, q at 16 (ipc-types/README.md), little-endian.
        assert_eq!(&b[0..8], &7u64.to_le_bytes());
        assert_eq!(&b[16..24], &1.0f64.to_le_bytes());
        assert_eq!(decode::<State>(&b).unwrap(), s);
        let e = decode::<State>(&b[1..]).unwrap_err().to_string();
        assert!(e.contains("288 bytes, this payload 287"), "{e}");
        let e = decode_sample::<State>(&encoding::<Event>(), &b)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("armd.State.v") && e.contains("armd.Event.v"),
            "{e}"
        );
        assert_eq!(
            encoding::<State>().to_string(),
            format!(
                "application/octet-stream;armd.State.v{}",
                armd_ipc_types::PROTOCOL_VERSION
            )
        );
    }
}
