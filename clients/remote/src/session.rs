//! Opening a Zenoh session the way armd's documentation promises: explicit endpoints only,
//! multicast scouting off, nothing listened on or connected to that was not named.

use std::path::{Path, PathBuf};
use zenoh::{Config, Session, Wait};

/// The remote options shared by `armctl`, `arm-traj` and `arm-logger`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RemoteArgs {
    /// Reach armd through `arm-zenoh` at this Zenoh endpoint (e.g. tcp/127.0.0.1:7447)
    /// instead of shared memory on this machine.
    #[arg(long, value_name = "ENDPOINT", global = true)]
    pub remote: Option<String>,
    /// The robot's name under `armd/` (arm-zenoh's `--robot`; default this host's name).
    #[arg(long, value_name = "NAME", requires = "remote", global = true)]
    pub robot: Option<String>,
    /// A Zenoh JSON5 configuration (TLS, credentials) for the remote session; `--remote`
    /// is added to its connect endpoints.
    #[arg(long, value_name = "FILE", requires = "remote", global = true)]
    pub zenoh_config: Option<PathBuf>,
}

/// A session that could not be configured or opened.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error("cannot read the Zenoh configuration {path}: {detail}")]
    ConfigFile { path: String, detail: String },
    #[error("`{value}` is not a valid {what}: {detail}")]
    Value {
        what: &'static str,
        value: String,
        detail: String,
    },
    #[error("cannot open a Zenoh session {how}: {detail}")]
    Open { how: String, detail: String },
}

/// How a session is made: `peer` for the bridge (others connect to it), `client` for a
/// remote tool (it fails at once when nothing answers at the endpoint).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Listens and connects as configured (arm-zenoh).
    Peer,
    /// Connects only (armctl, arm-traj, arm-logger).
    Client,
}

/// The configuration: `file` if given, else Zenoh's defaults; then the role, multicast
/// scouting off, and the named endpoints added. Without `file` nothing is listened on but
/// `listen` (Zenoh's default peer would listen on every interface).
pub fn config(
    role: Role,
    listen: &[String],
    connect: &[String],
    file: Option<&Path>,
) -> Result<Config, SessionError> {
    let mut c = match file {
        Some(path) => Config::from_file(path).map_err(|e| SessionError::ConfigFile {
            path: path.display().to_string(),
            detail: message(&e),
        })?,
        None => {
            let mut c = Config::default();
            set(
                &mut c,
                "listen/endpoints",
                &json_list(listen),
                "listen endpoint",
            )?;
            c
        }
    };
    let mode = match role {
        Role::Peer => "\"peer\"",
        Role::Client => "\"client\"",
    };
    set(&mut c, "mode", mode, "mode")?;
    set(
        &mut c,
        "scouting/multicast/enabled",
        "false",
        "scouting setting",
    )?;
    if file.is_some() && !listen.is_empty() {
        set(
            &mut c,
            "listen/endpoints",
            &json_list(listen),
            "listen endpoint",
        )?;
    }
    if !connect.is_empty() {
        set(&mut c, "connect/endpoints", &json_list(connect), "endpoint")?;
    }
    Ok(c)
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| format!("{s:?}")).collect();
    format!("[{}]", quoted.join(","))
}

fn set(c: &mut Config, key: &str, value: &str, what: &'static str) -> Result<(), SessionError> {
    c.insert_json5(key, value).map_err(|e| SessionError::Value {
        what,
        value: value.to_string(),
        detail: message(&e),
    })
}

/// Opens the session; `how` says in an error what was tried ("to tcp/…").
pub fn open(config: Config, how: &str) -> Result<Session, SessionError> {
    zenoh::open(config).wait().map_err(|e| SessionError::Open {
        how: how.to_string(),
        detail: message(&e),
    })
}

/// A Zenoh error's text without the source location Zenoh appends (`… at /path/file.rs:N.`),
/// which names the build machine, not the problem.
pub fn message(e: &impl std::fmt::Display) -> String {
    let text = e.to_string();
    match text.rfind("  at ") {
        Some(i) => text[..i].trim_end().to_string(),
        None => text,
    }
}
