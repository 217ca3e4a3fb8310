//! The MCAP file: one channel `/arm/state`, message encoding `json`, schema encoding
//! `jsonschema`, one message per state sample with log time = publish time = `State.t_ns`
//! (the daemon's CLOCK_MONOTONIC deadline). Foxglove plots e.g. `/arm/state.q[1]` or
//! `/arm/state.tip.x`.
//!
//! Uncompressed chunks are built in memory (the writer never seeks) and each is written
//! whole when it is closed, at least every `--mcap-chunk-ms`. A killed logger's file then
//! ends after its last complete chunk (or inside the one being written): it has no summary
//! section, but a linear reader (`mcap::MessageStream`, `mcap::io::MessageReader`,
//! `arm-logger inspect`, Foxglove) reads every message of the complete chunks.

use armd_ipc_types::{ControllerCode, Mode, State};
use mcap::records::{MessageHeader, Metadata};
use mcap::write::NoSeek;
use mcap::{WriteOptions, Writer};
use serde::Serialize;
use std::cell::Cell;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::rc::Rc;

pub const TOPIC: &str = "/arm/state";
pub const SCHEMA_NAME: &str = "armd.State";
pub const MESSAGE_ENCODING: &str = "json";
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// Bytes a message adds to a chunk besides its data: the message record (opcode, length,
/// channel id, sequence, two times) and its message-index entry.
const MESSAGE_OVERHEAD: u64 = 1 + 8 + 2 + 4 + 8 + 8 + 16;

/// One state sample as JSON. Arrays are joints 1..3 (Foxglove indexes from 0:
/// `q[0]` is joint 1); non-finite numbers are `null`.
#[derive(Serialize)]
pub struct StateMsg {
    pub seq: u64,
    pub t_ns: u64,
    /// Seconds since the segment's first sample (the CSV's `t`).
    pub t: f64,
    pub mode: u32,
    pub mode_name: &'static str,
    pub controller: u32,
    pub controller_name: &'static str,
    pub q: [f64; 3],
    pub qd: [f64; 3],
    pub q_des: [f64; 3],
    pub qd_des: [f64; 3],
    pub qdd_des: [f64; 3],
    pub tau: [f64; 3],
    pub tip: Xyz,
    pub tip_des: Xyz,
    pub wake_latency_us: f64,
    pub cycle_us: f64,
    pub cycle_cpu_us: f64,
    pub traj_buffered: u32,
    pub overruns: u64,
    pub setpoints_rejected: u64,
    pub faults: u32,
    pub flags: u32,
}

#[derive(Serialize)]
pub struct Xyz {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Xyz {
    fn from(v: [f64; 3]) -> Self {
        Self {
            x: v[0],
            y: v[1],
            z: v[2],
        }
    }
}

impl StateMsg {
    pub fn new(t: f64, s: &State) -> Self {
        Self {
            seq: s.seq,
            t_ns: s.t_ns,
            t,
            mode: s.mode,
            mode_name: Mode::from_code(s.mode).map_or("unknown", |m| m.text()),
            controller: s.controller,
            controller_name: ControllerCode::from_code(s.controller)
                .map_or("unknown", |c| c.text()),
            q: s.q,
            qd: s.qd,
            q_des: s.q_des,
            qd_des: s.qd_des,
            qdd_des: s.qdd_des,
            tau: s.tau,
            tip: Xyz::from(s.tip_in),
            tip_des: Xyz::from(s.tip_des_in),
            wake_latency_us: s.wake_latency_ns as f64 / 1000.0,
            cycle_us: s.cycle_ns as f64 / 1000.0,
            cycle_cpu_us: f64::from(s.cycle_cpu_ns) / 1000.0,
            traj_buffered: s.traj_buffered,
            overruns: s.overruns,
            setpoints_rejected: s.setpoints_rejected,
            faults: s.faults,
            flags: s.flags,
        }
    }
}

/// The JSON schema of [`StateMsg`].
pub fn schema() -> serde_json::Value {
    use serde_json::json;
    let int = |d: &str| json!({ "type": "integer", "description": d });
    let num = |d: &str| json!({ "type": "number", "description": d });
    let joints = |d: &str| {
        json!({
            "type": "array",
            "items": { "type": "number" },
            "minItems": 3,
            "maxItems": 3,
            "description": format!("{d}, joints 1, 2, 3"),
        })
    };
    let xyz = |d: &str| {
        json!({
            "type": "object",
            "description": d,
            "properties": {
                "x": { "type": "number" },
                "y": { "type": "number" },
                "z": { "type": "number" },
            },
            "required": ["x", "y", "z"],
        })
    };
    let properties = json!({
        "seq": int("cycle counter: +1 per cycle, from 0 at the daemon's start"),
        "t_ns": int("the cycle's deadline, ns, CLOCK_MONOTONIC (also the log time)"),
        "t": num("seconds since the segment's first sample"),
        "mode": int("mode code: 0 disabled, 1 hold, 2 tracking, 3 moving, 4 faulted, 5 e-stopped"),
        "mode_name": { "type": "string", "description": "mode name" },
        "controller": int("controller code: 0 off, 1 pd, 2 pid, 3 pid-ff, 4 model-ff, 5 ctc"),
        "controller_name": { "type": "string", "description": "controller name" },
        "q": joints("measured joint angles, rad"),
        "qd": joints("estimated joint speeds, rad/s"),
        "q_des": joints("desired joint angles, rad"),
        "qd_des": joints("desired joint speeds, rad/s"),
        "qdd_des": joints("desired joint accelerations, rad/s²"),
        "tau": joints("commanded torques after saturation, N·m"),
        "tip": xyz("tip position FK(q), inches"),
        "tip_des": xyz("desired tip position FK(q_des), inches"),
        "wake_latency_us": num("how late the cycle woke after its deadline, µs"),
        "cycle_us": num("wall-clock time of the previous cycle (preemption included), µs"),
        "cycle_cpu_us": num("CPU time of the control thread in the previous cycle, µs"),
        "traj_buffered": int("trajectory points waiting in the daemon's buffer"),
        "overruns": int("deadlines missed since the daemon started"),
        "setpoints_rejected": int("setpoints rejected since the daemon started"),
        "faults": int("latched fault bits"),
        "flags": int("flag bits of this cycle"),
    });
    let required: Vec<&String> = properties.as_object().unwrap().keys().collect();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCHEMA_NAME,
        "description": "armd's state, one sample per control cycle",
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

/// Counts the bytes that reach the file.
struct Counted {
    file: File,
    bytes: Rc<Cell<u64>>,
}

impl Write for Counted {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(buf)?;
        self.bytes.set(self.bytes.get() + n as u64);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

type Sink = NoSeek<BufWriter<Counted>>;

/// Descriptive key/values stored in the file's metadata record `arm-logger`.
pub type Info = BTreeMap<String, String>;

pub struct McapWriter {
    writer: Writer<Sink>,
    channel: u16,
    bytes: Rc<Cell<u64>>,
    /// Estimated bytes of the open chunk.
    pending: u64,
    json: Vec<u8>,
}

impl McapWriter {
    /// Creates `path` (never overwriting a file) with the schema, the channel and a
    /// metadata record holding `info`, and writes them out.
    pub fn create(path: &Path, info: &Info) -> anyhow::Result<Self> {
        let file = File::options().write(true).create_new(true).open(path)?;
        let bytes = Rc::new(Cell::new(0));
        let sink = NoSeek::new(BufWriter::with_capacity(
            1 << 20,
            Counted {
                file,
                bytes: bytes.clone(),
            },
        ));
        let options = WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("arm-logger/", env!("CARGO_PKG_VERSION")))
            .disable_seeking(true)
            // Closed by time (`flush`), and by size as a backstop.
            .chunk_size(Some(4 << 20));
        let mut writer = Writer::with_options(sink, options)?;
        let schema = serde_json::to_vec(&schema())?;
        let schema_id = writer.add_schema(SCHEMA_NAME, SCHEMA_ENCODING, &schema)?;
        let channel = writer.add_channel(schema_id, TOPIC, MESSAGE_ENCODING, &BTreeMap::new())?;
        writer.write_metadata(&Metadata {
            name: "arm-logger".to_string(),
            metadata: info.clone(),
        })?;
        writer.flush()?;
        Ok(Self {
            writer,
            channel,
            bytes,
            pending: 0,
            json: Vec::with_capacity(1024),
        })
    }

    /// Adds one sample to the open chunk.
    pub fn write(&mut self, t: f64, s: &State) -> anyhow::Result<()> {
        self.json.clear();
        serde_json::to_writer(&mut self.json, &StateMsg::new(t, s))?;
        let header = MessageHeader {
            channel_id: self.channel,
            // MCAP's sequence is 32 bits; `seq` in the message is the full counter.
            sequence: s.seq as u32,
            log_time: s.t_ns,
            publish_time: s.t_ns,
        };
        self.writer.write_to_known_channel(&header, &self.json)?;
        self.pending += self.json.len() as u64 + MESSAGE_OVERHEAD;
        Ok(())
    }

    /// Closes the open chunk and writes it to the file.
    pub fn flush(&mut self) -> anyhow::Result<()> {
        self.writer.flush()?;
        self.pending = 0;
        Ok(())
    }

    /// Bytes of the file so far, estimating the open chunk.
    pub fn bytes(&self) -> u64 {
        self.bytes.get() + self.pending
    }

    /// Writes the summary and footer, and closes the file.
    pub fn finish(mut self) -> anyhow::Result<()> {
        self.writer.finish()?;
        let buffered = self.writer.into_inner().into_inner();
        let counted = buffered.into_inner().map_err(|e| e.into_error())?;
        counted.file.sync_data()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mcap::MessageStream;

    fn scratch(test: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("arm-logger-{test}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn sample(seq: u64) -> State {
        State {
            seq,
            t_ns: 5_000_000_000 + seq * 1_000_000,
            q: [0.1 * seq as f64, std::f64::consts::PI, 1.5],
            tau: [1.0, -2.0, f64::NAN],
            tip_in: [13.5, 0.0, 8.0],
            mode: 1,
            controller: 2,
            protocol_version: 1,
            ..State::default()
        }
    }

    /// Reads messages linearly until the end or the first error.
    fn read_back(bytes: &[u8]) -> (Vec<mcap::Message<'static>>, Option<String>) {
        let mut out = Vec::new();
        let stream = match MessageStream::new(bytes) {
            Ok(s) => s,
            Err(e) => return (out, Some(e.to_string())),
        };
        for m in stream {
            match m {
                Ok(m) => out.push(m),
                Err(e) => return (out, Some(e.to_string())),
            }
        }
        (out, None)
    }

    #[test]
    fn a_finished_file_reads_back_with_its_channel_schema_and_summary() {
        let dir = scratch("mcap-finished");
        let path = dir.join("a.mcap");
        let mut info = Info::new();
        info.insert("prefix".into(), "arm/".into());
        let mut w = McapWriter::create(&path, &info).unwrap();
        for seq in 10..110 {
            w.write(0.001 * (seq - 10) as f64, &sample(seq)).unwrap();
            if seq % 7 == 6 {
                w.flush().unwrap();
            }
        }
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let (messages, err) = read_back(&bytes);
        assert_eq!(err, None);
        assert_eq!(messages.len(), 100);
        let m = &messages[0];
        assert_eq!(m.channel.topic, TOPIC);
        assert_eq!(m.channel.message_encoding, MESSAGE_ENCODING);
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.name, SCHEMA_NAME);
        assert_eq!(schema.encoding, SCHEMA_ENCODING);
        let schema: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        for (i, m) in messages.iter().enumerate() {
            let seq = 10 + i as u64;
            assert_eq!(m.log_time, sample(seq).t_ns);
            assert_eq!(m.publish_time, m.log_time);
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(v["seq"], seq);
            // (serde_json's parser may be one ulp off; the text is the shortest exact one.)
            assert!((v["q"][0].as_f64().unwrap() - 0.1 * seq as f64).abs() < 1e-12);
            assert_eq!(v["tip"]["x"], 13.5);
            assert_eq!(v["tau"][2], serde_json::Value::Null, "NaN is null");
            assert_eq!(v["mode_name"], "hold");
            assert_eq!(v["controller_name"], "pid");
            // Every field is described by the schema, and every described field is there.
            let props = schema["properties"].as_object().unwrap();
            let fields = v.as_object().unwrap();
            assert_eq!(
                props.keys().collect::<Vec<_>>(),
                fields.keys().collect::<Vec<_>>()
            );
        }
        // The summary is there: an indexed reader sees the statistics and the metadata.
        let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
        assert_eq!(summary.stats.unwrap().message_count, 100);
        assert_eq!(summary.metadata_indexes.len(), 1);
        let meta = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
        assert_eq!(meta.metadata["prefix"], "arm/");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// What a SIGKILL leaves: the file as it is on disk while the writer is still open.
    #[test]
    fn a_killed_writers_file_yields_every_flushed_message_at_any_truncation() {
        let dir = scratch("mcap-killed");
        let path = dir.join("a.mcap");
        let mut w = McapWriter::create(&path, &Info::new()).unwrap();
        let mut flushed_after = Vec::new(); // (file length, messages flushed)
        for seq in 0..60u64 {
            w.write(0.0, &sample(seq)).unwrap();
            if seq % 10 == 9 {
                w.flush().unwrap();
                flushed_after.push((std::fs::metadata(&path).unwrap().len(), seq + 1));
            }
        }
        // Five messages in the open chunk, never flushed.
        for seq in 60..65 {
            w.write(0.0, &sample(seq)).unwrap();
        }
        let on_disk = std::fs::read(&path).unwrap();
        assert_eq!(on_disk.len() as u64, flushed_after.last().unwrap().0);
        let (messages, err) = read_back(&on_disk);
        assert_eq!(messages.len(), 60, "every flushed message");
        assert!(
            err.is_some(),
            "no footer: the reader says the file is truncated"
        );
        for (i, m) in messages.iter().enumerate() {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(v["seq"], i as u64);
        }
        // A kill in the middle of a write: any prefix of the file still reads, yielding
        // the messages of the chunks complete in it, and never panics.
        let mut cuts: Vec<usize> = (0..on_disk.len()).step_by(97).collect();
        for (l, _) in &flushed_after {
            let l = *l as usize;
            cuts.extend(l.saturating_sub(40)..(l + 40).min(on_disk.len()));
        }
        for len in cuts {
            let (messages, _) = read_back(&on_disk[..len]);
            let complete = flushed_after
                .iter()
                .take_while(|(l, _)| *l <= len as u64)
                .last()
                .map_or(0, |(_, n)| *n);
            assert!(
                messages.len() as u64 >= complete,
                "prefix {len}: {} < {complete}",
                messages.len()
            );
            assert!(messages.len() as u64 <= complete + 10);
        }
        w.finish().unwrap();
        let (messages, err) = read_back(&std::fs::read(&path).unwrap());
        assert_eq!((messages.len(), err), (65, None));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_size_estimate_follows_the_file() {
        let dir = scratch("mcap-size");
        let path = dir.join("a.mcap");
        let mut w = McapWriter::create(&path, &Info::new()).unwrap();
        for seq in 0..1000 {
            w.write(0.0, &sample(seq)).unwrap();
        }
        let estimate = w.bytes();
        w.flush().unwrap();
        let actual = std::fs::metadata(&path).unwrap().len();
        let ratio = estimate as f64 / actual as f64;
        assert!((0.95..1.05).contains(&ratio), "{estimate} vs {actual}");
        assert_eq!(w.bytes(), actual);
        w.finish().unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
