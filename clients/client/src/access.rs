//! Why a node could not be created. iceoryx2 0.9.3 reports a node it may not create as
//! a bare `InternalError`; the usual cause is that its directory belongs to the daemon's
//! user and this process runs as another one (its files are owner-only: there is no other
//! access control). Saying so, with the user to run as, is what the operator needs.

use crate::ConnectError;
use iceoryx2::node::NodeCreationFailure;
use std::os::unix::fs::MetadataExt;

/// The error for a failed node creation: [`ConnectError::OtherUser`] when iceoryx2's root
/// directory belongs to another user, else the plain [`ConnectError::Node`].
pub(crate) fn explain(failure: NodeCreationFailure) -> ConnectError {
    let root = iceoryx2::config::Config::global_config()
        .global
        .root_path()
        .to_string();
    let Ok(meta) = std::fs::metadata(&root) else {
        return ConnectError::Node(failure.into());
    };
    let me = effective_uid();
    if me == Some(meta.uid()) || me == Some(0) {
        return ConnectError::Node(failure.into());
    }
    ConnectError::OtherUser {
        root,
        owner: user_name(meta.uid()),
        me: me.map_or_else(|| "another user".to_string(), user_name),
    }
}

/// This process's effective uid, from /proc (std has no call for it).
fn effective_uid() -> Option<u32> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("Uid:"))?;
    // Uid: real effective saved filesystem
    line.split_whitespace().nth(2)?.parse().ok()
}

/// The login name of `uid` from /etc/passwd, else `uid N`.
fn user_name(uid: u32) -> String {
    let passwd = std::fs::read_to_string("/etc/passwd").unwrap_or_default();
    passwd
        .lines()
        .filter_map(|l| {
            let mut f = l.split(':');
            let name = f.next()?;
            let id: u32 = f.nth(1)?.parse().ok()?;
            (id == uid).then(|| name.to_string())
        })
        .next()
        .unwrap_or_else(|| format!("uid {uid}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn root_is_named_and_this_process_is_found() {
        assert_eq!(user_name(0), "root");
        assert!(user_name(4_000_000_000).starts_with("uid "));
        assert!(effective_uid().is_some());
    }
}
