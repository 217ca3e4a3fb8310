//! `armctl identify`: the model's parameters from logged motion. The math is
//! `armd_core::ident`; this reads the logs, prints the result and writes the configuration.

use super::input_error;
use super::plot_csv::read_log;
use crate::cli::IdentifyArgs;
use crate::plot;
use anyhow::Context;
use armd_client::outln;
use armd_config::Config;
use armd_core::ident::report::{self, ModelValues};
use armd_core::ident::{self, estimate, Identification, Options, Sample};
use serde_json::{json, Value};
use std::io::Write;
use std::path::Path;

pub fn run(args: &IdentifyArgs) -> anyhow::Result<()> {
    let base = Base::read(args.config.as_deref())?;
    if let Some(out) = &args.out {
        if out.exists() && !args.force {
            return Err(input_error(format!(
                "{} exists: not overwritten (--force to replace it)",
                out.display()
            )));
        }
    }
    let train = samples(&args.logs, args.cutoff_hz)?;
    let check = if args.validate.is_empty() {
        None
    } else {
        Some(samples(&args.validate, args.cutoff_hz)?)
    };
    let opts = Options {
        g: base.cfg.model.g,
        max_condition: args.max_condition,
        ..Options::default()
    };
    let id = ident::identify(&train, check.as_deref(), &opts).map_err(input_error)?;
    for name in &id.zeroed {
        eprintln!("armctl identify: {name} is below 0 by less than max(3σ, 1e-6): written as 0");
    }
    report_result(args, &id)?;
    if let Some(path) = &args.out {
        let text = configuration(&id, &base.text, &base.name, &args.logs)?;
        write_new(path, &text, args.force)?;
        wrote(args, path)?;
    }
    if let Some(path) = &args.plot {
        let shown = check.as_deref().unwrap_or(&train);
        draw(path, shown, &id, opts.g).map_err(input_error)?;
        wrote(args, path)?;
    }
    Ok(())
}

/// The configuration the identified model goes into: `--config`'s file or the shipped
/// defaults, parsed, as text (to keep its comments in `--out`) and named for messages.
struct Base {
    cfg: Config,
    text: String,
    name: String,
}

impl Base {
    fn read(path: Option<&Path>) -> anyhow::Result<Self> {
        Ok(match path {
            Some(path) => Self {
                cfg: Config::from_file(path).map_err(input_error)?,
                text: std::fs::read_to_string(path)
                    .with_context(|| format!("cannot read {}", path.display()))?,
                name: path.display().to_string(),
            },
            None => Self {
                cfg: Config::default(),
                text: armd_config::DEFAULT_TOML.to_string(),
                name: "the shipped defaults".to_string(),
            },
        })
    }
}

/// The identified model on stdout: the table, or one JSON object with --json.
fn report_result(args: &IdentifyArgs, id: &Identification) -> anyhow::Result<()> {
    if args.json {
        outln!("{}", to_json(id))?;
    } else {
        let mut out = armd_client::out::stdout();
        out.write_all(report::table(id).as_bytes())?;
    }
    Ok(())
}

/// Says a file was written (not with --json, whose stdout is the one object).
fn wrote(args: &IdentifyArgs, path: &Path) -> anyhow::Result<()> {
    if !args.json {
        outln!("wrote {}", path.display())?;
    }
    Ok(())
}

/// Every usable sample of `logs`, with what was skipped said on stderr.
fn samples(logs: &[std::path::PathBuf], cutoff_hz: f64) -> anyhow::Result<Vec<Sample>> {
    let mut all = Vec::new();
    for path in logs {
        let name = path.display().to_string();
        let table = read_log(path)?;
        let x = ident::extract(&name, &table.header, &table.rows).map_err(input_error)?;
        let skipped = x.faulted + x.other_mode + x.non_finite + x.off_grid;
        if skipped > 0 || x.gaps > 0 {
            eprintln!(
                "armctl identify: {name}: skipped {skipped} of {} rows ({} faulted, {} in a mode \
                 other than hold/tracking/moving, {} not finite, {} off the sample grid); {} \
                 gaps in seq or time",
                x.rows, x.faulted, x.other_mode, x.non_finite, x.off_grid, x.gaps
            );
        }
        if !x.has_status {
            eprintln!(
                "armctl identify: {name}: no mode/faults columns (`armctl sim` output): every \
                 row is used"
            );
        }
        let before = all.len();
        let (mut short, segments) = (0, x.segments.len());
        for seg in &x.segments {
            let s = ident::prepare(seg, cutoff_hz).map_err(input_error)?;
            if s.is_empty() {
                short += 1;
            }
            all.extend(s);
        }
        if short > 0 {
            eprintln!(
                "armctl identify: {name}: {short} of {segments} segments are too short for the \
                 filter's trimmed edges and were dropped"
            );
        }
        if all.len() == before {
            return Err(input_error(format!(
                "{name}: no segment is long enough to filter (each needs more than twice the \
                 trimmed edge, 2·fs/fc samples)"
            )));
        }
    }
    Ok(all)
}

fn model_json(v: &ModelValues) -> Value {
    json!({
        "p": v.p,
        "j1_kg_m2": v.j1_kg_m2,
        "viscous_friction": v.viscous_friction,
        "coulomb_friction_nm": v.coulomb_friction_nm,
    })
}

fn to_json(id: &Identification) -> Value {
    let v = id.validation.as_ref();
    json!({
        "model": model_json(&ModelValues::of(&id.params)),
        "std": model_json(&ModelValues::of(&id.std)),
        "condition_number": id.condition_number,
        "fit_rms_nm": id.fit_rms_nm,
        "samples": id.samples,
        "validation_rms_nm": v.map(|v| v.rms_nm),
        "validation_rms_pct": v.map(|v| v.rms_pct),
    })
}

/// The base configuration's TOML with `[model]`'s p, j1_kg_m2, viscous_friction,
/// coulomb_friction_nm and `controller.ff_inertia` replaced; every other key as the base
/// has it. Checked by parsing it back as the daemon does.
fn configuration(
    id: &Identification,
    base_text: &str,
    base_name: &str,
    logs: &[std::path::PathBuf],
) -> anyhow::Result<String> {
    let v = ModelValues::of(&id.params);
    let mut doc: toml::Table = base_text
        .parse()
        .map_err(|e| input_error(format!("{base_name}: {e}")))?;
    let section = |doc: &mut toml::Table, name: &str| -> anyhow::Result<toml::Table> {
        match doc.remove(name) {
            None => Ok(toml::Table::new()),
            Some(toml::Value::Table(t)) => Ok(t),
            Some(_) => Err(input_error(format!("{base_name}: `{name}` is not a table"))),
        }
    };
    let floats = |xs: &[f64]| toml::Value::Array(xs.iter().map(|x| (*x).into()).collect());
    let mut model = section(&mut doc, "model")?;
    model.insert("p".into(), floats(&v.p));
    model.insert("j1_kg_m2".into(), v.j1_kg_m2.into());
    model.insert("viscous_friction".into(), floats(&v.viscous_friction));
    model.insert("coulomb_friction_nm".into(), floats(&v.coulomb_friction_nm));
    doc.insert("model".into(), model.into());
    let mut controller = section(&mut doc, "controller")?;
    controller.insert("ff_inertia".into(), floats(&v.ff_inertia()));
    doc.insert("controller".into(), controller.into());
    let names: Vec<String> = logs.iter().map(|p| p.display().to_string()).collect();
    let mut text = format!(
        "# armd configuration written by `armctl identify` from {}.\n\
         # [model] p, j1_kg_m2, viscous_friction, coulomb_friction_nm and controller.ff_inertia\n\
         # = [J1, p1, p2] are the identified values (condition number {:.3e}, fit RMS\n\
         # {:.3e} {:.3e} {:.3e} N·m); every other key is from {base_name}.\n\n",
        names.join(", "),
        id.condition_number,
        id.fit_rms_nm[0],
        id.fit_rms_nm[1],
        id.fit_rms_nm[2],
    );
    text.push_str(&toml::to_string(&doc).context("cannot write the configuration as TOML")?);
    Config::from_toml_str(&text, "the identified configuration").map_err(input_error)?;
    Ok(text)
}

/// Writes `text` to `path`: a new file, or over an existing one only with `force`.
fn write_new(path: &Path, text: &str, force: bool) -> anyhow::Result<()> {
    let mut options = std::fs::File::options();
    options.write(true);
    if force {
        options.create(true).truncate(true);
    } else {
        options.create_new(true);
    }
    let mut file = options.open(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::AlreadyExists {
            input_error(format!(
                "{} exists: not overwritten (--force to replace it)",
                path.display()
            ))
        } else {
            anyhow::Error::new(e).context(format!("cannot create {}", path.display()))
        }
    })?;
    file.write_all(text.as_bytes())
        .and_then(|()| file.sync_data())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Measured (filtered) and predicted torque, the samples end to end at the log's rate.
fn draw(path: &Path, samples: &[Sample], id: &Identification, g: f64) -> anyhow::Result<()> {
    let predicted = estimate::predict(samples, &id.params, g);
    // The samples of all segments end to end; 1 kHz assumed for the time axis.
    let t: Vec<f64> = (0..samples.len()).map(|k| k as f64 * 1e-3).collect();
    let measured: Vec<[f64; 3]> = samples.iter().map(|s| s.tau.into()).collect();
    let predicted: Vec<[f64; 3]> = predicted.iter().map(|p| (*p).into()).collect();
    plot::plot_torque(
        path,
        "identified model: measured and predicted torque",
        &t,
        &measured,
        &predicted,
    )
}
