//! `armctl demo`, the README's main job, end to end: it starts its own armd, tracks the
//! circle and the figure-eight with pid-ff and ctc, records and plots them, and stops.

use armd_tests::{run, scratch_dir, stderr, stdout};

#[test]
fn demo_records_plots_and_reports_every_run() {
    let dir = scratch_dir("demo");
    let prefix = format!("t_demo_{}/", std::process::id());
    let out = run(
        "armctl",
        &["demo", "--prefix", &prefix, "--out", dir.to_str().unwrap()],
    );
    assert!(out.status.success(), "{}\n{}", stdout(&out), stderr(&out));
    let text = stdout(&out);
    assert!(
        text.contains("started armd") && text.contains("stopped the armd"),
        "{text}"
    );
    for controller in ["pid-ff", "ctc"] {
        for traj in ["circle", "infinity"] {
            let row = text
                .lines()
                .find(|l| l.starts_with(controller) && l.contains(traj))
                .unwrap_or_else(|| panic!("no row for {traj} {controller}: {text}"));
            let rms: f64 = row.split_whitespace().nth(2).unwrap().parse().unwrap();
            // Tracking within a tenth of an inch RMS; computed torque much closer.
            assert!(rms < if controller == "ctc" { 0.01 } else { 0.1 }, "{row}");
            assert!(row.trim_end().ends_with(" 0"), "no lost samples: {row}");
            let png = std::fs::read(dir.join(format!("{traj}-{controller}.png"))).unwrap();
            assert!(png.starts_with(b"\x89PNG"));
            let base = format!("{traj}-{controller}-001-001");
            assert!(
                dir.join(format!("{base}.csv")).exists()
                    && dir.join(format!("{base}.mcap")).exists()
            );
        }
    }
}
