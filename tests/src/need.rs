//! The one skip policy of the tests that need more than the workspace: root, a Python
//! package, a ROS 2 installation. Such a test asks [`require`] first and returns when told
//! to: where the need is not met it is skipped with one message form,
//! `skipped: <test>: needs <what> (<how to get it>)`, unless `ARMD_TEST_REQUIRE` asks for
//! the need, and then it fails with that message instead. `.ci/run` sets
//! `ARMD_TEST_REQUIRE=all`, so that nothing is skipped there.
//!
//! `ARMD_TEST_REQUIRE` is `all` or a comma-separated list of `root`, `python`, `ros2`.
//! The older `ARMD_REQUIRE_PYTHON=1` still requires `python` and `ros2`.

use std::process::Command;

/// The environment variable that turns a skip into a failure.
pub const VAR: &str = "ARMD_TEST_REQUIRE";

/// What a test needs beyond the workspace's own binaries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Need {
    /// An effective uid of 0: a private mount namespace, other users, negative nice values.
    Root,
    /// `python3` able to import `modules` (comma-separated, as `import` takes them),
    /// installed as `install` says.
    Python {
        /// The modules, e.g. `"zenoh, rosbags, xxhash"`.
        modules: &'static str,
        /// How to install them.
        install: &'static str,
    },
    /// A ROS 2 Jazzy with rclpy ([`crate::ros2::ros2_python`] says where it looks).
    Ros2,
}

/// The remote tests' independent decoders (tests/python/requirements.txt).
pub const PY_REMOTE: Need = Need::Python {
    modules: "zenoh, rosbags, xxhash",
    install: "pip install -r tests/python/requirements.txt",
};

/// The reference trajectory generator, Ruckig's own Python binding
/// (tests/python/requirements.txt), that the core's generator is checked against.
pub const PY_RUCKIG: Need = Need::Python {
    modules: "ruckig",
    install: "pip install -r tests/python/requirements.txt",
};

/// iceoryx2's Python package, for the Python examples (clients/python/requirements.txt).
pub const PY_ICEORYX2: Need = Need::Python {
    modules: "iceoryx2",
    install: "pip install -r clients/python/requirements.txt",
};

/// The MCAP project's readers (clients/python/requirements.txt).
pub const PY_MCAP: Need = Need::Python {
    modules: "mcap, mcap_ros2",
    install: "pip install -r clients/python/requirements.txt",
};

impl Need {
    /// Its name in `ARMD_TEST_REQUIRE`.
    pub fn name(self) -> &'static str {
        match self {
            Need::Root => "root",
            Need::Python { .. } => "python",
            Need::Ros2 => "ros2",
        }
    }

    /// What is needed and how to get it, for the skip or failure message.
    fn describe(self) -> String {
        match self {
            Need::Root => "root (run the tests as root, as .ci/run does)".to_string(),
            Need::Python { modules, install } => format!("python3 with {modules} ({install})"),
            Need::Ros2 => "ROS 2 Jazzy's rclpy (run tests/python/ros2-venv.sh)".to_string(),
        }
    }

    /// Whether this machine meets the need now.
    pub fn met(self) -> bool {
        match self {
            // SAFETY: geteuid has no preconditions.
            Need::Root => unsafe { libc::geteuid() == 0 },
            Need::Python { modules, .. } => Command::new("python3")
                .args(["-c", &format!("import {modules}")])
                .output()
                .is_ok_and(|o| o.status.success()),
            Need::Ros2 => crate::ros2::has_rclpy(&crate::ros2::python_path()),
        }
    }
}

/// Whether the calling test may run: `true` when `need` is met; when not, `false` after
/// the skip message, or a failure when `ARMD_TEST_REQUIRE` requires the need.
pub fn require(need: Need) -> bool {
    ask(need, test_name())
}

/// As [`require`], for a part of the calling test, named in the message: the part is
/// skipped and the rest of the test runs.
pub fn require_for(need: Need, part: &str) -> bool {
    ask(need, format!("{}, {part}", test_name()))
}

/// The test's name: libtest runs each test on a thread named after it.
fn test_name() -> String {
    std::thread::current().name().unwrap_or("test").to_string()
}

fn ask(need: Need, what: String) -> bool {
    let setting = std::env::var(VAR).ok();
    let legacy = std::env::var_os("ARMD_REQUIRE_PYTHON").is_some();
    decide(need, need.met(), &what, setting.as_deref(), legacy)
}

/// The policy itself, apart from the environment and the machine.
fn decide(need: Need, met: bool, what: &str, setting: Option<&str>, legacy: bool) -> bool {
    if met {
        return true;
    }
    let message = format!("{what}: needs {}", need.describe());
    assert!(
        !required(need, setting, legacy),
        "{message}, and {VAR}={} requires it",
        setting.unwrap_or("")
    );
    eprintln!("skipped: {message}");
    false
}

/// Whether `setting` (the value of `ARMD_TEST_REQUIRE`) or the older variable requires `need`.
fn required(need: Need, setting: Option<&str>, legacy: bool) -> bool {
    let listed = setting.is_some_and(|s| {
        s.split(',')
            .map(str::trim)
            .any(|n| n == "all" || n == need.name())
    });
    listed || (legacy && matches!(need, Need::Python { .. } | Need::Ros2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_met_need_runs_whatever_is_required() {
        assert!(decide(Need::Root, true, "t", Some("all"), true));
        assert!(decide(Need::Ros2, true, "t", None, false));
    }

    #[test]
    fn an_unmet_need_skips_unless_required() {
        assert!(!decide(Need::Root, false, "t", None, false));
        assert!(!decide(Need::Root, false, "t", Some("python,ros2"), true));
        assert!(!decide(PY_MCAP, false, "t", Some("root"), false));
    }

    #[test]
    fn the_setting_names_needs_or_all() {
        assert!(required(Need::Root, Some("all"), false));
        assert!(required(Need::Ros2, Some("root, ros2"), false));
        assert!(required(PY_REMOTE, Some("python"), false));
        assert!(!required(Need::Root, Some("python"), false));
        assert!(!required(Need::Root, Some(""), false));
    }

    #[test]
    fn the_older_variable_requires_python_and_ros2_only() {
        assert!(required(PY_ICEORYX2, None, true));
        assert!(required(Need::Ros2, None, true));
        assert!(!required(Need::Root, None, true));
    }

    #[test]
    #[should_panic(expected = "needs root")]
    fn an_unmet_required_need_fails() {
        decide(Need::Root, false, "t", Some("all"), false);
    }
}
