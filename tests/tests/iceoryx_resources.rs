//! What armd and its clients leave in iceoryx2's directory: nothing, once they have exited
//! normally. iceoryx2 keeps a directory per node under `<root>/nodes`; a build of armctl
//! from earlier in development left its directory behind, empty, on every call (12 000 had
//! piled up on the development machine, and every node creation lists them all: 13 MB of
//! heap in each daemon start). Here daemon and clients run in a directory whose
//! `config/iceoryx2.toml` (iceoryx2's per-project configuration) gives them a private root,
//! so no other test's nodes are counted.

use armd_tests::{bin, scratch_dir, stderr};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map(|d| {
            d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

#[test]
fn clients_and_daemon_leave_no_node_behind_in_iceoryx2s_directory() {
    let dir = scratch_dir("iox_resources");
    let root = dir.join("iox2");
    std::fs::create_dir_all(dir.join("config")).unwrap();
    std::fs::write(
        dir.join("config/iceoryx2.toml"),
        format!("[global]\nroot-path = \"{}/\"\n", root.display()),
    )
    .unwrap();
    let prefix = format!("t_iox_{}/", std::process::id());
    let armctl = |args: &[&str]| {
        Command::new(bin("armctl"))
            .args(args)
            .args(["--prefix", &prefix])
            .current_dir(&dir)
            .output()
            .unwrap()
    };
    let mut armd = Command::new(bin("armd"))
        .args([
            "--prefix",
            &prefix,
            "--priority",
            "0",
            "--cpu",
            "-1",
            "--no-mlock",
        ])
        .current_dir(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    while !armctl(&["status"]).status.success() {
        assert!(Instant::now() < deadline, "armd did not come up");
        std::thread::sleep(Duration::from_millis(50));
    }
    let nodes = root.join("nodes");
    let with_daemon = entries(&nodes);
    assert!(!with_daemon.is_empty(), "the private root is not in use");
    for args in [
        &["status"][..],
        &["enable"],
        &["status", "--json"],
        &["disable"],
    ] {
        let out = armctl(args);
        assert!(out.status.success(), "armctl {args:?}: {}", stderr(&out));
        assert_eq!(
            entries(&nodes),
            with_daemon,
            "armctl {args:?} left something in {}",
            nodes.display()
        );
    }
    armd_tests::signal(armd.id(), libc::SIGTERM);
    assert!(armd.wait().unwrap().success());
    assert_eq!(
        entries(&nodes),
        Vec::<String>::new(),
        "left after armd exited"
    );
}
