//! What one state sample looks like in an MCAP file, in each message encoding the logger
//! writes, and how a reader turns a message back into a [`State`]. The logger's writer,
//! `arm-logger inspect` and `armctl plot` all go through here, so the encodings have one
//! definition.
//!
//! - `json` (schema encoding `jsonschema`): readable anywhere, about 700 bytes a sample.
//! - `cdr` (schema encoding `ros2msg`): the ROS 2 wire encoding of the message
//!   `armd_msgs/msg/State`, 280 bytes a sample. Foxglove decodes both natively, with the
//!   same field names, so a plot path such as `/arm/state.q[1]` works on either.

pub mod cdr;
pub mod fields;
pub mod json;

use armd_ipc_types::State;

/// The channel every sample is written to.
pub const TOPIC: &str = "/arm/state";

/// The message encodings the logger can write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    Json,
    Cdr,
}

impl Encoding {
    /// MCAP's name of the message encoding.
    pub fn message_encoding(self) -> &'static str {
        match self {
            Encoding::Json => json::MESSAGE_ENCODING,
            Encoding::Cdr => cdr::MESSAGE_ENCODING,
        }
    }

    pub fn schema_name(self) -> &'static str {
        match self {
            Encoding::Json => json::SCHEMA_NAME,
            Encoding::Cdr => cdr::SCHEMA_NAME,
        }
    }

    pub fn schema_encoding(self) -> &'static str {
        match self {
            Encoding::Json => json::SCHEMA_ENCODING,
            Encoding::Cdr => cdr::SCHEMA_ENCODING,
        }
    }

    pub fn schema(self) -> Vec<u8> {
        match self {
            Encoding::Json => serde_json::to_vec(&json::schema()).expect("a JSON value"),
            Encoding::Cdr => cdr::schema().into_bytes(),
        }
    }

    /// The encoding of an MCAP channel's `message_encoding`, if the logger knows it.
    pub fn from_message_encoding(name: &str) -> Option<Self> {
        [Encoding::Json, Encoding::Cdr]
            .into_iter()
            .find(|e| e.message_encoding() == name)
    }

    /// Appends one sample's message to `out` (cleared first). `t` is the time since the
    /// segment's first sample, s.
    pub fn encode(self, out: &mut Vec<u8>, t: f64, s: &State) {
        out.clear();
        match self {
            Encoding::Json => json::encode(out, t, s),
            Encoding::Cdr => cdr::encode(out, t, s),
        }
    }

    /// One message back as `(t, state)`; `None` for data that is not such a message.
    /// Fields a sample does not carry (`protocol_version`, the trajectory counters other
    /// than `traj_buffered`, …) are left at their defaults.
    pub fn decode(self, data: &[u8]) -> Option<(f64, State)> {
        match self {
            Encoding::Json => json::decode(data),
            Encoding::Cdr => cdr::decode(data),
        }
    }
}
