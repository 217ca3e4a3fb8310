//! A workaround for iceoryx2 0.9.3: opening a shared-memory file of size zero waits forever
//! (`posix_shared_memory.rs`: the `MappingSizeIsZero` arm of the open loop never checks its
//! timeout). Such a file is left when a process is SIGKILLed between creating a
//! connection's shared memory and sizing it; the next process that cleans up the dead
//! node's ports (every node creation and every node drop does) then hangs. Seen in the
//! fifty-client churn test (`tests/tests/faults_lifecycle.rs`), with the test's own node
//! drop stuck in `remove_receiver_port_from_all_connections`.
//!
//! A live process keeps a file at size zero only for the microseconds between `shm_open`
//! and `ftruncate`, so a zero-size iceoryx2 file older than a second is torn and removed.

use std::time::{Duration, SystemTime};

/// How old a zero-size file must be to count as torn.
const TORN_AFTER: Duration = Duration::from_secs(1);

/// Removes zero-size iceoryx2 shared-memory files older than a second from `/dev/shm`;
/// returns how many. Call before creating or dropping an iceoryx2 node.
pub fn remove_torn_shared_memory() -> usize {
    let Ok(dir) = std::fs::read_dir("/dev/shm") else {
        return 0;
    };
    let now = SystemTime::now();
    dir.flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("iox2_"))
        .filter(|e| {
            e.metadata().is_ok_and(|m| {
                m.is_file()
                    && m.len() == 0
                    && m.modified()
                        .ok()
                        .and_then(|t| now.duration_since(t).ok())
                        .is_some_and(|age| age > TORN_AFTER)
            })
        })
        .filter(|e| std::fs::remove_file(e.path()).is_ok())
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_old_empty_iceoryx2_files_are_removed() {
        let tag = format!("iox2_torn_test_{}", std::process::id());
        let old = std::path::PathBuf::from(format!("/dev/shm/{tag}_old"));
        let fresh = std::path::PathBuf::from(format!("/dev/shm/{tag}_fresh"));
        let full = std::path::PathBuf::from(format!("/dev/shm/{tag}_full"));
        if std::fs::write(&old, b"").is_err() {
            return; // no /dev/shm here
        }
        std::fs::write(&full, b"x").unwrap();
        let past = SystemTime::now() - Duration::from_secs(5);
        for p in [&old, &full] {
            std::fs::File::options()
                .write(true)
                .open(p)
                .unwrap()
                .set_modified(past)
                .unwrap();
        }
        std::fs::write(&fresh, b"").unwrap();
        assert!(remove_torn_shared_memory() >= 1);
        assert!(!old.exists(), "an old empty file is torn");
        assert!(fresh.exists() && full.exists());
        let _ = std::fs::remove_file(&fresh);
        let _ = std::fs::remove_file(&full);
    }
}
