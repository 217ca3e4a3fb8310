//! Reading the logger's files back, for other programs: an MCAP file in any encoding and
//! compression the logger writes, as the rows of the CSV file it would have written beside
//! it (same columns, same values), so that a reader of CSV files reads MCAP files too.

use crate::csv::{row_values, COLUMNS};
use crate::format::{Encoding, TOPIC};
use armd_ipc_types::State;
use mcap::io::MessageReader;
use std::io::Read;

/// The first bytes of every MCAP file.
pub const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Whether `head` (the first bytes of a file) starts an MCAP file.
pub fn is_mcap(head: &[u8]) -> bool {
    head.starts_with(MCAP_MAGIC)
}

/// The column names of [`mcap_rows`]: those of the logger's CSV file.
pub fn columns() -> Vec<String> {
    COLUMNS.iter().map(|c| c.to_string()).collect()
}

/// Why an MCAP file gave no samples.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// Reading stopped before the first sample (the reason is said in the message too,
    /// for readers that show only the outermost error).
    #[error("not a readable MCAP file: {0}")]
    Unreadable(#[source] mcap::McapError),
    /// The file has no `/arm/state` message.
    #[error("no {TOPIC} messages")]
    NoSamples,
    /// The state channel is in an encoding this logger does not write.
    #[error("{TOPIC} is in the message encoding `{0}`, which this arm-logger does not read")]
    UnknownEncoding(String),
    /// A state message does not decode in its channel's encoding.
    #[error("a {TOPIC} message is not an armd state sample")]
    NotASample,
}

/// The samples of an MCAP file's `/arm/state` channel, `(t, state)`, read front to back
/// (a killed logger's file too: reading stops at its end, keeping what came before).
/// Fails on a file with no sample, saying why.
pub fn mcap_samples(source: impl Read) -> Result<Vec<(f64, State)>, ReadError> {
    let mut out = Vec::new();
    let mut error = None;
    for message in MessageReader::new(source) {
        let m = match message {
            Ok(m) => m,
            Err(e) => {
                error = Some(e);
                break;
            }
        };
        if m.channel.topic != TOPIC {
            continue;
        }
        let Some(enc) = Encoding::from_message_encoding(&m.channel.message_encoding) else {
            return Err(ReadError::UnknownEncoding(
                m.channel.message_encoding.clone(),
            ));
        };
        out.push(enc.decode(&m.data).ok_or(ReadError::NotASample)?);
    }
    if out.is_empty() {
        return Err(error.map_or(ReadError::NoSamples, ReadError::Unreadable));
    }
    Ok(out)
}

/// [`mcap_samples`] as rows of numbers in the order of [`columns`].
pub fn mcap_rows(source: impl Read) -> Result<Vec<Vec<f64>>, ReadError> {
    Ok(mcap_samples(source)?
        .iter()
        .map(|(t, s)| row_values(*t, s))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csv::format_row;
    use crate::mcap_out::{Info, McapWriter, Options};
    use mcap::Compression;

    /// The MCAP file's rows are the CSV file's rows, for every encoding.
    #[test]
    fn mcap_rows_are_the_csv_rows() {
        let dir = std::env::temp_dir().join(format!("arm-logger-read-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let samples: Vec<State> = (0..50u64)
            .map(|seq| State {
                seq,
                t_ns: 7_000_000_000 + seq * 1_000_000,
                q: [0.01 * seq as f64, 1.0 / 3.0, -2.5],
                q_des: [0.2, f64::NAN, 1e-7],
                tip_in: [13.5, -0.1, 8.25],
                wake_latency_ns: 12_345 + seq,
                cycle_ns: 20_001,
                cycle_cpu_ns: 9_999,
                overruns: seq / 10,
                mode: 2,
                controller: 5,
                faults: 0,
                flags: 3,
                traj_buffered: 100 - seq as u32,
                ..State::default()
            })
            .collect();
        for encoding in [Encoding::Json, Encoding::Cdr] {
            let path = dir.join(format!("{encoding:?}.mcap"));
            let options = Options {
                encoding,
                compression: Some(Compression::Lz4),
            };
            let mut w = McapWriter::create(&path, &Info::new(), options).unwrap();
            for (i, s) in samples.iter().enumerate() {
                w.write(i as f64 * 0.001, s).unwrap();
            }
            w.finish().unwrap();
            let rows = mcap_rows(std::fs::File::open(&path).unwrap()).unwrap();
            assert_eq!(rows.len(), samples.len());
            for (i, (row, s)) in rows.iter().zip(&samples).enumerate() {
                let mut text = String::new();
                format_row(&mut text, i as f64 * 0.001, s);
                let want: Vec<f64> = text
                    .trim_end()
                    .split(',')
                    .map(|v| v.parse().unwrap())
                    .collect();
                for (c, (a, b)) in row.iter().zip(&want).enumerate() {
                    // (serde_json's parser may be an ulp off: a JSON file's numbers are the
                    // shortest exact text, read back within 1e-15.)
                    assert!(
                        (a - b).abs() <= 1e-15 * b.abs().max(1.0) || (a.is_nan() && b.is_nan()),
                        "{encoding:?} row {i} {}: {a} vs {b}",
                        COLUMNS[c]
                    );
                }
            }
        }
        assert!(mcap_rows(&b"x,y\n1,2\n"[..])
            .unwrap_err()
            .to_string()
            .contains("not a readable MCAP"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
