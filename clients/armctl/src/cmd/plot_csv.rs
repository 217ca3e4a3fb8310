//! `armctl plot`: draws a CSV written by `arm-logger` or `armctl sim --out`, reading its
//! columns by name so both layouts work, or an MCAP file written by `arm-logger` (any
//! encoding and compression), read as the rows of the CSV file it holds the samples of.

use super::input_error;
use crate::cli::{PlotArgs, PlotKind};
use crate::plot;
use anyhow::Context;
use armd_client::outln;
use std::path::Path;

/// The columns of one CSV, by header name.
pub(super) struct Table {
    pub(super) header: Vec<String>,
    pub(super) rows: Vec<Vec<f64>>,
}

impl Table {
    fn parse(text: &str, origin: &str) -> anyhow::Result<Self> {
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .ok_or_else(|| input_error(format!("{origin}: empty file")))?
            .split(',')
            .map(|h| h.trim().to_string())
            .collect();
        let mut rows = Vec::new();
        for (n, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let row: Result<Vec<f64>, _> =
                line.split(',').map(|v| v.trim().parse::<f64>()).collect();
            let row =
                row.map_err(|_| input_error(format!("{origin}:{}: not a row of numbers", n + 2)))?;
            if row.len() != header.len() {
                return Err(input_error(format!(
                    "{origin}:{}: {} values for {} columns",
                    n + 2,
                    row.len(),
                    header.len()
                )));
            }
            rows.push(row);
        }
        if rows.is_empty() {
            return Err(input_error(format!("{origin}: no data rows")));
        }
        Ok(Self { header, rows })
    }

    fn column(&self, name: &str) -> anyhow::Result<Vec<f64>> {
        let i = self
            .header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| input_error(format!("the log has no column `{name}`")))?;
        Ok(self.rows.iter().map(|r| r[i]).collect())
    }

    fn triples(&self, prefix: &str) -> anyhow::Result<Vec<[f64; 3]>> {
        let c: Vec<Vec<f64>> = (1..=3)
            .map(|j| self.column(&format!("{prefix}{j}")))
            .collect::<Result<_, _>>()?;
        Ok((0..self.rows.len())
            .map(|i| [c[0][i], c[1][i], c[2][i]])
            .collect())
    }

    fn pairs(&self, a: &str, b: &str) -> anyhow::Result<Vec<(f64, f64)>> {
        Ok(self.column(a)?.into_iter().zip(self.column(b)?).collect())
    }
}

pub fn run(args: &PlotArgs) -> anyhow::Result<()> {
    let title = args
        .csv
        .file_stem()
        .map_or("log".into(), |s| s.to_string_lossy().into_owned());
    plot_file(&args.csv, args.kind, &args.out, &title)?;
    outln!("wrote {}", args.out.display())?;
    Ok(())
}

/// Reads a log: an MCAP file by its magic bytes, anything else as CSV text.
pub(super) fn read_log(path: &Path) -> anyhow::Result<Table> {
    let origin = path.display().to_string();
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {origin}"))?;
    if arm_logger::read::is_mcap(&bytes) {
        let rows = arm_logger::read::mcap_rows(&bytes[..])
            .map_err(|e| input_error(format!("{origin}: {e}")))?;
        return Ok(Table {
            header: arm_logger::read::columns(),
            rows,
        });
    }
    let text = String::from_utf8(bytes)
        .map_err(|_| input_error(format!("{origin}: neither an MCAP file nor CSV text")))?;
    Table::parse(&text, &origin)
}

/// Draws the log `csv` (CSV or MCAP) as `kind` into `out` (.png or .svg).
pub fn plot_file(csv: &Path, kind: PlotKind, out: &Path, title: &str) -> anyhow::Result<()> {
    let table = read_log(csv)?;
    let drawn = match kind {
        PlotKind::Xz => plot::plot_xz(
            out,
            title,
            &table.pairs("x_des", "z_des")?,
            &table.pairs("x", "z")?,
        ),
        kind => {
            let t = table.column("t")?;
            let (q, qd) = (table.triples("q")?, table.triples("q_des")?);
            if kind == PlotKind::Step {
                plot::plot_step(out, title, &t, &q, &qd)
            } else {
                plot::plot_joints(out, title, &t, &q, &qd)
            }
        }
    };
    drawn.map_err(input_error)
}
