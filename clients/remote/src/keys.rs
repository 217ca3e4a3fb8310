//! The key expressions of one robot: everything lives under `armd/<robot>/`.

/// The top of every armd key expression.
pub const ROOT: &str = "armd";

/// A robot name that is not a single, plain key-expression chunk.
#[derive(Debug, thiserror::Error)]
#[error(
    "`{0}` is not a valid robot name: use 1 to 64 letters, digits, `-`, `_` or `.` \
     (it becomes one chunk of a Zenoh key expression)"
)]
pub struct BadRobotName(pub String);

/// The key expressions of one robot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    robot: String,
}

impl Keys {
    /// Refuses names that would add chunks or wildcards (`/`, `*`, `$`, `?`, `#`).
    pub fn new(robot: &str) -> Result<Self, BadRobotName> {
        let ok = !robot.is_empty()
            && robot.len() <= 64
            && robot
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
        if ok {
            Ok(Self {
                robot: robot.to_string(),
            })
        } else {
            Err(BadRobotName(robot.to_string()))
        }
    }

    /// The robot's name.
    pub fn robot(&self) -> &str {
        &self.robot
    }

    fn key(&self, leaf: &str) -> String {
        format!("{ROOT}/{}/{leaf}", self.robot)
    }

    /// Publications: every state sample (or decimated, `arm-zenoh --state-hz`).
    pub fn state(&self) -> String {
        self.key("state")
    }
    /// Publications: the daemon's events.
    pub fn events(&self) -> String {
        self.key("events")
    }
    /// Publications: the daemon's diagnostics.
    pub fn diagnostics(&self) -> String {
        self.key("diagnostics")
    }
    /// Queryable: one `Command` in the query's payload, one `Reply` back.
    pub fn command(&self) -> String {
        self.key("command")
    }
    /// Queryable: `get-status` only, whatever the query carries; open to every user.
    pub fn status(&self) -> String {
        self.key("status")
    }
    /// Queryable: an e-stop, whatever the query carries. A key of its own, so access
    /// control can give it to every user while `command` is for operators only.
    pub fn estop(&self) -> String {
        self.key("estop")
    }
    /// Subscribed by the bridge: `TrajectoryPoint`s for the daemon's buffer.
    pub fn trajectory(&self) -> String {
        self.key("trajectory")
    }
    /// Publications (text): what the bridge did with a ROS 2 trajectory (accepted, refused
    /// and why, done, failed).
    pub fn notices(&self) -> String {
        self.key("notices")
    }
    /// The bridge's liveliness token: present while it serves the robot.
    pub fn alive(&self) -> String {
        self.key("alive")
    }
    /// A remote client's liveliness token; `id` is its session's Zenoh id.
    pub fn client(&self, id: &str) -> String {
        self.key(&format!("clients/{id}"))
    }
    /// Every remote client's token.
    pub fn clients(&self) -> String {
        self.key("clients/*")
    }
}

/// The default robot name: this host's name, with anything a key chunk cannot hold
/// replaced by `-`.
pub fn default_robot() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    let name: String = host
        .trim()
        .chars()
        .take(64)
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '-'
            }
        })
        .collect();
    if name.is_empty() {
        "arm".to_string()
    } else {
        name
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_that_would_add_chunks_or_wildcards_are_refused() {
        for bad in [
            "",
            "a/b",
            "*",
            "a*",
            "$x",
            "a?",
            "a#",
            "a b",
            &"x".repeat(65),
        ] {
            let e = Keys::new(bad).unwrap_err().to_string();
            assert!(e.contains("not a valid robot name"), "{bad}: {e}");
        }
        let k = Keys::new("lab-arm_1.2").unwrap();
        assert_eq!(k.state(), "armd/lab-arm_1.2/state");
        assert_eq!(k.client("abc"), "armd/lab-arm_1.2/clients/abc");
        assert!(Keys::new(&default_robot()).is_ok());
    }
}
