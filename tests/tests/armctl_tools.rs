//! `armctl step` on the live daemon, `armctl plot` on a recorded CSV, completions, the
//! help's and the man page's examples, and the serial link's counters in `status` and
//! `watch`.

use armd_tests::daemon::Armd;
use armd_tests::vdev::{one_at_a_time, serial_armd, Vdev};
use armd_tests::{run, scratch_dir, stderr, stdout};
use serde_json::Value;

#[test]
fn step_on_the_live_daemon_reports_the_tables_metrics() {
    let armd = Armd::start("step", &[]);
    let out = armd.armctl(
        "step",
        &[
            "--joint",
            "2",
            "--size",
            "0.3",
            "--from",
            "0,1.8,0.5",
            "--json",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let m: Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(m["joint"], 2);
    // The report's requirement for Kp = 60, Kd = 2: rise under 300 ms.
    let rise = m["rise_time_s"].as_f64().unwrap();
    assert!(rise > 0.0 && rise < 0.3, "{m}");
    assert_eq!(m["kp"], 60.0);
    assert!(
        m["overshoot_pct"].as_f64().is_some() && m["settling_time_s"].as_f64().is_some(),
        "{m}"
    );
    // Beyond daemon.max_step_rad the daemon refuses, naming the limit.
    let too_big = armd.armctl("step", &["--joint", "2", "--size", "0.9"]);
    assert_eq!(too_big.status.code(), Some(2));
    assert!(
        stderr(&too_big).contains("max_step_rad"),
        "{}",
        stderr(&too_big)
    );
}

#[test]
fn plot_draws_a_simulated_csv_and_refuses_a_broken_one() {
    let dir = scratch_dir("armctl-plot");
    let csv = dir.join("run.csv");
    let out = run(
        "armctl",
        &[
            "sim",
            "--controller",
            "pid-ff",
            "--traj",
            "circle",
            "--out",
            csv.to_str().unwrap(),
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    for (kind, file) in [
        ("xz", "xz.png"),
        ("joints", "joints.svg"),
        ("step", "step.png"),
    ] {
        let target = dir.join(file);
        let out = run(
            "armctl",
            &[
                "plot",
                csv.to_str().unwrap(),
                "--kind",
                kind,
                "-o",
                target.to_str().unwrap(),
            ],
        );
        assert!(out.status.success(), "{kind}: {}", stderr(&out));
        assert!(std::fs::metadata(&target).unwrap().len() > 1000);
    }
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "t,q1\n0,x\n").unwrap();
    let out = run(
        "armctl",
        &[
            "plot",
            bad.to_str().unwrap(),
            "-o",
            dir.join("b.png").to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("bad.csv:2"), "{}", stderr(&out));
}

#[test]
fn completions_and_man_page_are_generated() {
    let bash = run("armctl", &["completions", "bash"]);
    assert!(bash.status.success() && stdout(&bash).contains("armctl"));
    let man = run("armctl", &["man"]);
    assert!(man.status.success() && stdout(&man).contains(".TH armctl"));
}

/// The subcommands clap knows, from the "Commands:" section of `armctl help`.
fn subcommands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

/// The lines of the roff `page` from `.SH <name>` to the next section.
fn man_section<'a>(page: &'a str, name: &str) -> Vec<&'a str> {
    page.lines()
        .skip_while(|l| *l != format!(".SH {name}"))
        .skip(1)
        .take_while(|l| !l.starts_with(".SH "))
        .collect()
}

#[test]
fn help_and_man_page_give_every_subcommand_an_example() {
    let out = run("armctl", &["help"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let help = stdout(&out);
    let names = subcommands(&help);
    assert!(names.len() >= 20, "{names:?}\n{help}");
    // "  armctl <name> …  # what it does", one per subcommand.
    let examples: Vec<&str> = help
        .lines()
        .skip_while(|l| *l != "Examples:")
        .skip(1)
        .filter_map(|l| l.split("  # ").next())
        .map(str::trim)
        .filter(|l| l.starts_with("armctl "))
        .collect();
    let out = run("armctl", &["man"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let man = stdout(&out);
    let listed = man_section(&man, "SUBCOMMANDS").join("\n");
    let man_examples = man_section(&man, "EXAMPLES").join("\n");
    // roff writes a hyphen as \-.
    let roff = |s: &str| s.replace('-', "\\-");
    for name in &names {
        let example = examples
            .iter()
            .find(|e| e.split_whitespace().nth(1) == Some(name.as_str()))
            .unwrap_or_else(|| panic!("no example for `{name}` in armctl help:\n{help}"));
        assert!(
            listed.contains(&roff(&format!("armctl-{name}("))),
            "`{name}` not in the man page's SUBCOMMANDS:\n{listed}"
        );
        assert!(
            man_examples.contains(&roff(example)),
            "`{example}` not in the man page's EXAMPLES:\n{man_examples}"
        );
        // And `armctl help <name>` shows its own.
        if name != "help" {
            let own = stdout(&run("armctl", &["help", name]));
            assert!(own.contains(example), "armctl help {name}:\n{own}");
        }
    }
}

/// The link counters' keys in `armctl status --json` (`Diagnostics.link`).
const LINK_KEYS: [&str; 17] = [
    "sensor_frames",
    "crc_errors",
    "framing_errors",
    "seq_gaps",
    "late_frames",
    "timeouts",
    "reconnects",
    "tx_dropped",
    "torque_frames",
    "malformed",
    "stale_seq",
    "superseded",
    "unexpected",
    "stale_time",
    "stale_cycles",
    "device_rx_errors",
    "device_faults",
];

fn link_of(status_json: &str) -> serde_json::Map<String, Value> {
    let s: Value = serde_json::from_str(status_json).unwrap();
    let link = s["link"]
        .as_object()
        .unwrap_or_else(|| panic!("no link: {s}"));
    let mut keys: Vec<&str> = link.keys().map(String::as_str).collect();
    keys.sort_unstable();
    let mut want = LINK_KEYS.to_vec();
    want.sort_unstable();
    assert_eq!(keys, want, "{s}");
    assert!(link.values().all(Value::is_u64), "{s}");
    link.clone()
}

#[test]
fn status_shows_link_counters_all_zero_on_the_simulated_plant() {
    let armd = Armd::start("link_sim", &[]);
    let out = armd.armctl("status", &["--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let link = link_of(&stdout(&out));
    assert!(link.values().all(|v| v == 0), "{link:?}");
    let out = armd.armctl("status", &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stdout(&out).contains("link        up; 0 sensor frames, 0 CRC errors,"),
        "{}",
        stdout(&out)
    );
    // No link, so none in watch's lines.
    let out = armd.armctl("watch", &["--count", "3"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(!stdout(&out).contains("link"), "{}", stdout(&out));
}

#[test]
fn status_and_watch_show_the_serial_links_counters() {
    let _turn = one_at_a_time();
    let vdev = Vdev::start(&[]);
    let armd = serial_armd("link_serial", &vdev);
    let out = armd.armctl("status", &["--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let link = link_of(&stdout(&out));
    assert!(link["sensor_frames"].as_u64().unwrap() > 0, "{link:?}");
    // Every torque frame written is counted; on a working link one goes per sensor frame.
    assert!(link["torque_frames"].as_u64().unwrap() > 0, "{link:?}");
    let out = armd.armctl("status", &[]);
    let text = stdout(&out);
    assert!(
        text.lines()
            .any(|l| l.trim_start().starts_with(|c: char| c.is_ascii_digit())
                && l.contains(" torque frames sent, ")
                && !l.trim_start().starts_with("0 torque")),
        "no link detail line with torque frames:\n{text}"
    );
    let line = text
        .lines()
        .find(|l| l.starts_with("link "))
        .unwrap_or_else(|| panic!("no link line:\n{text}"));
    assert!(
        !line.starts_with("link        up; 0 sensor frames"),
        "{line}"
    );
    assert!(
        line.starts_with("link        up; "),
        "a working link: {line}"
    );
    // Diagnostics come at 10 Hz: by the last of 10 lines at 10 Hz watch has had some.
    let out = armd.armctl("watch", &["--count", "10", "--rate", "10"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let last = stdout(&out).lines().last().unwrap_or_default().to_string();
    let rx = last
        .split("  link rx ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|n| n.parse::<u64>().ok())
        .unwrap_or_else(|| panic!("no link counters: {last}"));
    assert!(rx > 0, "{last}");
    let out = armd.armctl("watch", &["--count", "10", "--rate", "10", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let last: Value = serde_json::from_str(stdout(&out).lines().last().unwrap()).unwrap();
    assert!(
        last["link"]["sensor_frames"].as_u64().unwrap() > 0,
        "{last}"
    );
}
