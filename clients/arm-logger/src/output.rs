//! The file side, on its own thread: opens `DIR/BASE-<segment>-<part>.csv|.mcap`, writes
//! the samples the recorder hands over, rotates parts by size or time, and closes every
//! file properly (MCAP summary and footer) at the end of a part, a segment or the run.
//!
//! The recorder never touches a file, so a slow disk delays the writes, not the draining
//! of the subscriber; only a writer more than [`QUEUE`] polls behind makes the recorder
//! wait, and the samples lost meanwhile are reported as gaps.

use crate::cli::Format;
use crate::csv::CsvWriter;
use crate::mcap_out::{Info, McapWriter};
use anyhow::Context;
use armd_ipc_types::State;
use std::path::PathBuf;
use std::sync::mpsc::Receiver;
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Polls' worth of samples the recorder may be ahead of the writer.
pub const QUEUE: usize = 1000;

/// Recorder → writer.
#[derive(Debug)]
pub enum ToWriter {
    /// Samples of the current segment, oldest first; the files are flushed after them.
    Samples(Vec<State>),
    /// The following samples belong to segment `n` (the previous one, if any, ended).
    Segment(u32),
    /// The current segment ended (the daemon is gone): close its files now.
    EndSegment,
}

#[derive(Debug, Clone)]
pub struct Config {
    pub dir: PathBuf,
    pub base: String,
    pub format: Format,
    pub rotate_bytes: Option<u64>,
    pub rotate_ns: Option<u64>,
    /// Longest time an MCAP chunk stays open.
    pub chunk_every: Duration,
    pub prefix: String,
}

#[derive(Debug, Default)]
pub struct Report {
    pub files: Vec<PathBuf>,
    pub rows: u64,
}

/// Runs the writer on its own thread until the sender is dropped.
pub fn spawn(
    cfg: Config,
    rx: Receiver<ToWriter>,
) -> std::io::Result<JoinHandle<anyhow::Result<Report>>> {
    std::thread::Builder::new()
        .name("arm-logger-out".into())
        .spawn(move || {
            let mut out = Output::new(cfg);
            let result = run(&mut out, &rx);
            // Close what is open even after an error, so the files that could be written are
            // complete.
            let closed = out.close_part();
            result.and(closed)?;
            Ok(out.report)
        })
}

fn run(out: &mut Output, rx: &Receiver<ToWriter>) -> anyhow::Result<()> {
    for msg in rx {
        match msg {
            ToWriter::Samples(batch) => out.write_batch(&batch)?,
            ToWriter::Segment(n) => out.start_segment(n)?,
            ToWriter::EndSegment => out.close_part()?,
        }
    }
    Ok(())
}

struct Part {
    csv: Option<CsvWriter>,
    mcap: Option<McapWriter>,
    t0_ns: u64,
    rows: u64,
}

pub struct Output {
    cfg: Config,
    segment: u32,
    part_no: u32,
    /// `t_ns` of the segment's first sample: `t` = 0.
    segment_t0: Option<u64>,
    part: Option<Part>,
    last_chunk: Instant,
    report: Report,
}

impl Output {
    pub fn new(cfg: Config) -> Self {
        Self {
            cfg,
            segment: 1,
            part_no: 0,
            segment_t0: None,
            part: None,
            last_chunk: Instant::now(),
            report: Report::default(),
        }
    }

    pub fn start_segment(&mut self, n: u32) -> anyhow::Result<()> {
        self.close_part()?;
        self.segment = n;
        self.part_no = 0;
        self.segment_t0 = None;
        Ok(())
    }

    /// Writes the samples, then flushes the CSV file (and the MCAP file's chunk when due).
    pub fn write_batch(&mut self, batch: &[State]) -> anyhow::Result<()> {
        for s in batch {
            self.write(s)?;
        }
        if let Some(part) = &mut self.part {
            if let Some(csv) = &mut part.csv {
                csv.flush().context("cannot write the CSV file")?;
            }
            if self.last_chunk.elapsed() >= self.cfg.chunk_every {
                if let Some(mcap) = &mut part.mcap {
                    mcap.flush().context("cannot write the MCAP file")?;
                }
                self.last_chunk = Instant::now();
            }
        }
        Ok(())
    }

    fn write(&mut self, s: &State) -> anyhow::Result<()> {
        if self.part.as_ref().is_some_and(|p| self.rotation_due(p, s)) {
            self.close_part()?;
        }
        if self.part.is_none() {
            self.open_part(s)?;
        }
        let t0 = *self.segment_t0.get_or_insert(s.t_ns);
        let t = s.t_ns.wrapping_sub(t0) as i64 as f64 / 1e9;
        let part = self.part.as_mut().expect("opened above");
        if let Some(csv) = &mut part.csv {
            csv.row(t, s);
        }
        if let Some(mcap) = &mut part.mcap {
            mcap.write(t, s).context("cannot write the MCAP file")?;
        }
        part.rows += 1;
        self.report.rows += 1;
        Ok(())
    }

    fn rotation_due(&self, p: &Part, s: &State) -> bool {
        if p.rows == 0 {
            return false;
        }
        let by_time = self
            .cfg
            .rotate_ns
            .is_some_and(|ns| s.t_ns.saturating_sub(p.t0_ns) >= ns);
        let by_size = self.cfg.rotate_bytes.is_some_and(|limit| {
            p.csv.as_ref().is_some_and(|c| c.bytes() >= limit)
                || p.mcap.as_ref().is_some_and(|m| m.bytes() >= limit)
        });
        by_time || by_size
    }

    fn open_part(&mut self, first: &State) -> anyhow::Result<()> {
        self.part_no += 1;
        let stem = format!("{}-{:03}-{:03}", self.cfg.base, self.segment, self.part_no);
        let mut part = Part {
            csv: None,
            mcap: None,
            t0_ns: first.t_ns,
            rows: 0,
        };
        if self.cfg.format.csv() {
            let path = self.cfg.dir.join(format!("{stem}.csv"));
            part.csv = Some(
                CsvWriter::create(&path)
                    .with_context(|| format!("cannot create {}", path.display()))?,
            );
            self.report.files.push(path);
        }
        if self.cfg.format.mcap() {
            let path = self.cfg.dir.join(format!("{stem}.mcap"));
            part.mcap = Some(
                McapWriter::create(&path, &self.info(first))
                    .with_context(|| format!("cannot create {}", path.display()))?,
            );
            self.report.files.push(path);
        }
        self.part = Some(part);
        self.last_chunk = Instant::now();
        Ok(())
    }

    /// Closes the current part's files, if any.
    pub fn close_part(&mut self) -> anyhow::Result<()> {
        let Some(part) = self.part.take() else {
            return Ok(());
        };
        let csv = part
            .csv
            .map_or(Ok(()), |c| c.finish().context("cannot write the CSV file"));
        let mcap = part.mcap.map_or(Ok(()), |m| {
            m.finish().context("cannot finish the MCAP file")
        });
        csv.and(mcap)
    }

    fn info(&self, first: &State) -> Info {
        let mut info = Info::new();
        let mut put = |k: &str, v: String| {
            info.insert(k.to_string(), v);
        };
        put(
            "logger",
            concat!("arm-logger ", env!("CARGO_PKG_VERSION")).to_string(),
        );
        put("prefix", self.cfg.prefix.clone());
        put("segment", self.segment.to_string());
        put("part", self.part_no.to_string());
        put("first_seq", first.seq.to_string());
        put("protocol_version", first.protocol_version.to_string());
        put(
            "log_time_clock",
            "CLOCK_MONOTONIC (the daemon's cycle deadlines)".to_string(),
        );
        if let Some(offset) = realtime_minus_monotonic_ns() {
            // Add to a log time for the Unix time (ns) at which it happened.
            put("realtime_minus_monotonic_ns", offset.to_string());
        }
        put("created_utc", utc_stamp(SystemTime::now(), true));
        info
    }
}

/// CLOCK_REALTIME − CLOCK_MONOTONIC now, ns.
fn realtime_minus_monotonic_ns() -> Option<i128> {
    let read = |clock| {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes one timespec into the valid one passed.
        let rc = unsafe { libc::clock_gettime(clock, &mut ts) };
        (rc == 0).then(|| ts.tv_sec as i128 * 1_000_000_000 + ts.tv_nsec as i128)
    };
    Some(read(libc::CLOCK_REALTIME)? - read(libc::CLOCK_MONOTONIC)?)
}

/// `YYYYmmddTHHMMSSZ` (or ISO 8601 with separators when `pretty`), UTC.
pub fn utc_stamp(t: SystemTime, pretty: bool) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    let (hh, mm, ss) = (rem / 3600, rem % 3600 / 60, rem % 60);
    if pretty {
        format!("{y:04}-{m:02}-{d:02}T{hh:02}:{mm:02}:{ss:02}Z")
    } else {
        format!("{y:04}{m:02}{d:02}T{hh:02}{mm:02}{ss:02}Z")
    }
}

/// Days since 1970-01-01 → (year, month, day), proleptic Gregorian (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamps() {
        let at = |s: u64| UNIX_EPOCH + Duration::from_secs(s);
        assert_eq!(utc_stamp(at(0), false), "19700101T000000Z");
        assert_eq!(utc_stamp(at(951_782_400), true), "2000-02-29T00:00:00Z");
        assert_eq!(utc_stamp(at(1_735_689_599), false), "20241231T235959Z");
        assert_eq!(utc_stamp(at(4_107_542_400), false), "21000301T000000Z");
    }

    fn scratch(test: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("arm-logger-{test}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn cfg(dir: &std::path::Path) -> Config {
        Config {
            dir: dir.to_path_buf(),
            base: "t".into(),
            format: Format::Both,
            rotate_bytes: None,
            rotate_ns: None,
            chunk_every: Duration::ZERO,
            prefix: "arm/".into(),
        }
    }

    fn samples(seqs: std::ops::Range<u64>) -> Vec<State> {
        seqs.map(|seq| State {
            seq,
            t_ns: 1_000_000_000 + seq * 1_000_000,
            ..State::default()
        })
        .collect()
    }

    fn rows(path: &std::path::Path) -> Vec<String> {
        std::fs::read_to_string(path)
            .unwrap()
            .lines()
            .skip(1)
            .map(str::to_string)
            .collect()
    }

    fn names(report: &Report) -> Vec<String> {
        report
            .files
            .iter()
            .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
            .collect()
    }

    #[test]
    fn segments_and_time_rotation_name_the_parts() {
        let dir = scratch("out-time");
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
        let writer = spawn(
            Config {
                rotate_ns: Some(100_000_000),
                ..cfg(&dir)
            },
            rx,
        )
        .unwrap();
        tx.send(ToWriter::Segment(1)).unwrap();
        // 250 ms of samples: parts of 100, 100 and 50.
        for chunk in samples(0..250).chunks(7) {
            tx.send(ToWriter::Samples(chunk.to_vec())).unwrap();
        }
        tx.send(ToWriter::EndSegment).unwrap();
        tx.send(ToWriter::Segment(2)).unwrap();
        tx.send(ToWriter::Samples(samples(0..10))).unwrap();
        drop(tx);
        let report = writer.join().unwrap().unwrap();
        assert_eq!(report.rows, 260);
        assert_eq!(
            names(&report),
            [
                "t-001-001.csv",
                "t-001-001.mcap",
                "t-001-002.csv",
                "t-001-002.mcap",
                "t-001-003.csv",
                "t-001-003.mcap",
                "t-002-001.csv",
                "t-002-001.mcap"
            ]
        );
        let counts: Vec<usize> = report
            .files
            .iter()
            .filter(|f| f.extension().unwrap() == "csv")
            .map(|f| rows(f).len())
            .collect();
        assert_eq!(counts, [100, 100, 50, 10]);
        // `t` runs on across the parts of a segment and restarts with a segment.
        let second = rows(&report.files[2]);
        assert!(second[0].starts_with("0.1,100,"), "{}", second[0]);
        let seg2 = rows(&report.files[6]);
        assert!(seg2[0].starts_with("0,0,"), "{}", seg2[0]);
        // Every MCAP part is complete, with the same samples as its CSV part.
        for pair in report.files.chunks(2) {
            let bytes = std::fs::read(&pair[1]).unwrap();
            let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
            assert_eq!(
                summary.stats.unwrap().message_count as usize,
                rows(&pair[0]).len()
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn size_rotation_keeps_parts_near_the_limit() {
        let dir = scratch("out-size");
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
        let limit = 100_000;
        let writer = spawn(
            Config {
                rotate_bytes: Some(limit),
                ..cfg(&dir)
            },
            rx,
        )
        .unwrap();
        tx.send(ToWriter::Segment(1)).unwrap();
        for chunk in samples(0..2000).chunks(10) {
            tx.send(ToWriter::Samples(chunk.to_vec())).unwrap();
        }
        drop(tx);
        let report = writer.join().unwrap().unwrap();
        assert!(report.files.len() > 4, "{:?}", names(&report));
        let mut total = 0;
        let mcaps: Vec<&PathBuf> = report
            .files
            .iter()
            .filter(|f| f.extension().unwrap() == "mcap")
            .collect();
        for (i, f) in mcaps.iter().enumerate() {
            // The JSON messages are the bigger file: they end each part, within a sample
            // (and the summary section, which repeats the schema, on top).
            let len = std::fs::metadata(f).unwrap().len();
            assert!(len < limit + 10_000, "{}: {len}", f.display());
            if i + 1 < mcaps.len() {
                assert!(len >= limit, "{}: {len}", f.display());
            }
        }
        for f in report
            .files
            .iter()
            .filter(|f| f.extension().unwrap() == "csv")
        {
            assert!(std::fs::metadata(f).unwrap().len() < limit);
            total += rows(f).len();
        }
        assert_eq!(total, 2000);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn only_the_chosen_format_is_written() {
        let dir = scratch("out-format");
        for (format, ext) in [(Format::Csv, "csv"), (Format::Mcap, "mcap")] {
            let mut out = Output::new(Config {
                format,
                base: ext.into(),
                ..cfg(&dir)
            });
            out.write_batch(&samples(0..3)).unwrap();
            out.close_part().unwrap();
            assert_eq!(names(&out.report), [format!("{ext}-001-001.{ext}")]);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
