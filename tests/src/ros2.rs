//! A real ROS 2 Jazzy (rclpy on rmw_fastrtps_cpp, from the wheels that
//! `tests/python/ros2-venv.sh` installs into `.venv-ros2/`) against `arm-ros2`, each test on
//! its own ROS_DOMAIN_ID with discovery on this machine only.

use crate::bin;
use crate::need::{require, Need};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

/// The python that has ROS 2: `$ARMD_ROS2_PYTHON`, else the venv's.
pub fn python_path() -> PathBuf {
    let venv = concat!(env!("CARGO_MANIFEST_DIR"), "/../.venv-ros2/bin/python");
    std::env::var_os("ARMD_ROS2_PYTHON").map_or_else(|| PathBuf::from(venv), PathBuf::from)
}

/// Whether `python` imports rclpy and the interfaces the tests use.
pub fn has_rclpy(python: &Path) -> bool {
    let import = "import rclpy, sensor_msgs.msg, std_srvs.srv, tf2_msgs.msg, control_msgs.action";
    with_interfaces(Command::new(python).args(["-c", import]), python)
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The python with ROS 2 ([`python_path`]), or `None` when the test is to be skipped
/// ([`crate::need`]'s policy for [`Need::Ros2`]).
pub fn ros2_python() -> Option<PathBuf> {
    require(Need::Ros2).then(python_path)
}

/// `cmd` with the generated interfaces (`<venv>/interfaces`, beside `python`'s `bin/`) on
/// its paths, as a sourced ROS 2 workspace would have them.
fn with_interfaces<'a>(cmd: &'a mut Command, python: &Path) -> &'a mut Command {
    let venv = python.parent().and_then(|b| b.parent()).unwrap_or(python);
    let i = venv.join("interfaces");
    cmd.env("PYTHONPATH", i.join("lib/python3.11/site-packages"))
        .env("LD_LIBRARY_PATH", i.join("lib"))
        .env(
            "AMENT_PREFIX_PATH",
            format!("{}:{}", i.display(), venv.display()),
        )
}

/// Keeps DDS on loopback: the machine's other interfaces see no multicast from a test.
pub const LOCALHOST: (&str, &str) = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");

/// A domain for test number `n` of this process, apart from other test processes.
pub fn domain(n: u32) -> String {
    (100 + (std::process::id() * 4 + n) % 120).to_string()
}

/// A running `arm-ros2`, killed when dropped.
pub struct Node {
    child: Child,
}

impl Node {
    /// Starts `arm-ros2` for the daemon on `prefix`, on ROS domain `domain`, loopback only.
    pub fn start(prefix: &str, domain: &str, extra: &[&str]) -> Node {
        let child = Command::new(bin("arm-ros2"))
            .args(["--prefix", prefix])
            .args(extra)
            .env("ROS_DOMAIN_ID", domain)
            .env(LOCALHOST.0, LOCALHOST.1)
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn arm-ros2");
        Node { child }
    }

    /// Whether it still runs.
    pub fn alive(&mut self) -> bool {
        self.child.try_wait().ok().flatten().is_none()
    }
}

impl Drop for Node {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Runs `tests/python/<script>` with `args` on `domain`.
pub fn rclpy(python: &Path, script: &str, domain: &str, args: &[&str]) -> Output {
    let path = format!("{}/python/{script}", env!("CARGO_MANIFEST_DIR"));
    with_interfaces(&mut Command::new(python), python)
        .arg(path)
        .args(args)
        .env("ROS_DOMAIN_ID", domain)
        .env(LOCALHOST.0, LOCALHOST.1)
        .output()
        .expect("spawn python")
}

/// Whether any interface but loopback has joined the DDS discovery group 239.255.0.1
/// (/proc/net/igmp lists groups as little-endian hex under each device).
pub fn dds_multicast_off_loopback() -> Vec<String> {
    let igmp = std::fs::read_to_string("/proc/net/igmp").unwrap_or_default();
    let mut device = String::new();
    let mut joined = Vec::new();
    for line in igmp.lines().skip(1) {
        if !line.starts_with(char::is_whitespace) {
            device = line
                .split_whitespace()
                .nth(1)
                .unwrap_or_default()
                .to_string();
        } else if line.split_whitespace().next() == Some("0100FFEF") && device != "lo" {
            joined.push(device.clone());
        }
    }
    joined
}
