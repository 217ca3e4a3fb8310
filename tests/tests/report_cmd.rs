//! `armctl report` end to end: it runs once (shared by the tests) into a scratch directory,
//! and each test checks what it wrote against what `armctl sim` gives for the command line
//! the report prints, run again here.

use armd_tests::{bin, col, read_csv, run, scratch_dir, stderr, stdout};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The report's directory and its report.md, on the shipped configuration.
fn report() -> &'static (PathBuf, String) {
    static REPORT: OnceLock<(PathBuf, String)> = OnceLock::new();
    REPORT.get_or_init(|| run_report("report", &[]))
}

/// `armctl report --out DIR` with `extra`, in a scratch directory of its own.
fn run_report(name: &str, extra: &[&str]) -> (PathBuf, String) {
    let dir = scratch_dir(name).join("out");
    let mut args = vec!["report", "--out", dir.to_str().unwrap()];
    args.extend_from_slice(extra);
    let out = run("armctl", &args);
    assert!(out.status.success(), "armctl {args:?}: {}", stderr(&out));
    let md = std::fs::read_to_string(dir.join("report.md")).expect("report.md");
    (dir, md)
}

/// Every `armctl sim …` line of the report, after the heading it stands under.
fn commands(md: &str) -> Vec<(String, Vec<String>)> {
    let mut found = Vec::new();
    let mut heading = String::new();
    let mut lines = md.lines();
    while let Some(line) = lines.next() {
        if let Some(h) = line.strip_prefix("### ") {
            heading = h.to_string();
        }
        if line == "```sh" {
            let cmd = lines.next().expect("a command line");
            let words: Vec<String> = cmd.split_whitespace().map(String::from).collect();
            assert_eq!(&words[..2], ["armctl", "sim"], "{cmd}");
            found.push((heading.clone(), words[1..].to_vec()));
        }
    }
    found
}

/// The value after `flag` in a command line.
fn flag<'a>(words: &'a [String], flag: &str) -> Option<&'a str> {
    let i = words.iter().position(|w| w == flag)?;
    words.get(i + 1).map(String::as_str)
}

/// `words` without the given flags and their values.
fn without(words: &[String], flags: &[&str]) -> Vec<String> {
    let mut kept = Vec::new();
    let mut it = words.iter();
    while let Some(w) = it.next() {
        if flags.contains(&w.as_str()) {
            it.next();
        } else {
            kept.push(w.clone());
        }
    }
    kept
}

/// `armctl` with `words` in `dir` (the report's lines name their files relative to it).
fn armctl_in(dir: &Path, words: &[String]) -> Output {
    Command::new(bin("armctl"))
        .args(words)
        .current_dir(dir)
        .output()
        .expect("spawn armctl")
}

/// The model's cells of Table 2.1's row `n` in report.md: rise (ms), overshoot (%) and
/// steady-state error (%), per joint.
fn model_cells(md: &str, n: usize) -> [[f64; 3]; 3] {
    let line = md
        .lines()
        .find(|l| l.starts_with(&format!("| {n} | ")))
        .unwrap_or_else(|| panic!("no row {n} in the step table"));
    let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
    let joints = |c: &str| -> [f64; 3] {
        let v: Vec<f64> = c.split(" / ").map(|x| x.parse().expect(c)).collect();
        [v[0], v[1], v[2]]
    };
    [joints(cells[5]), joints(cells[7]), joints(cells[9])]
}

/// Each of Table 2.1's rows in report.md equals `armctl sim --metrics --json` of the line it
/// prints.
fn assert_step_rows_equal_sim(dir: &Path, md: &str) {
    let steps: Vec<_> = commands(md)
        .into_iter()
        .filter(|(h, _)| h.starts_with("Table 2.1 row "))
        .collect();
    assert_eq!(steps.len(), 7, "seven rows of Table 2.1");
    for (n, (heading, words)) in steps.iter().enumerate() {
        let n = n + 1;
        assert!(
            heading.starts_with(&format!("Table 2.1 row {n}:")),
            "{heading}"
        );
        // The same settings; without its files, which the other tests are reading.
        let mut args = without(words, &["--out", "--plot"]);
        args.extend(["--metrics".into(), "--json".into()]);
        let out = armctl_in(dir, &args);
        assert!(out.status.success(), "{args:?}: {}", stderr(&out));
        let json: Value = serde_json::from_str(&stdout(&out)).expect("JSON");
        let cells = model_cells(md, n);
        for (j, m) in json["joints"].as_array().unwrap().iter().enumerate() {
            // The report prints rise in ms to 0.1, percentages to 0.01.
            for (k, (key, scale, half_digit)) in [
                ("rise_time_s", 1e3, 0.05),
                ("overshoot_pct", 1.0, 0.005),
                ("steady_state_error_pct", 1.0, 0.005),
            ]
            .into_iter()
            .enumerate()
            {
                let sim = m[key].as_f64().expect(key) * scale;
                assert!(
                    (sim - cells[k][j]).abs() <= half_digit + 1e-9,
                    "row {n} joint {} {key}: sim {sim}, report {}",
                    j + 1,
                    cells[k][j]
                );
            }
        }
    }
}

#[test]
fn the_step_rows_equal_armctl_sim_metrics_for_the_printed_command() {
    let (dir, md) = report();
    assert_step_rows_equal_sim(dir, md);
    // Independently of the simulator: the report's recommended PD (row 4) meets the
    // report's requirement on the model (rise < 300 ms, overshoot < 1 %), and the table's
    // measured values are the report's.
    let row4 = model_cells(md, 4);
    assert!(row4[0].iter().all(|r| *r < 300.0), "{row4:?}");
    assert!(row4[1].iter().all(|o| *o < 1.0), "{row4:?}");
    assert!(md.contains("| 4 | 60 | 2 | 0 | 220 |"), "row 4 as measured");
    assert!(md.contains("| 1 | 30 | 0 | 0 | 590 |"), "row 1 as measured");
}

#[test]
fn every_csv_starts_at_its_commands_start_pose() {
    let (dir, md) = report();
    let cmds = commands(md);
    assert_eq!(
        cmds.len(),
        2 + 7 + 3,
        "natural ×2, Table 2.1 ×7, cubic, circle, infinity"
    );
    let mut csvs = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "csv") {
            continue;
        }
        csvs += 1;
        let file = path.file_name().unwrap().to_str().unwrap();
        let (heading, words) = cmds
            .iter()
            .find(|(_, w)| flag(w, "--out") == Some(file))
            .unwrap_or_else(|| panic!("{file} is written by no command of report.md"));
        let q0: Vec<f64> = flag(words, "--q0")
            .unwrap_or_else(|| panic!("{heading}: no --q0"))
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        let (header, rows) = read_csv(&std::fs::read_to_string(&path).unwrap());
        let (t, q) = (col(&header, "t"), col(&header, "q1"));
        assert_eq!(rows[0][t], 0.0, "{file}");
        for j in 0..3 {
            assert!(
                (rows[0][q + j] - q0[j]).abs() < 1e-9,
                "{file}: first row q{} = {}, start pose {}",
                j + 1,
                rows[0][q + j],
                q0[j]
            );
        }
        let duration: f64 = flag(words, "--duration").unwrap().parse().unwrap();
        assert_eq!(rows.len(), (duration * 1000.0).round() as usize, "{file}");
    }
    assert_eq!(csvs, cmds.len(), "one CSV per experiment");
}

#[test]
fn report_md_names_each_figure_and_each_is_a_png() {
    let (dir, md) = report();
    let mut named = Vec::new();
    for part in md.split("](").skip(1) {
        let target = &part[..part.find(')').unwrap()];
        if target.ends_with(".png") {
            named.push(target.to_string());
        }
    }
    // Every experiment's figure, and the cubic's desired θ̇ (Fig. 3.1–3.3).
    assert_eq!(named.len(), 12 + 1, "{named:?}");
    for fig in &named {
        let bytes = std::fs::read(dir.join(fig)).unwrap_or_else(|e| panic!("{fig}: {e}"));
        assert!(
            bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{fig} is not a PNG"
        );
        assert!(bytes.len() > 10_000, "{fig}: {} bytes", bytes.len());
    }
    for fig in [
        "circle.png",
        "infinity.png",
        "cubic-velocity.png",
        "natural-down.png",
    ] {
        assert!(named.iter().any(|n| n == fig), "{fig} not in report.md");
    }
}

#[test]
fn a_raised_speed_limit_is_stated_and_the_shipped_one_faults() {
    let (dir, md) = report();
    let raised: Vec<_> = commands(md)
        .into_iter()
        .filter(|(_, w)| flag(w, "--config").is_some())
        .collect();
    assert!(!raised.is_empty(), "the undamped rows need a higher limit");
    let safety = &md[md.find("## Safety settings changed").unwrap()..md.find("## 1.").unwrap()];
    for (heading, words) in &raised {
        assert!(
            heading.contains("Kd 0"),
            "{heading}: only the undamped rows"
        );
        let file = flag(words, "--config").unwrap();
        assert!(
            safety.contains(heading.as_str()),
            "{heading} not in the safety section"
        );
        assert!(safety.contains(file), "{file} not in the safety section");
        let toml = std::fs::read_to_string(dir.join(file)).unwrap();
        assert!(toml.contains("[limits]\nqd_max_rad_s = ["), "{toml}");
        // Without the raised limit the same line faults on over-speed: the raise is needed.
        let shipped = without(words, &["--config", "--out", "--plot"]);
        let out = armctl_in(dir, &shipped);
        assert!(
            !out.status.success(),
            "{shipped:?} ran on the shipped limits"
        );
        assert!(stderr(&out).contains("over-speed"), "{}", stderr(&out));
    }
}

#[test]
fn an_unusable_out_directory_is_refused_by_name() {
    let dir = scratch_dir("report-bad-out");
    let file = dir.join("not-a-dir");
    std::fs::write(&file, "").unwrap();
    let target = file.join("report");
    let out = run("armctl", &["report", "--out", target.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains(&format!("--out {}", target.display())),
        "{}",
        stderr(&out)
    );
    assert!(!target.exists());
}

#[test]
fn a_given_configuration_runs_every_experiment_and_stays_under_a_raised_limit() {
    // A heavier arm with Coulomb friction, as `armctl identify --out` might give, and its
    // own pid-ff integral gain.
    let dir = scratch_dir("report-config");
    let config = dir.join("arm.toml");
    std::fs::write(
        &config,
        "[plant.truth]\np = [0.0330, 0.0141, 0.0084, 0.0900, 0.0350]\n\
         coulomb_friction_nm = [0.05, 0.05, 0.05]\n\n[controller]\nki = [5.0, 5.0, 5.0]\n",
    )
    .unwrap();
    let (out, md) = run_report("report-on-config", &["--config", config.to_str().unwrap()]);
    for (heading, words) in commands(&md) {
        let file = flag(&words, "--config").unwrap_or_else(|| panic!("{heading}: no --config"));
        if file.ends_with("-limits.toml") {
            // The raise keeps every other key of the given configuration.
            let toml = std::fs::read_to_string(out.join(file)).unwrap();
            assert!(
                toml.contains("coulomb_friction_nm = [0.05, 0.05, 0.05]"),
                "{toml}"
            );
            assert!(toml.contains("qd_max_rad_s = ["), "{toml}");
        } else {
            assert_eq!(Path::new(file), config.canonicalize().unwrap(), "{heading}");
        }
        if heading.starts_with("Cubic") {
            assert_eq!(flag(&words, "--ki"), Some("5"), "the configuration's gains");
        }
    }
    assert_step_rows_equal_sim(&out, &md);
    let (row4, shipped) = (model_cells(&md, 4), model_cells(&report().1, 4));
    assert_ne!(row4[2], shipped[2], "the heavier arm stops elsewhere");
}
