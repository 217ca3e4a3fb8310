//! The CSV file: one header row, then one row of plain numbers per state sample, so that
//! MATLAB's `readtable` (and `readmatrix`, `csvread`, pandas…) read it as is.
//!
//! Rows are collected in memory and written with one `write` per flush (the logger flushes
//! at every poll), so a killed logger leaves whole rows only and loses at most the last
//! poll's worth.

use crate::format::fields::{Layout, Sample, Value};
use armd_ipc_types::State;
use std::fmt::Write as _;
use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::sync::LazyLock;

/// The CSV file's order of the fields, as files have had it since protocol 2; a field
/// added to the table (`format::fields`) becomes the last column(s).
pub static LAYOUT: Layout = Layout::frozen(&[
    "t",
    "seq",
    "mode",
    "q",
    "qd",
    "q_des",
    "qd_des",
    "qdd_des",
    "tau",
    "tip",
    "tip_des",
    "wake_latency_us",
    "cycle_us",
    "overruns",
    "faults",
    "flags",
    "controller",
    "setpoints_rejected",
    "t_ns",
    "cycle_cpu_us",
    "traj_buffered",
]);

/// The columns, in order: the fields of [`LAYOUT`], a joint or point field as three
/// columns (`q1`..`q3`; `x`, `y`, `z`). Angles rad, speeds rad/s, accelerations rad/s²,
/// torques N·m, positions inches, times as named (`t`: s since the segment's first sample;
/// `t_ns`: the daemon's CLOCK_MONOTONIC deadline, as in the MCAP file's log times); `mode`
/// and `controller` are armd's codes, `faults` and `flags` its bit sets
/// (`ipc-types/README.md`). `cycle_us` is the previous cycle's wall-clock time,
/// `cycle_cpu_us` the control thread's CPU time over the same cycle. Columns are only ever
/// appended, so that scripts reading them by position keep working.
pub static COLUMNS: LazyLock<Vec<String>> = LazyLock::new(|| {
    LAYOUT
        .fields()
        .iter()
        .flat_map(|f| f.csv_columns())
        .collect()
});

pub struct CsvWriter {
    file: File,
    buf: String,
    flushed: u64,
    /// The length at the last [`CsvWriter::mark`]: what a file given up after a failed
    /// write is cut back to.
    marked: u64,
}

impl CsvWriter {
    /// Creates `path` (never overwriting a file) and writes the header row.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let file = File::options().write(true).create_new(true).open(path)?;
        let mut w = Self {
            file,
            buf: String::with_capacity(64 * 1024),
            flushed: 0,
            marked: 0,
        };
        w.buf.push_str(&COLUMNS.join(","));
        w.buf.push('\n');
        // A file whose header cannot be written (a full disk) is removed, not left empty:
        // an empty file is no arm-logger CSV.
        if let Err(e) = w.flush() {
            let _ = std::fs::remove_file(path);
            return Err(e);
        }
        w.mark();
        Ok(w)
    }

    /// Appends one row; `t` is the time since the segment's first sample, s.
    pub fn row(&mut self, t: f64, s: &State) {
        format_row(&mut self.buf, t, s);
    }

    /// Bytes of the file so far, counting rows not yet flushed.
    pub fn bytes(&self) -> u64 {
        self.flushed + self.buf.len() as u64
    }

    /// Writes the collected rows.
    pub fn flush(&mut self) -> std::io::Result<()> {
        if !self.buf.is_empty() {
            self.file.write_all(self.buf.as_bytes())?;
            self.flushed += self.buf.len() as u64;
            self.buf.clear();
        }
        Ok(())
    }

    /// Remembers the flushed length as a point to cut back to (the logger marks its CSV
    /// file where the MCAP file's last chunk ends, so that both keep the same samples).
    pub fn mark(&mut self) {
        self.marked = self.flushed;
    }

    /// Flushes and closes the file, reporting any error the close would swallow. On a
    /// failed write the file is cut back to the mark, as [`CsvWriter::abandon`] does.
    pub fn finish(mut self) -> std::io::Result<()> {
        match self.flush() {
            Ok(()) => self.file.sync_data(),
            Err(e) => {
                let _ = self.abandon();
                Err(e)
            }
        }
    }

    /// Gives the file up after a failed write (a full disk): drops the rows not yet
    /// written and cuts the file back to the mark, which ends with a whole row. Writes
    /// nothing: truncating needs no space.
    pub fn abandon(self) -> std::io::Result<()> {
        self.file.set_len(self.marked)?;
        self.file.sync_data()
    }
}

/// One row's values as numbers, in the order of [`COLUMNS`]: the numbers
/// [`format_row`] writes.
pub fn row_values(t: f64, s: &State) -> Vec<f64> {
    let sample = Sample { t, state: *s };
    let mut out = Vec::with_capacity(COLUMNS.len());
    for f in LAYOUT.fields() {
        match (f.get)(&sample) {
            Value::Int(i) => out.push(i as f64),
            Value::Real(x) => out.push(x),
            Value::Three(v) => out.extend(v),
        }
    }
    out
}

/// One row, in the order of [`COLUMNS`], with its newline: integers as integers, numbers
/// as [`num`] writes them.
pub fn format_row(out: &mut String, t: f64, s: &State) {
    let sample = Sample { t, state: *s };
    for (i, f) in LAYOUT.fields().iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        match (f.get)(&sample) {
            Value::Int(i) => {
                let _ = write!(out, "{i}");
            }
            Value::Real(x) => num(out, x),
            Value::Three([a, b, c]) => {
                num(out, a);
                out.push(',');
                num(out, b);
                out.push(',');
                num(out, c);
            }
        }
    }
    out.push('\n');
}

/// A plain decimal number (Rust prints the shortest text that reads back to the same
/// double, without an exponent); non-finite values as MATLAB spells them.
fn num(out: &mut String, x: f64) {
    if x.is_finite() {
        let _ = write!(out, "{x}");
    } else if x.is_nan() {
        out.push_str("NaN");
    } else if x > 0.0 {
        out.push_str("Inf");
    } else {
        out.push_str("-Inf");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> State {
        State {
            seq: 42,
            t_ns: 1_000_000_000,
            q: [0.1, std::f64::consts::PI, 1e-9],
            qd: [f64::NAN, f64::INFINITY, f64::NEG_INFINITY],
            tau: [-5.0, 0.0, 2.5],
            wake_latency_ns: 12_345,
            cycle_ns: 3_400,
            cycle_cpu_ns: 2_750,
            traj_buffered: 12,
            overruns: 7,
            mode: 2,
            controller: 3,
            faults: 0x8,
            flags: 0x101,
            protocol_version: 2,
            ..State::default()
        }
    }

    #[test]
    fn a_row_has_one_plain_number_per_column() {
        let mut out = String::new();
        format_row(&mut out, 0.003, &sample());
        assert!(out.ends_with('\n'));
        let fields: Vec<&str> = out.trim_end().split(',').collect();
        assert_eq!(fields.len(), COLUMNS.len());
        for f in &fields {
            assert!(
                !f.contains(['"', 'e', ' ']),
                "{f}: no quotes, exponents or spaces"
            );
            f.parse::<f64>().unwrap();
        }
        let col = |name: &str| fields[COLUMNS.iter().position(|c| *c == name).unwrap()];
        assert_eq!(col("t"), "0.003");
        assert_eq!(col("seq"), "42");
        assert_eq!(col("q2"), std::f64::consts::PI.to_string());
        assert_eq!(col("q3"), "0.000000001");
        assert_eq!(col("qd1"), "NaN");
        assert_eq!(col("qd2"), "Inf");
        assert_eq!(col("qd3"), "-Inf");
        assert_eq!(col("tau1"), "-5");
        assert_eq!(col("wake_latency_us"), "12.345");
        assert_eq!(col("cycle_us"), "3.4");
        assert_eq!(col("flags"), "257");
        assert_eq!(col("t_ns"), "1000000000");
        assert_eq!(col("cycle_cpu_us"), "2.75");
        assert_eq!(col("traj_buffered"), "12");
        let values = row_values(0.003, &sample());
        assert_eq!(values.len(), COLUMNS.len());
        assert_eq!((values[1], values[34]), (42.0, 1e9), "seq and t_ns");
    }

    /// The header of protocol 2 stays the start of every header.
    #[test]
    fn the_columns_of_protocol_2_come_first_and_every_field_has_its_own() {
        let v2 = "t,seq,mode,q1,q2,q3,qd1,qd2,qd3,q_des1,q_des2,q_des3,qd_des1,qd_des2,qd_des3,\
                  qdd_des1,qdd_des2,qdd_des3,tau1,tau2,tau3,x,y,z,x_des,y_des,z_des,\
                  wake_latency_us,cycle_us,overruns,faults,flags,controller,setpoints_rejected,\
                  t_ns,cycle_cpu_us,traj_buffered";
        assert!(COLUMNS.join(",").starts_with(v2));
        use crate::format::fields::tests::{assert_every_field, distinct_sample};
        let want = distinct_sample();
        let values = row_values(want.t, &want.state);
        let mut text = String::new();
        format_row(&mut text, want.t, &want.state);
        let parsed: Vec<f64> = text
            .trim_end()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        assert_eq!(parsed, values, "the text is the numbers");
        // Each field read back from its columns.
        let mut got = Sample::default();
        let mut at = 0;
        for f in LAYOUT.fields() {
            let v = match (f.get)(&want) {
                Value::Int(_) => Value::Int(values[at] as u64),
                Value::Real(_) => Value::Real(values[at]),
                Value::Three(_) => Value::Three([values[at], values[at + 1], values[at + 2]]),
            };
            at += f.csv_columns().len();
            (f.set)(&mut got, v);
        }
        assert_eq!(at, COLUMNS.len());
        assert_every_field(&got, "csv");
    }

    #[test]
    fn header_names_are_matlab_identifiers() {
        for c in COLUMNS.iter() {
            assert!(c.chars().next().unwrap().is_ascii_alphabetic());
            assert!(c.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_'));
        }
        let mut unique = COLUMNS.to_vec();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), COLUMNS.len());
    }

    #[test]
    fn the_file_never_overwrites_and_counts_its_bytes() {
        let dir = std::env::temp_dir().join(format!("arm-logger-csv-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.csv");
        let mut w = CsvWriter::create(&path).unwrap();
        w.row(0.0, &sample());
        w.row(0.001, &sample());
        let before = w.bytes();
        w.flush().unwrap();
        assert_eq!(w.bytes(), before);
        w.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.len() as u64, before);
        assert_eq!(text.lines().count(), 3);
        assert!(
            CsvWriter::create(&path).is_err(),
            "an existing file is kept"
        );
        // Given up after a mark and more rows: back to the marked whole rows.
        let path = dir.join("b.csv");
        let mut w = CsvWriter::create(&path).unwrap();
        w.row(0.0, &sample());
        w.flush().unwrap();
        w.mark();
        w.row(0.001, &sample());
        w.flush().unwrap();
        w.row(0.002, &sample());
        w.abandon().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 2, "{text}");
        assert!(text.ends_with('\n'));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
