//! The loop's clock: `CLOCK_MONOTONIC` time in nanoseconds, absolute-deadline sleeping, and a
//! fixed-period [`Ticker`] with an explicit overrun policy.
//!
//! Everything here is real-time safe: no allocation, no lock, and no system call other than
//! `clock_gettime` (served by the vDSO, no kernel entry) and `clock_nanosleep`.
//!
//! Why absolute deadlines: sleeping a relative period (`std::thread::sleep(1 ms)`) adds each
//! cycle's compute time and wake-up latency to the period, so a 1 kHz loop drifts to ~980 Hz.
//! Sleeping to `start + k·period` with `TIMER_ABSTIME` keeps the long-run rate exact and
//! makes each cycle's error a wake-up latency that does not accumulate.

use armd_core::cycle::Tick;

/// Nanoseconds per second.
const NS_PER_S: u64 = 1_000_000_000;

/// The current `CLOCK_MONOTONIC` time in nanoseconds: the wire's clock, defined once in
/// `armd_ipc_types::clock` (real-time safe: the vDSO, no allocation).
pub use armd_ipc_types::clock::monotonic_ns as now_ns;

/// CPU time this thread has used, ns (`CLOCK_THREAD_CPUTIME_ID`): what the thread itself
/// costs, apart from the time it was preempted. Real-time safe (no allocation, never
/// blocks), but a system call, not the vDSO: about 1.4 µs on the project's KVM guest with
/// its mitigations, against 30 ns for [`now_ns`]. The kernel counts it on its scheduler
/// clock, which on a VM may disagree with CLOCK_MONOTONIC by tens of µs now and then.
pub fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock exists on every Linux since 2.6.12.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until the absolute `CLOCK_MONOTONIC` time `deadline_ns` with
/// `clock_nanosleep(TIMER_ABSTIME)`; retries on `EINTR`; returns immediately if the deadline
/// has passed.
///
/// The kernel never wakes the thread before the deadline, so afterwards
/// `now_ns() >= deadline_ns`. A signal handler interrupts the sleep (`clock_nanosleep` is
/// never restarted by `SA_RESTART`); sleeping again to the same absolute time is the correct
/// retry, with no drift. Real-time safe: no allocation.
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / NS_PER_S) as libc::time_t,
        tv_nsec: (deadline_ns % NS_PER_S) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; the remainder pointer may be null with
        // TIMER_ABSTIME (it is not used for absolute sleeps).
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        // clock_nanosleep returns the error number itself, it does not set errno. The only
        // other errors (EINVAL for a bad timespec or clock) cannot happen with these inputs.
        if rc != libc::EINTR {
            return;
        }
    }
}

/// A fixed-period ticker on `CLOCK_MONOTONIC` with an explicit overrun policy.
///
/// Deadlines lie on the grid `start_ns + k·period_ns`, `k = 1, 2, …`.
///
/// # Overrun policy: skip, never catch up
///
/// When [`wait`](Ticker::wait) is entered after the next deadline has already passed (the
/// cycle overran, or the thread was preempted), every grid deadline that has passed is
/// skipped: it is counted in [`Tick::missed`] and the ticker sleeps to the first grid
/// deadline that is still in the future. The grid is never shifted, so the long-run rate
/// stays exact, and the loop never runs a burst of back-to-back cycles to make up lost ones:
/// the plant is never stepped twice in a row to catch up, and each cycle can take its time
/// step as `(missed + 1) · period`. A deadline counts as passed when `now > deadline`; one
/// reached exactly on time is served.
///
/// A late *wake-up* (the kernel or hypervisor handing the CPU back after the deadline) is
/// not a skip: that tick is returned with a large `latency_ns`, and skipping, if any,
/// happens at the next `wait`.
#[derive(Debug, Clone)]
pub struct Ticker {
    period_ns: u64,
    next_deadline_ns: u64,
}

impl Ticker {
    /// A ticker whose first deadline is `start_ns + period_ns`. `start_ns` is normally
    /// [`now_ns()`]; a start in the past is fine (the first `wait` skips what has passed).
    ///
    /// # Panics
    ///
    /// If `period_ns` is zero.
    pub fn new(period_ns: u64, start_ns: u64) -> Self {
        assert!(period_ns > 0, "Ticker period must be positive");
        Self {
            period_ns,
            next_deadline_ns: start_ns + period_ns,
        }
    }

    /// The period in nanoseconds.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The deadline the next [`wait`](Ticker::wait) sleeps to, unless it has passed by then
    /// (then a later grid deadline; see the overrun policy).
    pub fn next_deadline_ns(&self) -> u64 {
        self.next_deadline_ns
    }

    /// Sleeps until the next deadline and reports it. Real-time safe: two `clock_gettime`
    /// reads and one `clock_nanosleep`, no allocation.
    pub fn wait(&mut self) -> Tick {
        let missed = self.skip_passed(now_ns());
        let deadline_ns = self.next_deadline_ns;
        sleep_until_ns(deadline_ns);
        let woke_ns = now_ns();
        self.next_deadline_ns = deadline_ns + self.period_ns;
        Tick {
            deadline_ns,
            woke_ns,
            // The kernel does not wake early; saturate anyway rather than wrap.
            latency_ns: woke_ns.saturating_sub(deadline_ns),
            missed,
        }
    }

    /// The overrun policy: moves the next deadline past every grid deadline that is already
    /// behind `now_ns` and returns how many were skipped.
    fn skip_passed(&mut self, now_ns: u64) -> u64 {
        if now_ns <= self.next_deadline_ns {
            return 0;
        }
        let missed = (now_ns - self.next_deadline_ns).div_ceil(self.period_ns);
        self.next_deadline_ns += missed * self.period_ns;
        missed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn now_is_monotonic() {
        let a = now_ns();
        let b = now_ns();
        assert!(b >= a);
        assert!(a > 0);
    }

    #[test]
    fn sleep_until_never_wakes_early_and_returns_for_the_past() {
        let deadline = now_ns() + MS;
        sleep_until_ns(deadline);
        assert!(now_ns() >= deadline);
        // Past deadlines (including 0) return without sleeping forever.
        sleep_until_ns(0);
        sleep_until_ns(now_ns() - MS);
    }

    /// (a) Over 200 ticks at 1 ms, served deadlines lie exactly on the grid, each
    /// `(missed + 1)` periods after the previous one, and no wake-up is early.
    #[test]
    fn deadlines_stay_on_the_grid() {
        let period = MS;
        let start = now_ns();
        let mut ticker = Ticker::new(period, start);
        assert_eq!(ticker.period_ns(), period);
        assert_eq!(ticker.next_deadline_ns(), start + period);
        let mut prev = start;
        let mut grid_steps = 0;
        for _ in 0..200 {
            let t = ticker.wait();
            assert_eq!((t.deadline_ns - start) % period, 0, "{t:?} off the grid");
            assert_eq!(t.deadline_ns - prev, (t.missed + 1) * period, "{t:?}");
            assert!(t.woke_ns >= t.deadline_ns, "{t:?} woke early");
            assert_eq!(t.latency_ns, t.woke_ns - t.deadline_ns);
            assert_eq!(ticker.next_deadline_ns(), t.deadline_ns + period);
            grid_steps += t.missed + 1;
            prev = t.deadline_ns;
        }
        assert_eq!(prev, start + grid_steps * period);
    }

    /// (b) Sleeping 5.5 periods inside a cycle skips 5 deadlines and lands on the grid.
    /// The period is large (40 ms) so that the test only fails if the host stalls this
    /// thread for over 20 ms at exactly the wrong moment.
    #[test]
    fn overrun_skips_missed_deadlines() {
        let period = 40 * MS;
        let start = now_ns();
        let mut ticker = Ticker::new(period, start);
        let first = ticker.wait();
        // A cycle that takes 5.5 periods (from its deadline).
        sleep_until_ns(first.deadline_ns + 11 * period / 2);
        let next = ticker.wait();
        assert_eq!(next.missed, 5, "{first:?} then {next:?}");
        assert_eq!(next.deadline_ns, first.deadline_ns + 6 * period);
        assert_eq!((next.deadline_ns - start) % period, 0);
        assert!(next.woke_ns >= next.deadline_ns);
        // Back to normal afterwards: no catch-up burst.
        let after = ticker.wait();
        assert_eq!(
            after.deadline_ns,
            next.deadline_ns + period * (after.missed + 1)
        );
    }

    /// The skip arithmetic itself, with a fake clock.
    #[test]
    fn skip_policy_arithmetic() {
        let mut t = Ticker::new(10, 1000); // next = 1010
        assert_eq!(t.skip_passed(1000), 0);
        assert_eq!(t.skip_passed(1010), 0, "exactly on time is served");
        assert_eq!(t.next_deadline_ns(), 1010);
        assert_eq!(t.skip_passed(1011), 1);
        assert_eq!(t.next_deadline_ns(), 1020);
        assert_eq!(t.skip_passed(1075), 6); // 1020..=1070 passed
        assert_eq!(t.next_deadline_ns(), 1080);
        assert_eq!(t.skip_passed(1080), 0);
    }

    #[test]
    fn start_in_the_past_skips_to_the_future() {
        let period = MS;
        let start = now_ns() - 10 * period;
        let mut ticker = Ticker::new(period, start);
        let t = ticker.wait();
        assert!(t.missed >= 9, "{t:?}");
        assert_eq!((t.deadline_ns - start) % period, 0);
        assert_eq!(t.deadline_ns, start + (t.missed + 1) * period);
    }

    #[test]
    #[should_panic(expected = "period must be positive")]
    fn zero_period_panics() {
        let _ = Ticker::new(0, 0);
    }
}
