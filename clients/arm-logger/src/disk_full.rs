//! A full disk (or quota) is not the end of a recording: the logger counts what it cannot
//! write and tries again, and goes on in a new part once there is room.

use std::io;
use std::time::{Duration, Instant};

/// A full disk (or quota): the recording goes on without files until space returns.
pub fn is_disk_full(e: &io::Error) -> bool {
    matches!(e.raw_os_error(), Some(libc::ENOSPC | libc::EDQUOT))
        || matches!(
            e.kind(),
            io::ErrorKind::StorageFull | io::ErrorKind::QuotaExceeded
        )
}

/// The disk was found full at `since`; nothing is written until `next_try`.
struct Episode {
    since: Instant,
    next_try: Instant,
    unwritten: u64,
}

/// Whether the disk is full now, and since when: said once when found full and once when
/// there is room again, with the samples that could not be written in between.
#[derive(Default)]
pub(crate) struct DiskFull(Option<Episode>);

impl DiskFull {
    /// Samples that could not be written (`lost`) at a full disk; tried again after
    /// `retry`. True the first time of an episode.
    pub fn found(&mut self, lost: u64, e: &io::Error, retry: Duration) -> bool {
        let next_try = Instant::now() + retry;
        match &mut self.0 {
            Some(full) => {
                full.unwritten += lost;
                full.next_try = next_try;
                false
            }
            None => {
                eprintln!(
                    "arm-logger: the disk is full ({e}): samples are counted, not written, \
                     until there is room again; every file closed so far is intact"
                );
                self.0 = Some(Episode {
                    since: Instant::now(),
                    next_try,
                    unwritten: lost,
                });
                true
            }
        }
    }

    /// True (and the `n` samples counted) while the disk is full and no retry is due.
    pub fn skips(&mut self, n: u64) -> bool {
        match &mut self.0 {
            Some(full) if Instant::now() < full.next_try => {
                full.unwritten += n;
                true
            }
            _ => false,
        }
    }

    /// A write went through: the episode, if any, is over (recording goes on in `part`).
    pub fn written(&mut self, part: u32) {
        if let Some(full) = self.0.take() {
            eprintln!(
                "arm-logger: there is room on the disk again after {:.1} s: {} samples could \
                 not be written; recording goes on in part {part}",
                full.since.elapsed().as_secs_f64(),
                full.unwritten,
            );
        }
    }
}
