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
    /// replaces its connect endpoints.
    #[arg(long, value_name = "FILE", requires = "remote", global = true)]
    pub zenoh_config: Option<PathBuf>,
}

/// A session that could not be configured or opened.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The Zenoh configuration file cannot be read or parsed.
    #[error("cannot read the Zenoh configuration {path}: {detail}")]
    ConfigFile {
        /// The file.
        path: String,
        /// Why it cannot be read or parsed.
        detail: String,
    },
    /// A value Zenoh does not accept.
    #[error("`{value}` is not a valid {what}: {detail}")]
    Value {
        /// What the value is for.
        what: &'static str,
        /// The value.
        value: String,
        /// Zenoh's reason.
        detail: String,
    },
    /// Zenoh cannot open the session.
    #[error("cannot open a Zenoh session {how}: {detail}")]
    Open {
        /// Where to, or as what.
        how: String,
        /// Zenoh's reason.
        detail: String,
    },
    #[error(
        "{path} ({what}) is readable by other users (mode {mode:04o}): a secret must be \
         mode 0600 or 0400 (chmod 600 {path})"
    )]
    /// A secret file other users may read.
    Exposed {
        /// The file.
        path: String,
        /// What it holds.
        what: &'static str,
        /// Its mode bits.
        mode: u32,
    },
    /// A file named in the configuration that cannot be read.
    #[error("cannot read {path} ({what}): {detail}")]
    Missing {
        /// The file.
        path: String,
        /// What it should hold.
        what: &'static str,
        /// Why it cannot be read.
        detail: String,
    },
}

/// The configuration settings that name a file holding a secret.
const SECRET_FILES: [(&str, &str); 4] = [
    (
        "transport/auth/usrpwd/dictionary_file",
        "the users' passwords",
    ),
    ("transport/link/tls/listen_private_key", "a TLS private key"),
    (
        "transport/link/tls/connect_private_key",
        "a TLS private key",
    ),
    ("transport/auth/pubkey/private_key_file", "a private key"),
];

/// Refuses a configuration whose secrets others can read: the files it names for keys and
/// passwords, and `file` itself when it holds a password.
pub fn check_secrets(config: &Config, file: Option<&Path>) -> Result<(), SessionError> {
    use std::os::unix::fs::PermissionsExt;
    let named = |key: &str| {
        config
            .get_json(key)
            .ok()
            .and_then(|v| serde_json::from_str::<Option<String>>(&v).ok().flatten())
            .map(PathBuf::from)
    };
    let mut secrets: Vec<(PathBuf, &'static str)> = SECRET_FILES
        .iter()
        .filter_map(|(key, what)| named(key).map(|p| (p, *what)))
        .collect();
    if let Some(f) = file {
        if named("transport/auth/usrpwd/password").is_some() {
            secrets.push((f.to_path_buf(), "a configuration with a password"));
        }
    }
    for (path, what) in secrets {
        let meta = std::fs::metadata(&path).map_err(|e| SessionError::Missing {
            path: path.display().to_string(),
            what,
            detail: e.to_string(),
        })?;
        let mode = meta.permissions().mode() & 0o7777;
        if mode & 0o077 != 0 {
            return Err(SessionError::Exposed {
                path: path.display().to_string(),
                what,
                mode,
            });
        }
    }
    Ok(())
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
        None => Config::default(),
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
    // Without a file, exactly `listen` (none for a client): Zenoh's default peer would
    // listen on every interface. With one, `listen` replaces the file's list if given.
    if file.is_none() || !listen.is_empty() {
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
    match text.rfind(" at ") {
        Some(i) if text[i..].contains(".rs:") => text[..i].trim_end().to_string(),
        _ => text,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn a_secret_file_readable_by_others_is_named_with_its_mode() {
        let dir = std::env::temp_dir().join(format!("armd-remote-secrets-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let users = dir.join("users.txt");
        std::fs::write(&users, "operator:x\n").unwrap();
        let conf = dir.join("z.json5");
        std::fs::write(
            &conf,
            format!(
                r#"{{ transport: {{ auth: {{ usrpwd: {{ dictionary_file: "{}" }} }} }} }}"#,
                users.display()
            ),
        )
        .unwrap();
        let c = config(Role::Peer, &[], &[], Some(&conf)).unwrap();
        std::fs::set_permissions(&users, std::fs::Permissions::from_mode(0o640)).unwrap();
        let e = check_secrets(&c, Some(&conf)).unwrap_err().to_string();
        assert!(
            e.contains("users.txt (the users' passwords) is readable by other users (mode 0640)"),
            "{e}"
        );
        std::fs::set_permissions(&users, std::fs::Permissions::from_mode(0o600)).unwrap();
        check_secrets(&c, Some(&conf)).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
