//! The Python example reads the live state with iceoryx2's own Python package, from the
//! documented layout alone. CI installs the package (`.ci/run` sets ARMD_REQUIRE_PYTHON=1
//! so that a missing package fails there); elsewhere the test says why it did nothing.

use armd_tests::daemon::Armd;
use armd_tests::{stderr, stdout};
use std::process::Command;

fn python_has_iceoryx2() -> bool {
    Command::new("python3")
        .args(["-c", "import iceoryx2"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

#[test]
fn python_example_reads_contiguous_state() {
    if !python_has_iceoryx2() {
        assert!(
            std::env::var_os("ARMD_REQUIRE_PYTHON").is_none(),
            "python3 cannot import iceoryx2: pip install -r clients/python/requirements.txt"
        );
        eprintln!("skipped: python3 has no iceoryx2 package (pip install -r clients/python/requirements.txt)");
        return;
    }
    let armd = Armd::start("python", &[]);
    let out = Command::new("python3")
        .args([
            "../clients/python/read_state.py",
            "--prefix",
            &armd.prefix,
            "--count",
            "200",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let lines: Vec<String> = stdout(&out).lines().map(str::to_string).collect();
    assert_eq!(lines.len(), 200);
    assert!(
        lines[0].contains("disabled") && lines[0].contains("tip +0.000 +0.000 -20.000"),
        "{}",
        lines[0]
    );
    assert!(!stderr(&out).contains("gap"), "{}", stderr(&out));
}
