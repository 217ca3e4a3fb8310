//! `arm-logger inspect FILE.mcap`: reads an MCAP file front to back with the `mcap`
//! crate's streaming reader, the way a reader of a killed logger's file must (no summary
//! needed), in any encoding and compression the logger writes, and prints what it found as
//! one JSON object.

use crate::cli::InspectArgs;
use crate::error::Error;
use crate::format::Encoding;
use crate::spread::{Spread, SpreadUs};
use mcap::io::MessageReader;
use serde::Serialize;
use serde_json::Value;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom, Write};

#[derive(Debug, Default, Serialize)]
pub struct Inspection {
    pub file: String,
    /// Read to the end magic without an error: a file closed properly.
    pub complete: bool,
    /// Why reading stopped early (a killed logger's file: it ends without a footer).
    pub error: Option<String>,
    pub messages: u64,
    pub channels: Vec<ChannelInfo>,
    pub first_log_time_ns: Option<u64>,
    pub last_log_time_ns: Option<u64>,
    /// From the messages' `seq` fields.
    pub first_seq: Option<u64>,
    pub last_seq: Option<u64>,
    /// Jumps in `seq` between consecutive messages, and the samples missing in them.
    pub seq_gaps: u64,
    pub seq_missing: u64,
    /// Messages that are not a state sample in their channel's encoding.
    pub invalid: u64,
    /// The daemon's cycle time from the messages' `cycle_us` (wall-clock, preemption
    /// included) and `cycle_cpu_us` (the control thread's CPU time, the daemon's own work):
    /// p50, p99, max in µs; null when no message has the field (files of protocol 1 have
    /// no `cycle_cpu_us`).
    pub cycle_us: Option<SpreadUs>,
    pub cycle_cpu_us: Option<SpreadUs>,
    /// The first message, as JSON (a `cdr` message in the `json` encoding's form).
    pub first_message: Option<Value>,
}

#[derive(Debug, Serialize)]
pub struct ChannelInfo {
    pub topic: String,
    pub message_encoding: String,
    pub schema_name: Option<String>,
    pub schema_encoding: Option<String>,
    pub messages: u64,
}

pub fn run(args: &InspectArgs) -> Result<(), Error> {
    let path = &args.file;
    let read_error = |source| Error::Read {
        path: path.clone(),
        source,
    };
    let mut file = File::open(path).map_err(|source| Error::Open {
        path: path.clone(),
        source,
    })?;
    let mut head = [0u8; 8];
    let n = file.read(&mut head).map_err(read_error)?;
    file.seek(SeekFrom::Start(0)).map_err(read_error)?;
    // A closed reader (`arm-logger inspect F --messages | head`) ends the program quietly.
    let mut out = armd_client::out::stdout();
    let mut each = |json: &[u8]| {
        if args.messages {
            // One JSON object without newlines.
            out.write_all(json)?;
            out.write_all(b"\n")?;
        }
        Ok(())
    };
    let report = if crate::read::is_mcap(&head[..n]) {
        inspect(BufReader::new(file), &mut each)
    } else {
        inspect_csv(BufReader::new(file), &mut each)
    }
    .map_err(|e| match e {
        Failed::Read(source) => read_error(source),
        Failed::Each(e) => Error::Stdout(e),
    })?;
    if report.messages == 0 && report.error.is_some() {
        return Err(Error::NotALog {
            path: path.clone(),
            why: report.error.unwrap_or_default(),
        });
    }
    if !args.messages {
        let mut report = report;
        report.file = path.display().to_string();
        let json = serde_json::to_string(&report).expect("a report is JSON");
        writeln!(out, "{json}").map_err(Error::Stdout)?;
    }
    Ok(())
}

/// Why a read-back failed: the file could not be read, or `each` failed on a message
/// (writing it out).
#[derive(Debug)]
pub enum Failed {
    Read(std::io::Error),
    Each(std::io::Error),
}

/// What a reader of one format found in one message, for the [`Tally`].
struct Seen {
    /// The message's log time (an MCAP record's; a CSV row's `t_ns`), if it has one.
    log_time_ns: Option<u64>,
    /// The message as JSON, for `first_message`.
    json: Option<Value>,
    /// The sample, if the message is one.
    sample: Option<SeenSample>,
}

/// What the report counts of a sample.
struct SeenSample {
    seq: u64,
    /// The cycle times, where the message has the field.
    cycle_ns: Option<u64>,
    cycle_cpu_ns: Option<u64>,
}

/// The bookkeeping of a read-back, whatever the format: counts, times, sequence numbers
/// and their gaps, cycle-time spreads, the first message. The formats only decode.
#[derive(Default)]
struct Tally {
    report: Inspection,
    last_seq: Option<u64>,
    cycle: Spread,
    cycle_cpu: Spread,
}

impl Tally {
    fn message(&mut self, seen: Seen) {
        let r = &mut self.report;
        r.messages += 1;
        if let Some(t) = seen.log_time_ns {
            r.first_log_time_ns.get_or_insert(t);
            r.last_log_time_ns = Some(t);
        }
        match seen.sample {
            Some(s) => {
                // The daemon's first state (seq 0) describes no earlier cycle.
                for (spread, ns) in [
                    (&mut self.cycle, s.cycle_ns),
                    (&mut self.cycle_cpu, s.cycle_cpu_ns),
                ] {
                    if let Some(ns) = ns.filter(|_| s.seq > 0) {
                        spread.record(ns);
                    }
                }
                r.first_seq.get_or_insert(s.seq);
                r.last_seq = Some(s.seq);
                if let Some(prev) = self.last_seq.filter(|p| s.seq > p + 1) {
                    r.seq_gaps += 1;
                    r.seq_missing += s.seq - prev - 1;
                }
                self.last_seq = Some(s.seq);
            }
            None => r.invalid += 1,
        }
        if r.first_message.is_none() {
            r.first_message = seen.json;
        }
    }

    /// Reading stopped early, for this reason.
    fn stopped(&mut self, why: String) {
        self.report.error = Some(why);
    }

    fn finish(self) -> Inspection {
        Inspection {
            complete: self.report.error.is_none(),
            cycle_us: self.cycle.us(),
            cycle_cpu_us: self.cycle_cpu.us(),
            ..self.report
        }
    }
}

/// Reads every message, calling `each` on it as JSON (a JSON message as written, any
/// other as the JSON encoding of the sample it decodes to).
pub fn inspect(
    source: impl Read,
    mut each: impl FnMut(&[u8]) -> std::io::Result<()>,
) -> Result<Inspection, Failed> {
    let mut tally = Tally::default();
    let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    for message in MessageReader::new(source) {
        let m = match message {
            Ok(m) => m,
            Err(e) => {
                tally.stopped(e.to_string());
                break;
            }
        };
        channels
            .entry(m.channel.id)
            .or_insert_with(|| ChannelInfo {
                topic: m.channel.topic.clone(),
                message_encoding: m.channel.message_encoding.clone(),
                schema_name: m.channel.schema.as_ref().map(|s| s.name.clone()),
                schema_encoding: m.channel.schema.as_ref().map(|s| s.encoding.clone()),
                messages: 0,
            })
            .messages += 1;
        let encoding = Encoding::from_message_encoding(&m.channel.message_encoding);
        let decoded = encoding.and_then(|e| e.decode(&m.data));
        let json: Cow<[u8]> = match (encoding, &decoded) {
            (Some(Encoding::Json), _) | (None, _) | (_, None) => Cow::Borrowed(&m.data),
            (Some(_), Some((t, s))) => {
                let mut json = Vec::new();
                Encoding::Json.encode(&mut json, *t, s);
                Cow::Owned(json)
            }
        };
        each(&json).map_err(Failed::Each)?;
        let value: Option<Value> = serde_json::from_slice(&json).ok();
        // A JSON message of protocol 1 has no `cycle_cpu_us`.
        let has = |key: &str| value.as_ref().is_some_and(|v| v.get(key).is_some());
        let sample = decoded.map(|(_, s)| SeenSample {
            seq: s.seq,
            cycle_ns: has("cycle_us").then_some(s.cycle_ns),
            cycle_cpu_ns: has("cycle_cpu_us").then_some(u64::from(s.cycle_cpu_ns)),
        });
        tally.message(Seen {
            log_time_ns: Some(m.log_time),
            json: value,
            sample,
        });
    }
    Ok(Inspection {
        channels: channels.into_values().collect(),
        ..tally.finish()
    })
}

/// The same report for an arm-logger CSV file: its rows are the messages (as JSON
/// objects of column → number), `channels` is empty, `complete` says that every row is
/// whole (a killed logger's file still is: rows are written whole).
pub fn inspect_csv(
    source: impl BufRead,
    mut each: impl FnMut(&[u8]) -> std::io::Result<()>,
) -> Result<Inspection, Failed> {
    let mut tally = Tally::default();
    let mut lines = source.lines();
    let header: Vec<String> = match lines.next() {
        Some(Ok(h)) if h.starts_with("t,seq,") => h.split(',').map(str::to_string).collect(),
        _ => {
            tally.stopped("no arm-logger CSV header (`t,seq,…`)".into());
            return Ok(tally.report);
        }
    };
    let at = |name: &str| header.iter().position(|h| h == name);
    let (seq_at, t_ns_at) = (at("seq"), at("t_ns"));
    let (cycle_at, cpu_at) = (at("cycle_us"), at("cycle_cpu_us"));
    for (n, line) in lines.enumerate() {
        let line = line.map_err(Failed::Read)?;
        let values: Result<Vec<f64>, _> = line.split(',').map(str::parse::<f64>).collect();
        let values = match values {
            Ok(v) if v.len() == header.len() => v,
            _ => {
                tally.stopped(format!("row {} is not {} numbers", n + 1, header.len()));
                break;
            }
        };
        let object: serde_json::Map<String, Value> = header
            .iter()
            .zip(&values)
            .map(|(h, v)| (h.clone(), serde_json::json!(v)))
            .collect();
        let json = serde_json::to_vec(&object).expect("numbers are JSON");
        each(&json).map_err(Failed::Each)?;
        let us_as_ns = |at: Option<usize>| at.map(|i| (values[i] * 1000.0).round() as u64);
        tally.message(Seen {
            log_time_ns: t_ns_at.map(|i| values[i] as u64),
            json: Some(Value::Object(object)),
            sample: Some(SeenSample {
                seq: seq_at.map_or(0, |i| values[i] as u64),
                cycle_ns: us_as_ns(cycle_at),
                cycle_cpu_ns: us_as_ns(cpu_at),
            }),
        });
    }
    Ok(tally.finish())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::format::TOPIC;
    use crate::mcap_out::{Info, McapWriter, Options};
    use armd_ipc_types::State;

    #[test]
    fn finished_and_truncated_files() {
        let dir = std::env::temp_dir().join(format!("arm-logger-inspect-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.mcap");
        let mut w = McapWriter::create(&path, &Info::new(), Options::default()).unwrap();
        for seq in (0..30).chain(40..50) {
            let s = State {
                seq,
                t_ns: seq * 1000,
                cycle_ns: 20_000 + seq * 10,
                cycle_cpu_ns: 5_000,
                ..State::default()
            };
            w.write(0.0, &s).unwrap();
            if seq % 10 == 9 {
                w.flush().unwrap();
            }
        }
        let partial = std::fs::read(&path).unwrap();
        w.finish().unwrap();
        let full = std::fs::read(&path).unwrap();

        let r = inspect(&full[..], |_| Ok(())).unwrap();
        assert!(r.complete, "{r:?}");
        assert_eq!(
            (r.messages, r.first_seq, r.last_seq),
            (40, Some(0), Some(49))
        );
        assert_eq!((r.seq_gaps, r.seq_missing, r.invalid), (1, 10, 0));
        assert_eq!(r.channels.len(), 1);
        assert_eq!(r.channels[0].topic, TOPIC);
        assert_eq!(r.channels[0].schema_encoding.as_deref(), Some("jsonschema"));
        assert_eq!(r.first_message.unwrap()["seq"], 0);
        assert_eq!(r.last_log_time_ns, Some(49_000));
        let wall = r.cycle_us.unwrap();
        assert_eq!(wall.max, 20.5);
        assert!(wall.p50 > 20.0 && wall.p50 <= wall.p99, "{wall:?}");
        assert_eq!(r.cycle_cpu_us.unwrap().p99, 5.0);

        let mut lines = 0;
        let r = inspect(&partial[..], |_| {
            lines += 1;
            Ok(())
        })
        .unwrap();
        assert!(!r.complete);
        assert!(r.error.is_some());
        assert_eq!((r.messages, lines), (40, 40));

        let r = inspect(&b"not an mcap file"[..], |_| Ok(())).unwrap();
        assert_eq!(r.messages, 0);
        assert!(r.error.is_some());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The CSV and the MCAP file of the same samples get the same report (one
    /// bookkeeping, two decoders): counts, times, gaps and cycle times alike.
    #[test]
    fn both_formats_of_the_same_samples_report_the_same() {
        let samples: Vec<State> = (0..30)
            .chain(33..40)
            .chain(45..50)
            .map(|seq| State {
                seq,
                t_ns: 1_000_000 + seq * 1000,
                cycle_ns: 20_000 + seq * 37,
                cycle_cpu_ns: 5_000 + seq as u32 * 11,
                ..State::default()
            })
            .collect();
        let mut text = crate::csv::COLUMNS.join(",");
        text.push('\n');
        let mut mcap = Vec::new();
        let dir = std::env::temp_dir().join(format!("arm-logger-inspect2-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.mcap");
        let mut w = McapWriter::create(&path, &Info::new(), Options::default()).unwrap();
        for s in &samples {
            crate::csv::format_row(&mut text, 0.0, s);
            w.write(0.0, s).unwrap();
        }
        w.finish().unwrap();
        mcap.extend(std::fs::read(&path).unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
        let a = inspect(&mcap[..], |_| Ok(())).unwrap();
        let b = inspect_csv(text.as_bytes(), |_| Ok(())).unwrap();
        let key = |r: &Inspection| {
            (
                r.complete,
                r.messages,
                (r.first_log_time_ns, r.last_log_time_ns),
                (
                    r.first_seq,
                    r.last_seq,
                    r.seq_gaps,
                    r.seq_missing,
                    r.invalid,
                ),
                (r.cycle_us, r.cycle_cpu_us),
            )
        };
        assert_eq!(key(&a), key(&b));
        assert_eq!((a.messages, a.seq_gaps, a.seq_missing), (42, 2, 8));
        assert!(a.cycle_cpu_us.is_some());
    }

    #[test]
    fn a_csv_file_gives_the_same_report() {
        let mut text = crate::csv::COLUMNS.join(",");
        text.push('\n');
        for seq in (0..30).chain(40..50) {
            let s = State {
                seq,
                t_ns: seq * 1000,
                cycle_ns: 20_000 + seq * 10,
                cycle_cpu_ns: 5_000,
                ..State::default()
            };
            crate::csv::format_row(&mut text, 0.0, &s);
        }
        let mut rows = 0;
        let r = inspect_csv(text.as_bytes(), |_| {
            rows += 1;
            Ok(())
        })
        .unwrap();
        assert!(r.complete, "{r:?}");
        assert_eq!((r.messages, rows), (40, 40));
        assert_eq!((r.first_seq, r.last_seq), (Some(0), Some(49)));
        assert_eq!((r.seq_gaps, r.seq_missing), (1, 10));
        assert_eq!(r.last_log_time_ns, Some(49_000));
        assert_eq!(r.cycle_us.unwrap().max, 20.5);
        assert_eq!(r.cycle_cpu_us.unwrap().p99, 5.0);
        assert_eq!(r.first_message.unwrap()["seq"], 0.0);
        // A torn last row (no logger writes one, but a copy may be cut short).
        let torn = &text[..text.len() - 5];
        let r = inspect_csv(torn.as_bytes(), |_| Ok(())).unwrap();
        assert_eq!(r.messages, 39);
        assert!(r.error.unwrap().contains("row 40"));
        let r = inspect_csv(&b"a,b\n1,2\n"[..], |_| Ok(())).unwrap();
        assert_eq!(r.messages, 0);
        assert!(r.error.is_some());
    }
}
