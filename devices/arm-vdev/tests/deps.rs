//! A device depends on the core and the real-time setup, never on the daemon or the client
//! library (and so never on iceoryx2): `cargo tree` of this package says so.

use std::process::Command;

#[test]
fn the_device_links_neither_the_daemon_nor_the_client_nor_iceoryx2() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["tree", "-p", "arm-vdev", "-e", "normal", "--prefix", "none"])
        .args(["--offline", "--manifest-path"])
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"))
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tree = String::from_utf8(out.stdout).unwrap();
    let names: Vec<&str> = tree
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert!(names.contains(&"armd-core"), "{tree}");
    for banned in ["armd", "armd-client", "iceoryx2"] {
        assert!(
            !names.contains(&banned),
            "arm-vdev depends on {banned}:\n{tree}"
        );
    }
}
