//! The MCAP file: one channel `/arm/state`, one message per state sample in the chosen
//! encoding (`crate::format`), with log time = publish time = `State.t_ns` (the daemon's
//! CLOCK_MONOTONIC deadline). Foxglove plots e.g. `/arm/state.q[1]` or `/arm/state.tip.x`.
//!
//! Chunks are built in memory (the writer never seeks), compressed with zstd or lz4 or
//! not at all, and each is written whole when it is closed, at least every
//! `--mcap-chunk-ms`. A killed logger's file then
//! ends after its last complete chunk (or inside the one being written): it has no summary
//! section, but a linear reader (`mcap::MessageStream`, `mcap::io::MessageReader`,
//! `arm-logger inspect`, Foxglove) reads every message of the complete chunks.
//!
//! A part given up at a full disk is cut back to its last complete chunk and ended with a
//! DataEnd record and a footer without a summary (50 bytes), so that indexed readers (the
//! MCAP project's `make_reader(f).iter_messages()`) read it too. Their room is kept by a
//! reserve file of one page beside the part, written when the part is opened and deleted
//! when it is closed: at a full disk, deleting it frees the page the end needs.

use crate::format::{Encoding, TOPIC};
use armd_ipc_types::State;
use mcap::records::{MessageHeader, Metadata};
use mcap::write::NoSeek;
use mcap::{Compression, McapError, WriteOptions, Writer};
use std::cell::Cell;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::rc::Rc;

/// Bytes a message adds to a chunk besides its data: the message record (opcode, length,
/// channel id, sequence, two times) and its message-index entry.
const MESSAGE_OVERHEAD: u64 = 1 + 8 + 2 + 4 + 8 + 8 + 16;

/// Counts the bytes that reach the file.
struct Counted {
    file: File,
    bytes: Rc<Cell<u64>>,
}

impl Write for Counted {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.file.write(buf)?;
        self.bytes.set(self.bytes.get() + n as u64);
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

type Sink = NoSeek<BufWriter<Counted>>;

/// Descriptive key/values stored in the file's metadata record `arm-logger`.
pub type Info = BTreeMap<String, String>;

/// How the file's messages are written.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    pub encoding: Encoding,
    pub compression: Option<Compression>,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            encoding: Encoding::Json,
            compression: None,
        }
    }
}

/// An MCAP error as the I/O error it carries, so that the caller can tell a full disk
/// (ENOSPC) from a broken file.
fn io_error(e: McapError) -> io::Error {
    match e {
        McapError::Io(e) => e,
        e => io::Error::other(e),
    }
}

/// MCAP's magic, which opens and closes a file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// The room kept for a given-up part's end: one page, the allocation unit of tmpfs and
/// the block size of most file systems.
const RESERVE_BYTES: usize = 4096;

/// A file's end without a summary (MCAP specification, "Data End" and "Footer"): DataEnd
/// (opcode 0x0F, data section CRC 0 = not computed), Footer (opcode 0x02, summary start
/// 0 = no summary, summary offset start 0, summary CRC 0), and the closing magic.
fn end_without_summary() -> [u8; 50] {
    let mut end = [0u8; 50];
    end[0] = 0x0F;
    end[1..9].copy_from_slice(&4u64.to_le_bytes());
    end[13] = 0x02;
    end[14..22].copy_from_slice(&20u64.to_le_bytes());
    end[42..].copy_from_slice(MAGIC);
    end
}

/// One page of a part's room on the disk, held in a file of its own until the part is
/// closed ([`McapWriter`]).
struct Reserve(std::path::PathBuf);

impl Reserve {
    fn create(part: &Path) -> io::Result<Self> {
        let name = part.file_name().map_or_else(
            || ".reserve".into(),
            |n| format!(".{}.reserve", n.to_string_lossy()),
        );
        let path = part.with_file_name(name);
        let mut file = File::options()
            .write(true)
            .create(true)
            .truncate(true)
            .open(&path)?;
        let written = file
            .write_all(&[0u8; RESERVE_BYTES])
            .and_then(|_| file.sync_data());
        if let Err(e) = written {
            let _ = std::fs::remove_file(&path);
            return Err(e);
        }
        Ok(Self(path))
    }

    /// Gives the page back.
    fn release(&self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

impl Drop for Reserve {
    fn drop(&mut self) {
        self.release();
    }
}

pub struct McapWriter {
    writer: Writer<Sink>,
    reserve: Reserve,
    channel: u16,
    encoding: Encoding,
    bytes: Rc<Cell<u64>>,
    /// The file's length after the last chunk written whole: where a file given up after
    /// a failed write is cut back to.
    complete: u64,
    /// Uncompressed bytes of the open chunk; uncompressed and on-disk bytes of the chunks
    /// written (their ratio estimates the open chunk's size on disk).
    pending: u64,
    raw_written: u64,
    chunks_written: u64,
    message: Vec<u8>,
}

impl McapWriter {
    /// Creates `path` (never overwriting a file) with the schema, the channel and a
    /// metadata record holding `info`, and writes them out.
    /// A file that could not be started (a full disk) is removed: no empty part is left.
    pub fn create(path: &Path, info: &Info, options: Options) -> io::Result<Self> {
        let file = File::options().write(true).create_new(true).open(path)?;
        Self::start(file, path, info, options).inspect_err(|_| {
            let _ = std::fs::remove_file(path);
        })
    }

    fn start(file: File, path: &Path, info: &Info, options: Options) -> io::Result<Self> {
        let reserve = Reserve::create(path)?;
        let bytes = Rc::new(Cell::new(0));
        let sink = NoSeek::new(BufWriter::with_capacity(
            1 << 20,
            Counted {
                file,
                bytes: bytes.clone(),
            },
        ));
        let mcap_options = WriteOptions::new()
            .compression(options.compression)
            // On the writer thread itself: the logger's CPU cost stays one thread's.
            .compression_threads(0)
            .profile("")
            .library(concat!("arm-logger/", env!("CARGO_PKG_VERSION")))
            .disable_seeking(true)
            // Closed by time (`flush`), and by size as a backstop.
            .chunk_size(Some(4 << 20));
        let mut writer = Writer::with_options(sink, mcap_options).map_err(io_error)?;
        let enc = options.encoding;
        let schema_id = writer
            .add_schema(enc.schema_name(), enc.schema_encoding(), &enc.schema())
            .map_err(io_error)?;
        let channel = writer
            .add_channel(schema_id, TOPIC, enc.message_encoding(), &BTreeMap::new())
            .map_err(io_error)?;
        writer
            .write_metadata(&Metadata {
                name: "arm-logger".to_string(),
                metadata: info.clone(),
            })
            .map_err(io_error)?;
        writer.flush().map_err(io_error)?;
        let complete = bytes.get();
        Ok(Self {
            writer,
            reserve,
            channel,
            encoding: enc,
            bytes,
            complete,
            pending: 0,
            raw_written: 0,
            chunks_written: 0,
            message: Vec::with_capacity(1024),
        })
    }

    /// Adds one sample to the open chunk.
    pub fn write(&mut self, t: f64, s: &State) -> io::Result<()> {
        self.encoding.encode(&mut self.message, t, s);
        let header = MessageHeader {
            channel_id: self.channel,
            // MCAP's sequence is 32 bits; `seq` in the message is the full counter.
            sequence: s.seq as u32,
            log_time: s.t_ns,
            publish_time: s.t_ns,
        };
        self.writer
            .write_to_known_channel(&header, &self.message)
            .map_err(io_error)?;
        self.pending += self.message.len() as u64 + MESSAGE_OVERHEAD;
        Ok(())
    }

    /// Closes the open chunk and writes it to the file.
    pub fn flush(&mut self) -> io::Result<()> {
        let before = self.bytes.get();
        self.writer.flush().map_err(io_error)?;
        self.complete = self.bytes.get();
        if self.pending > 0 {
            self.raw_written += self.pending;
            self.chunks_written += self.complete - before;
        }
        self.pending = 0;
        Ok(())
    }

    /// Bytes of the file so far, estimating the open chunk.
    pub fn bytes(&self) -> u64 {
        let ratio = if self.raw_written == 0 {
            1.0
        } else {
            self.chunks_written as f64 / self.raw_written as f64
        };
        self.bytes.get() + (self.pending as f64 * ratio) as u64
    }

    /// Writes the summary and footer, and closes the file.
    /// On a failed write the file is cut back as [`McapWriter::abandon`] does.
    pub fn finish(mut self) -> io::Result<()> {
        if let Err(e) = self.writer.finish() {
            let _ = self.abandon();
            return Err(io_error(e));
        }
        let buffered = self.writer.into_inner().into_inner();
        let counted = buffered.into_inner().map_err(|e| e.into_error())?;
        counted.file.sync_data()
    }

    /// Gives the file up after a failed write (a full disk): forgets what is not on disk
    /// yet, cuts the file back to its last complete chunk and ends it there with a DataEnd
    /// record and a footer (into the reserve's page if the disk has no other), so that it
    /// reads in every reader, every message of it (the open chunk's are lost).
    pub fn abandon(self) -> io::Result<()> {
        use std::os::unix::fs::FileExt;
        let complete = self.complete;
        let reserve = self.reserve;
        let (counted, _unwritten) = self.writer.into_inner().into_inner().into_parts();
        let file = counted.file;
        file.set_len(complete)?;
        let end = end_without_summary();
        let ended = file.write_all_at(&end, complete).or_else(|e| {
            if !crate::disk_full::is_disk_full(&e) {
                return Err(e);
            }
            reserve.release();
            // What a failed attempt wrote in part is overwritten.
            file.set_len(complete)?;
            file.write_all_at(&end, complete)
        });
        if ended.is_err() {
            // Still a file a linear reader reads to its last complete chunk.
            let _ = file.set_len(complete);
        }
        file.sync_data()?;
        ended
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

    /// Every encoding with every compression.
    fn all_options() -> Vec<Options> {
        let mut out = Vec::new();
        for encoding in [Encoding::Json, Encoding::Cdr] {
            for compression in [None, Some(Compression::Zstd), Some(Compression::Lz4)] {
                out.push(Options {
                    encoding,
                    compression,
                });
            }
        }
        out
    }

    #[test]
    fn a_finished_file_reads_back_with_its_channel_schema_and_summary() {
        let dir = scratch("mcap-finished");
        for (n, options) in all_options().into_iter().enumerate() {
            let path = dir.join(format!("{n}.mcap"));
            let mut info = Info::new();
            info.insert("prefix".into(), "arm/".into());
            let mut w = McapWriter::create(&path, &info, options).unwrap();
            for seq in 10..110 {
                w.write(0.001 * (seq - 10) as f64, &sample(seq)).unwrap();
                if seq % 7 == 6 {
                    w.flush().unwrap();
                }
            }
            w.finish().unwrap();
            let bytes = std::fs::read(&path).unwrap();
            let (messages, err) = read_back(&bytes);
            assert_eq!(err, None, "{options:?}");
            assert_eq!(messages.len(), 100);
            let m = &messages[0];
            let enc = options.encoding;
            assert_eq!(m.channel.topic, TOPIC);
            assert_eq!(m.channel.message_encoding, enc.message_encoding());
            let schema = m.channel.schema.as_ref().unwrap();
            assert_eq!(schema.name, enc.schema_name());
            assert_eq!(schema.encoding, enc.schema_encoding());
            assert_eq!(schema.data.as_ref(), enc.schema().as_slice());
            for (i, m) in messages.iter().enumerate() {
                let seq = 10 + i as u64;
                assert_eq!(m.log_time, sample(seq).t_ns);
                assert_eq!(m.publish_time, m.log_time);
                let (t, s) = enc.decode(&m.data).expect("a sample");
                assert_eq!((s.seq, s.t_ns), (seq, m.log_time));
                assert!((t - 0.001 * i as f64).abs() < 1e-12);
                // (serde_json's parser may be one ulp off; the text is the shortest exact one.)
                assert!((s.q[0] - 0.1 * seq as f64).abs() < 1e-12);
                assert_eq!((s.tip_in[0], s.mode, s.controller), (13.5, 1, 2));
                assert!(s.tau[2].is_nan());
            }
            // The summary is there: an indexed reader sees the statistics and the metadata.
            let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
            assert_eq!(summary.stats.unwrap().message_count, 100);
            assert_eq!(summary.metadata_indexes.len(), 1);
            let meta = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
            assert_eq!(meta.metadata["prefix"], "arm/");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn json_messages_are_described_by_their_schema() {
        let mut data = Vec::new();
        Encoding::Json.encode(&mut data, 0.0, &sample(3));
        let v: serde_json::Value = serde_json::from_slice(&data).unwrap();
        assert_eq!(v["tau"][2], serde_json::Value::Null, "NaN is null");
        assert_eq!(v["mode_name"], "hold");
        assert_eq!(v["controller_name"], "pid");
        // Every field is described by the schema, and every described field is there.
        let schema: serde_json::Value = serde_json::from_slice(&Encoding::Json.schema()).unwrap();
        let props = schema["properties"].as_object().unwrap();
        assert_eq!(
            props.keys().collect::<Vec<_>>(),
            v.as_object().unwrap().keys().collect::<Vec<_>>()
        );
    }

    /// The compact encoding and compression pay: the same 2 000 samples, in bytes per
    /// sample.
    #[test]
    fn compact_and_compressed_files_are_smaller() {
        let dir = scratch("mcap-ratio");
        let size = |options: Options| {
            let path = dir.join("r.mcap");
            let _ = std::fs::remove_file(&path);
            let mut w = McapWriter::create(&path, &Info::new(), options).unwrap();
            for seq in 0..2000 {
                // Every number with all its digits, as a moving arm's are.
                let x = |k: f64| (seq as f64 * 0.001 + k).sin();
                let mut s = sample(seq);
                for (i, v) in [&mut s.q, &mut s.qd, &mut s.q_des, &mut s.qd_des]
                    .into_iter()
                    .chain([&mut s.qdd_des, &mut s.tau, &mut s.tip_in, &mut s.tip_des_in])
                    .enumerate()
                {
                    *v = [x(i as f64), x(i as f64 + 0.3), x(i as f64 + 0.6)];
                }
                w.write(seq as f64 * 0.001, &s).unwrap();
                if seq % 100 == 99 {
                    w.flush().unwrap();
                }
            }
            w.finish().unwrap();
            std::fs::metadata(&path).unwrap().len() as f64 / 2000.0
        };
        let json = size(Options::default());
        let cdr = size(Options {
            encoding: Encoding::Cdr,
            compression: None,
        });
        let cdr_zstd = size(Options {
            encoding: Encoding::Cdr,
            compression: Some(Compression::Zstd),
        });
        // 280 bytes of message plus MCAP's record and index per sample.
        assert!((320.0..340.0).contains(&cdr), "{cdr}");
        assert!(json > 1.8 * cdr, "{json} vs {cdr}");
        // (How much zstd saves on a real recording is measured in the benchmark; these
        // synthetic samples vary in every byte.)
        assert!(cdr_zstd < 0.9 * cdr, "{cdr_zstd} vs {cdr}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// What a SIGKILL leaves: the file as it is on disk while the writer is still open.
    #[test]
    fn a_killed_writers_file_yields_every_flushed_message_at_any_truncation() {
        let dir = scratch("mcap-killed");
        let path = dir.join("a.mcap");
        let mut w = McapWriter::create(&path, &Info::new(), Options::default()).unwrap();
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
        let mut w = McapWriter::create(&path, &Info::new(), Options::default()).unwrap();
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

    #[test]
    fn the_size_estimate_learns_the_compression_ratio() {
        let dir = scratch("mcap-size-zstd");
        let path = dir.join("a.mcap");
        let options = Options {
            encoding: Encoding::Json,
            compression: Some(Compression::Zstd),
        };
        let mut w = McapWriter::create(&path, &Info::new(), options).unwrap();
        for round in 0..3u64 {
            let written = std::fs::metadata(&path).unwrap().len();
            for seq in round * 1000..(round + 1) * 1000 {
                w.write(0.0, &sample(seq)).unwrap();
            }
            let estimate = w.bytes() - written;
            w.flush().unwrap();
            let actual = std::fs::metadata(&path).unwrap().len() - written;
            if round > 0 {
                let ratio = estimate as f64 / actual as f64;
                assert!((0.8..1.25).contains(&ratio), "{estimate} vs {actual}");
            }
        }
        w.finish().unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// What a full disk leaves: the file cut back to its last complete chunk, every
    /// message of it readable.
    #[test]
    fn an_abandoned_file_ends_after_its_last_complete_chunk_with_a_footer() {
        let dir = scratch("mcap-abandon");
        for options in all_options() {
            let path = dir.join("a.mcap");
            let _ = std::fs::remove_file(&path);
            let mut w = McapWriter::create(&path, &Info::new(), options).unwrap();
            let reserve = dir.join(".a.mcap.reserve");
            assert_eq!(std::fs::metadata(&reserve).unwrap().len(), 4096);
            for seq in 0..25u64 {
                w.write(0.0, &sample(seq)).unwrap();
                if seq % 10 == 9 {
                    w.flush().unwrap();
                }
            }
            let complete = std::fs::metadata(&path).unwrap().len();
            w.abandon().unwrap();
            assert!(!reserve.exists(), "the reserve goes with the part");
            let bytes = std::fs::read(&path).unwrap();
            // The complete chunks, then DataEnd, the footer and the magic: 50 bytes.
            assert_eq!(bytes.len() as u64, complete + 50);
            assert_eq!(&bytes[bytes.len() - 8..], MAGIC);
            let (messages, err) = read_back(&bytes);
            assert_eq!(err, None, "{options:?}: a whole file");
            let seqs: Vec<u64> = messages
                .iter()
                .map(|m| options.encoding.decode(&m.data).unwrap().1.seq)
                .collect();
            assert_eq!(seqs, (0..20).collect::<Vec<_>>(), "{options:?}");
            // The footer says there is no summary, which an indexed reader accepts.
            assert!(mcap::Summary::read(&bytes).unwrap().is_none());
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
