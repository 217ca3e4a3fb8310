//! Identification of the model's twelve parameters from logged motion
//! (`armctl identify`, `docs/identification.md`).
//!
//! The pipeline: a log's columns ([`extract`]: measured q, commanded τ, t, and where the log
//! has them seq, mode and faults) → contiguous valid segments → zero-phase filtering and
//! differentiation per segment ([`prepare`], [`filter`]) → least squares on the stacked
//! regressor of [`crate::model::regressor`] ([`estimate`]) → physical checks, and the
//! prediction error on validation logs. [`report`] turns the result into `[model]` values.

pub mod estimate;
pub mod filter;
pub mod report;

use crate::Joints;
use std::fmt;

pub use estimate::{identify, Identification, Options, Validation};

/// One instant: the state with its derivatives and the torque that produced them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Joint angles, rad.
    pub q: Joints,
    /// Joint speeds, rad/s.
    pub qd: Joints,
    /// Joint accelerations, rad/s².
    pub qdd: Joints,
    /// Joint torques, N·m.
    pub tau: Joints,
}

/// Rows of one log that follow each other without a gap, in the log's order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Segment {
    /// Time, s.
    pub t: Vec<f64>,
    /// Measured angles, rad.
    pub q: Vec<[f64; 3]>,
    /// Commanded torque, N·m, held over the period that starts at the row's time.
    pub tau: Vec<[f64; 3]>,
}

/// A log's valid segments and what was left out.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Extracted {
    /// The valid rows, in the log's order, split at every skipped row and every break.
    pub segments: Vec<Segment>,
    /// Rows in the log, valid or not.
    pub rows: usize,
    /// Rows with a fault bit set.
    pub faulted: usize,
    /// Rows in a mode other than hold, tracking or moving (no fault bit).
    pub other_mode: usize,
    /// Rows with a non-finite q or τ.
    pub non_finite: usize,
    /// Rows whose q is not a new measurement one period after the previous row's
    /// (`flags` has `SAMPLE_OFF_GRID`: a late serial frame and the one after it).
    pub off_grid: usize,
    /// Breaks in seq or time between valid rows.
    pub gaps: usize,
    /// Whether the log has `mode` and `faults` columns (arm-logger's; `armctl sim`'s has not).
    pub has_status: bool,
}

/// The columns a log needs.
pub const REQUIRED_COLUMNS: [&str; 7] = ["t", "q1", "q2", "q3", "tau1", "tau2", "tau3"];
/// Modes in which the daemon commands torque: hold, tracking, moving.
pub const ENABLED_MODES: [u32; 3] = [1, 2, 3];
/// Fewest usable samples (after trimming the filter's edges) over all training logs.
pub const MIN_SAMPLES: usize = 1000;
/// Default bound on the condition number of the column-scaled stacked regressor.
pub const DEFAULT_MAX_CONDITION: f64 = 1e4;

/// Why identification refused; every variant names what failed.
#[derive(Debug, Clone, PartialEq)]
pub enum IdentError {
    /// The log lacks one of [`REQUIRED_COLUMNS`].
    MissingColumn {
        /// The log, as named to [`extract`].
        file: String,
        /// The missing column.
        column: String,
    },
    /// No row of the log is usable.
    NothingValid {
        /// The log, as named to [`extract`].
        file: String,
        /// The rows skipped, counted by reason.
        detail: String,
    },
    /// Fewer training samples than [`Options::min_samples`] (and at least one per
    /// parameter) after filtering and trimming.
    TooShort {
        /// Samples available.
        usable: usize,
        /// Samples needed.
        min: usize,
    },
    /// The log's time column is unusable.
    BadTime {
        /// The log.
        file: String,
        /// What is wrong with the time.
        detail: String,
    },
    /// [`filter::Filter::new`] refused the segment's sampling rate or the cut-off.
    Filter(filter::FilterError),
    /// The data do not determine some parameters: a regressor column is zero, κ exceeds
    /// [`Options::max_condition`], or a mass or gravity parameter's standard deviation
    /// exceeds [`estimate::MAX_RELATIVE_STD`] of its value.
    NotExcited {
        /// The parameters concerned, as [`NAMES`](crate::model::regressor::NAMES) spells
        /// them.
        params: Vec<&'static str>,
        /// Which test failed, with its numbers.
        detail: String,
    },
    /// The estimate fails a check of [`estimate::check_consistency`]: which one, with the
    /// values.
    Inconsistent(String),
}

impl fmt::Display for IdentError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IdentError::MissingColumn { file, column } => {
                write!(f, "{file}: the log has no column `{column}`")
            }
            IdentError::NothingValid { file, detail } => {
                write!(f, "{file}: no usable rows ({detail})")
            }
            IdentError::TooShort { usable, min } => write!(
                f,
                "too short: {usable} usable samples after filtering and trimming, at least \
                 {min} are needed"
            ),
            IdentError::BadTime { file, detail } => write!(f, "{file}: {detail}"),
            IdentError::Filter(e) => write!(f, "{e}"),
            IdentError::NotExcited { params, detail } => {
                write!(f, "the data do not excite {}: {detail}", params.join(", "))
            }
            IdentError::Inconsistent(what) => {
                write!(f, "the estimate is not physically consistent: {what}")
            }
        }
    }
}

impl std::error::Error for IdentError {}

/// The valid rows of one log (header names and rows of numbers), split into segments at
/// every skipped row (faulted, not commanding torque, not finite, or flagged off the
/// sample grid where the log has `flags`) and every break in `seq` (when present) or in time (a step more than
/// 1.5 × the log's median step, or not forward).
pub fn extract(file: &str, header: &[String], rows: &[Vec<f64>]) -> Result<Extracted, IdentError> {
    let col = |name: &str| header.iter().position(|h| h == name);
    let mut idx = [0usize; 7];
    for (i, name) in REQUIRED_COLUMNS.iter().enumerate() {
        idx[i] = col(name).ok_or_else(|| IdentError::MissingColumn {
            file: file.to_string(),
            column: name.to_string(),
        })?;
    }
    let (mode, faults, seq) = (col("mode"), col("faults"), col("seq"));
    let flags = col("flags");
    let mut out = Extracted {
        rows: rows.len(),
        has_status: mode.is_some() && faults.is_some(),
        ..Extracted::default()
    };
    let steps: Vec<f64> = rows
        .windows(2)
        .map(|w| w[1][idx[0]] - w[0][idx[0]])
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    let median_dt = median(steps);
    let mut current = Segment::default();
    let mut last: Option<&Vec<f64>> = None;
    let close = |seg: &mut Segment, out: &mut Extracted| {
        if !seg.t.is_empty() {
            out.segments.push(std::mem::take(seg));
        }
    };
    for row in rows {
        let get = |i: usize| row[i];
        let bits = faults.map_or(0.0, get);
        let code = mode.map_or(1.0, get);
        let values: Vec<f64> = idx.iter().map(|&i| row[i]).collect();
        let skip = if bits != 0.0 {
            out.faulted += 1;
            true
        } else if !ENABLED_MODES.iter().any(|&m| f64::from(m) == code) {
            out.other_mode += 1;
            true
        } else if values.iter().any(|v| !v.is_finite()) {
            out.non_finite += 1;
            true
        } else if flags.is_some_and(|f| off_grid(row[f])) {
            // A repeated reading differentiates to a stop and the next one to a jump: one
            // such spike through the filter biases the inertias (measured on the serial
            // link: p1 5 % low from 83 late frames in 30 s).
            out.off_grid += 1;
            true
        } else {
            false
        };
        if skip {
            close(&mut current, &mut out);
            last = None;
            continue;
        }
        if let Some(prev) = last {
            let dt = row[idx[0]] - prev[idx[0]];
            let seq_break = seq.is_some_and(|s| row[s] - prev[s] != 1.0);
            let time_break = median_dt.is_none_or(|m| !(dt > 0.0 && dt <= 1.5 * m));
            if seq_break || time_break {
                out.gaps += 1;
                close(&mut current, &mut out);
            }
        }
        current.t.push(values[0]);
        current.q.push([values[1], values[2], values[3]]);
        current.tau.push([values[4], values[5], values[6]]);
        last = Some(row);
    }
    close(&mut current, &mut out);
    if out.segments.is_empty() {
        return Err(IdentError::NothingValid {
            file: file.to_string(),
            detail: format!(
                "{} rows: {} faulted, {} in a mode other than hold/tracking/moving, {} not \
                 finite, {} off the sample grid",
                out.rows, out.faulted, out.other_mode, out.non_finite, out.off_grid
            ),
        });
    }
    Ok(out)
}

/// Whether a `flags` value has `SAMPLE_OFF_GRID` (a log writes the u32 as a number).
fn off_grid(flags: f64) -> bool {
    flags.is_finite()
        && flags >= 0.0
        && (flags as u64) & u64::from(armd_ipc_types::flag::SAMPLE_OFF_GRID) != 0
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// The samples of one segment: q filtered with the zero-phase low-pass at `cutoff_hz`
/// ([`filter::Filter`]), θ̇ its central difference, θ̈ its second difference
/// `(x[k+1] − 2x[k] + x[k−1]) / dt²`; τ centred on the row's time (the mean of the torques
/// held before and after it, since each is held over the period that follows its row)
/// and filtered the same way; [`filter::Filter::trim`] samples dropped at each end. A
/// segment no longer than twice the trim gives nothing. The sampling step is the
/// segment's mean step.
pub fn prepare(seg: &Segment, cutoff_hz: f64) -> Result<Vec<Sample>, IdentError> {
    let n = seg.t.len();
    if n < 3 {
        return Ok(Vec::new());
    }
    let dt = (seg.t[n - 1] - seg.t[0]) / (n - 1) as f64;
    let filter = filter::Filter::new(1.0 / dt, cutoff_hz).map_err(IdentError::Filter)?;
    let trim = filter.trim();
    if n <= 2 * trim {
        return Ok(Vec::new());
    }
    let mut q = [Vec::new(), Vec::new(), Vec::new()];
    let mut qd = q.clone();
    let mut qdd = q.clone();
    let mut tau = q.clone();
    for j in 0..3 {
        let raw: Vec<f64> = seg.q.iter().map(|v| v[j]).collect();
        q[j] = filter.filtfilt(&raw);
        qd[j] = filter::derivative(&q[j], dt);
        qdd[j] = second_difference(&q[j], dt);
        let centred: Vec<f64> = (0..n)
            .map(|k| 0.5 * (seg.tau[k.saturating_sub(1)][j] + seg.tau[k][j]))
            .collect();
        tau[j] = filter.filtfilt(&centred);
    }
    let at = |v: &[Vec<f64>; 3], k: usize| Joints::new(v[0][k], v[1][k], v[2][k]);
    Ok((trim..n - trim)
        .map(|k| Sample {
            q: at(&q, k),
            qd: at(&qd, k),
            qdd: at(&qdd, k),
            tau: at(&tau, k),
        })
        .collect())
}

fn second_difference(x: &[f64], dt: f64) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|k| {
            let k = k.clamp(1, n - 2);
            (x[k + 1] - 2.0 * x[k] + x[k - 1]) / (dt * dt)
        })
        .collect()
}

#[cfg(test)]
mod tests;
