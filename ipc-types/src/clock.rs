//! The clock of every time on the wire (`State.t_ns`, `TrajectoryPoint.t_ns`, `Event.t_ns`):
//! `CLOCK_MONOTONIC` in nanoseconds. The daemon's loop and its clients read it here, so
//! there is one definition of what a stamp means.

/// The current `CLOCK_MONOTONIC` time in nanoseconds (since an unspecified point, usually
/// boot; never goes backwards, unaffected by changes of the system clock).
///
/// Real-time safe: `clock_gettime` through the vDSO, no allocation, no lock; the daemon's
/// cycle reads its deadlines with it.
#[inline]
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec. CLOCK_MONOTONIC always exists on Linux,
    // so the call cannot fail (and `ts` would stay zero if it somehow did).
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    // Monotonic time is non-negative; the casts cannot lose anything.
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

#[cfg(test)]
mod tests {
    #[test]
    fn monotonic_time_is_the_clock_std_instant_reads() {
        // Instant is CLOCK_MONOTONIC too: the span between two reads lies inside the span
        // of two Instants taken around them, and covers the sleep between them.
        let t0 = std::time::Instant::now();
        let a = super::monotonic_ns();
        std::thread::sleep(std::time::Duration::from_millis(2));
        let b = super::monotonic_ns();
        let outer = t0.elapsed().as_nanos() as u64;
        assert!(b - a >= 2_000_000, "{} ns", b - a);
        assert!(b - a <= outer, "{} ns inside {outer} ns", b - a);
    }
}
