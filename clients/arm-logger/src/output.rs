//! The file side, on its own thread: opens `DIR/BASE-<segment>-<part>.csv|.mcap`, writes
//! the samples the recorder hands over, rotates parts by size or time, and closes every
//! file properly (MCAP summary and footer) at the end of a part, a segment or the run.
//!
//! The recorder never touches a file, so a slow disk delays the writes, not the draining
//! of the subscriber; only a writer more than [`QUEUE`] polls behind makes the recorder
//! wait, and the samples lost meanwhile are reported as gaps.

use crate::cli::Format;
use crate::csv::CsvWriter;
use crate::disk_full::{self, DiskFull};
use crate::error::Error;
use crate::mcap_out::{self, Info, McapWriter};
use crate::retention::{Limits, Retention};
use armd_ipc_types::State;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::mpsc::Receiver;
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Polls' worth of samples the recorder may be ahead of the writer.
pub const QUEUE: usize = 1000;
/// How often a full disk is tried again, and retention's age limit applied.
const RETRY: Duration = Duration::from_secs(1);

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
    pub mcap: mcap_out::Options,
    pub rotate_bytes: Option<u64>,
    pub rotate_ns: Option<u64>,
    /// Longest time an MCAP chunk stays open.
    pub chunk_every: Duration,
    pub limits: Limits,
    pub prefix: String,
    /// The daemon through arm-zenoh (`--remote`): where, as `Link::place` says it; written
    /// to the metadata instead of `prefix`.
    pub remote: Option<String>,
}

#[derive(Debug, Default)]
pub struct Report {
    /// Every file written (some may since have been deleted by retention).
    pub files: Vec<PathBuf>,
    /// Samples in the files (each format holds the same ones).
    pub rows: u64,
    /// Samples that could not be written because the disk was full.
    pub unwritten: u64,
    /// Times the disk was found full.
    pub disk_full: u64,
    /// Closed parts retention deleted, and their bytes.
    pub deleted: Vec<PathBuf>,
    pub deleted_bytes: u64,
}

/// Runs the writer on its own thread until the sender is dropped.
pub fn spawn(
    cfg: Config,
    rx: Receiver<ToWriter>,
) -> std::io::Result<JoinHandle<Result<Report, Error>>> {
    std::thread::Builder::new()
        .name("arm-logger-out".into())
        .spawn(move || {
            let mut out = Output::new(cfg);
            out.apply_retention();
            let result = run(&mut out, &rx);
            // Close what is open even after an error, so the files that could be written are
            // complete.
            let closed = out.close_part();
            result.and(closed)?;
            Ok(out.report)
        })
}

fn run(out: &mut Output, rx: &Receiver<ToWriter>) -> Result<(), Error> {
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
    files: Vec<PathBuf>,
    t0_ns: u64,
    rows: u64,
    /// Rows up to the last point where both files were complete (the CSV file marked
    /// where the MCAP file's last chunk ends): what survives a failed write.
    kept_rows: u64,
}

impl Part {
    fn bytes(&self) -> u64 {
        self.csv.as_ref().map_or(0, CsvWriter::bytes)
            + self.mcap.as_ref().map_or(0, McapWriter::bytes)
    }
}

pub struct Output {
    cfg: Config,
    segment: u32,
    part_no: u32,
    /// `t_ns` of the segment's first sample: `t` = 0.
    segment_t0: Option<u64>,
    part: Option<Part>,
    last_chunk: Instant,
    retention: Retention,
    last_retention: Instant,
    full: DiskFull,
    report: Report,
}

impl Output {
    pub fn new(cfg: Config) -> Self {
        let retention = Retention::new(&cfg.dir, cfg.limits);
        Self {
            cfg,
            segment: 1,
            part_no: 0,
            segment_t0: None,
            part: None,
            last_chunk: Instant::now(),
            retention,
            last_retention: Instant::now(),
            full: DiskFull::default(),
            report: Report::default(),
        }
    }

    pub fn start_segment(&mut self, n: u32) -> Result<(), Error> {
        self.close_part()?;
        self.segment = n;
        self.part_no = 0;
        self.segment_t0 = None;
        Ok(())
    }

    /// Writes the samples, then flushes the CSV file (and the MCAP file's chunk when due).
    /// With the disk full, the samples are counted instead, and writing resumes in a new
    /// part once a retry succeeds.
    pub fn write_batch(&mut self, batch: &[State]) -> Result<(), Error> {
        if self.cfg.limits.keep.is_some() && self.last_retention.elapsed() >= RETRY {
            self.apply_retention();
        }
        if self.full.skips(batch.len() as u64) {
            self.report.unwritten += batch.len() as u64;
            return Ok(());
        }
        let start = self.report.rows;
        match self.try_batch(batch) {
            Ok(()) => {
                self.full.written(self.part_no);
                Ok(())
            }
            Err(e) if disk_full::is_disk_full(&e) => {
                let reached = self.report.rows - start;
                self.disk_full(batch.len() as u64 - reached, &e);
                Ok(())
            }
            Err(e) => Err(Error::Write(e)),
        }
    }

    fn try_batch(&mut self, batch: &[State]) -> io::Result<()> {
        for s in batch {
            self.write(s)?;
        }
        if let Some(part) = &mut self.part {
            if let Some(csv) = &mut part.csv {
                csv.flush()?;
            }
            let chunk_due = self.last_chunk.elapsed() >= self.cfg.chunk_every;
            match &mut part.mcap {
                Some(mcap) if chunk_due => {
                    mcap.flush()?;
                    self.last_chunk = Instant::now();
                }
                Some(_) => return Ok(()),
                None => {}
            }
            // Both files are complete here: a failed write later cuts back to this point.
            if let Some(csv) = &mut part.csv {
                csv.mark();
            }
            part.kept_rows = part.rows;
        }
        Ok(())
    }

    fn write(&mut self, s: &State) -> io::Result<()> {
        if self.part.as_ref().is_some_and(|p| self.rotation_due(p, s)) {
            self.close_part_io()?;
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
            mcap.write(t, s)?;
        }
        part.rows += 1;
        self.report.rows += 1;
        Ok(())
    }

    /// The disk is full: gives up the open part (cut back to its last complete point,
    /// every sample before it readable), counts what is lost (`not_reached`: the samples
    /// of the batch that never got to a file), says so once, and makes room if retention
    /// may.
    fn disk_full(&mut self, not_reached: u64, e: &io::Error) {
        let before = self.report.rows;
        self.abandon_part();
        let lost = before - self.report.rows + not_reached;
        self.report.unwritten += lost;
        if self.full.found(lost, e, RETRY) {
            self.report.disk_full += 1;
        }
        self.apply_retention();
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

    fn open_part(&mut self, first: &State) -> io::Result<()> {
        self.part_no += 1;
        let stem = format!("{}-{:03}-{:03}", self.cfg.base, self.segment, self.part_no);
        let mut part = Part {
            csv: None,
            mcap: None,
            files: Vec::new(),
            t0_ns: first.t_ns,
            rows: 0,
            kept_rows: 0,
        };
        let result = self.create_files(&stem, first, &mut part);
        self.report.files.extend(part.files.iter().cloned());
        self.part = Some(part);
        self.last_chunk = Instant::now();
        result
    }

    fn create_files(&self, stem: &str, first: &State, part: &mut Part) -> io::Result<()> {
        if self.cfg.format.csv() {
            let path = self.cfg.dir.join(format!("{stem}.csv"));
            let csv = CsvWriter::create(&path).map_err(|e| named(e, &path))?;
            part.files.push(path);
            part.csv = Some(csv);
        }
        if self.cfg.format.mcap() {
            let path = self.cfg.dir.join(format!("{stem}.mcap"));
            let mcap = McapWriter::create(&path, &self.info(first), self.cfg.mcap)
                .map_err(|e| named(e, &path))?;
            part.files.push(path);
            part.mcap = Some(mcap);
        }
        Ok(())
    }

    /// Closes the current part's files, if any.
    pub fn close_part(&mut self) -> Result<(), Error> {
        match self.close_part_io() {
            Err(e) if disk_full::is_disk_full(&e) => {
                self.disk_full(0, &e);
                Ok(())
            }
            r => r.map_err(Error::Close),
        }
    }

    fn close_part_io(&mut self) -> io::Result<()> {
        let Some(part) = self.part.as_mut() else {
            return Ok(());
        };
        // Everything to disk first, CSV before MCAP as at every poll, so that a failure
        // cuts both back to the same samples; then the MCAP summary, which may fail alone
        // and then leaves its file cut back to that same point.
        if let Some(csv) = &mut part.csv {
            csv.flush()?;
        }
        if let Some(mcap) = &mut part.mcap {
            mcap.flush()?;
        }
        if let Some(csv) = &mut part.csv {
            csv.mark();
        }
        part.kept_rows = part.rows;
        if let Some(mcap) = part.mcap.take() {
            mcap.finish()?;
        }
        if let Some(csv) = part.csv.take() {
            csv.finish()?;
        }
        let part = self.part.take().expect("checked above");
        let _ = self.retention.closed(&part.files);
        self.apply_retention();
        Ok(())
    }

    /// Cuts the open part back to its last complete point and closes it; a part left
    /// without samples is removed.
    fn abandon_part(&mut self) {
        let Some(part) = self.part.take() else {
            return;
        };
        if let Some(csv) = part.csv {
            let _ = csv.abandon();
        }
        if let Some(mcap) = part.mcap {
            let _ = mcap.abandon();
        }
        self.report.rows -= part.rows - part.kept_rows;
        if part.kept_rows == 0 {
            for f in &part.files {
                let _ = std::fs::remove_file(f);
            }
            self.report.files.retain(|f| !part.files.contains(f));
        } else {
            let _ = self.retention.closed(&part.files);
        }
    }

    /// Deletes old closed parts to keep the budget, counting the open part at the size it
    /// may reach (`rotate_bytes` per file), so that the directory stays within the budget
    /// while it grows, not only when it closes.
    fn apply_retention(&mut self) {
        self.last_retention = Instant::now();
        let files = u64::from(self.cfg.format.csv()) + u64::from(self.cfg.format.mcap());
        let reserve = self.cfg.rotate_bytes.map_or(0, |r| r * files);
        let open = self.part.as_ref().map_or(0, Part::bytes).max(reserve);
        let deleted = self.retention.enforce(open);
        for f in &deleted.files {
            eprintln!("arm-logger: retention: deleted {}", f.display());
        }
        self.report.deleted_bytes += deleted.bytes;
        self.report.deleted.extend(deleted.files);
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
        match &self.cfg.remote {
            Some(place) => put("remote", place.clone()),
            None => put("prefix", self.cfg.prefix.clone()),
        }
        put("segment", self.segment.to_string());
        put("part", self.part_no.to_string());
        put("first_seq", first.seq.to_string());
        put("protocol_version", first.protocol_version.to_string());
        put(
            "log_time_clock",
            "CLOCK_MONOTONIC (the daemon's cycle deadlines)".to_string(),
        );
        // Add to a log time for the Unix time (ns) at which it happened.
        put(
            "realtime_minus_monotonic_ns",
            armd_client::clock::measure_offset_ns().to_string(),
        );
        put("created_utc", utc_stamp(SystemTime::now(), true));
        info
    }
}

/// The error, naming the file it is about (the kind and errno kept).
fn named(e: io::Error, path: &Path) -> io::Error {
    io::Error::new(e.kind(), format!("{}: {e}", path.display()))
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
            mcap: mcap_out::Options::default(),
            rotate_bytes: None,
            rotate_ns: None,
            chunk_every: Duration::ZERO,
            limits: Limits::default(),
            prefix: "arm/".into(),
            remote: None,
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

    /// A budget of 1 MB with parts of 50 kB: the oldest closed parts go, the newest stay,
    /// and the directory never holds more than the budget after a part closes.
    #[test]
    fn retention_keeps_the_directory_within_its_budget() {
        let dir = scratch("out-budget");
        let foreign = dir.join("notes-001-001.csv");
        std::fs::write(&foreign, "not the logger's").unwrap();
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
        let budget = 1_000_000;
        let writer = spawn(
            Config {
                rotate_bytes: Some(50_000),
                limits: Limits {
                    max_bytes: Some(budget),
                    keep: None,
                },
                ..cfg(&dir)
            },
            rx,
        )
        .unwrap();
        tx.send(ToWriter::Segment(1)).unwrap();
        for chunk in samples(0..20_000).chunks(10) {
            tx.send(ToWriter::Samples(chunk.to_vec())).unwrap();
        }
        drop(tx);
        let report = writer.join().unwrap().unwrap();
        assert_eq!(report.rows, 20_000);
        assert!(!report.deleted.is_empty());
        let on_disk: u64 = report
            .files
            .iter()
            .filter_map(|f| std::fs::metadata(f).ok())
            .map(|m| m.len())
            .sum();
        assert!(on_disk <= budget, "{on_disk}");
        assert!(
            on_disk > budget / 2,
            "{on_disk}: not more deleted than needed"
        );
        // Oldest first: what is left is the newest parts, the last one complete.
        let left: Vec<&PathBuf> = report.files.iter().filter(|f| f.exists()).collect();
        let first_left = report.files.iter().position(|f| f.exists()).unwrap();
        assert_eq!(left.len(), report.files.len() - first_left);
        assert_eq!(report.deleted, report.files[..first_left]);
        let last = left
            .iter()
            .rev()
            .find(|f| f.extension().unwrap() == "mcap")
            .unwrap();
        let bytes = std::fs::read(last).unwrap();
        assert!(mcap::Summary::read(&bytes).unwrap().is_some());
        assert_eq!(
            std::fs::read_to_string(&foreign).unwrap(),
            "not the logger's"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
