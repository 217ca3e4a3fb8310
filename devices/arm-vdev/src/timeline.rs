//! When the timed faults happen: the fault window (`--faults-after-s`, `--faults-for-s`),
//! garbage bursts and late holds within it, the stall, the flood and the close, each at an offset from
//! the start or (`--after-usr1`) from the first SIGUSR1, so a test can place them after its
//! own set-up whatever the machine's speed.

use crate::inject::Injector;
use std::sync::atomic::{AtomicBool, Ordering};

/// The command line's schedule: offsets in seconds, durations in ms.
pub struct Plan {
    pub after_usr1: bool,
    pub stall: Option<(f64, u64)>,
    pub flood: Option<(f64, u64)>,
    /// The amplifiers ignore ENABLE for this many ms, once.
    pub amps_off: Option<(f64, u64)>,
    pub close_after_s: Option<f64>,
    pub faults_after_s: f64,
    pub faults_for_s: Option<f64>,
    /// Per second.
    pub garbage_bursts: f64,
    /// Hold back sent frames for this many ms, once every this many seconds, within the
    /// fault window.
    pub late: Option<(u64, f64)>,
}

/// When the timed faults happen: offsets from the start, or (`--after-usr1`) from the
/// first SIGUSR1.
pub struct Timeline {
    origin: Option<u64>,
    stall: Option<(f64, u64)>,
    flood: Option<(f64, u64)>,
    amps_off: Option<(f64, u64)>,
    /// 0: not begun, 1: the amplifiers ignore ENABLE, 2: ended.
    amps_off_phase: u8,
    close_after_s: Option<f64>,
    faults_after_s: f64,
    faults_for_s: Option<f64>,
    /// 0: not begun, 1: active, 2: ended.
    faults_phase: u8,
    burst_every_ns: Option<u64>,
    next_burst_ns: u64,
    /// (hold, every), ns.
    late: Option<(u64, u64)>,
    next_late_ns: u64,
    /// The end of the hold under way (0: none).
    late_until_ns: u64,
}

impl Timeline {
    pub fn new(plan: Plan, start: u64) -> Self {
        Self {
            origin: (!plan.after_usr1).then_some(start),
            stall: plan.stall,
            flood: plan.flood,
            amps_off: plan.amps_off,
            amps_off_phase: 0,
            close_after_s: plan.close_after_s,
            faults_after_s: plan.faults_after_s,
            faults_for_s: plan.faults_for_s,
            faults_phase: 0,
            burst_every_ns: (plan.garbage_bursts > 0.0)
                .then(|| (1e9 / plan.garbage_bursts).max(1.0) as u64),
            next_burst_ns: 0,
            late: plan
                .late
                .map(|(ms, every_s)| (ms * 1_000_000, (every_s * 1e9).max(1.0) as u64)),
            next_late_ns: 0,
            late_until_ns: 0,
        }
    }

    pub fn usr1(&mut self, now: u64) {
        if self.origin.is_none() {
            self.origin = Some(now);
            event("usr1", now);
        }
    }

    fn due(&self, now: u64, after_s: f64) -> bool {
        self.origin
            .is_some_and(|o| now >= o + (after_s.max(0.0) * 1e9) as u64)
    }

    pub fn close_due(&self, now: u64) -> bool {
        self.close_after_s.is_some_and(|s| self.due(now, s))
    }

    pub fn stall_due(&mut self, now: u64) -> Option<u64> {
        let (after, ms) = self.stall?;
        self.due(now, after).then(|| {
            self.stall = None;
            ms
        })
    }

    /// Whether the amplifiers ignore ENABLE now (`--amps-off-ms`), with an event at each
    /// edge of the window.
    pub fn amps_off(&mut self, now: u64) -> bool {
        let Some((after, ms)) = self.amps_off else {
            return false;
        };
        let begun = self.due(now, after);
        let ended = self.due(now, after + ms as f64 / 1e3);
        let phase = u8::from(begun) + u8::from(begun && ended);
        if phase != self.amps_off_phase {
            event(
                if phase == 1 {
                    "amps_off_begin"
                } else {
                    "amps_off_end"
                },
                now,
            );
            self.amps_off_phase = phase;
        }
        phase == 1
    }

    pub fn flood_due(&mut self, now: u64) -> Option<u64> {
        let (after, ms) = self.flood?;
        self.due(now, after).then(|| {
            self.flood = None;
            ms
        })
    }

    /// Switches the injected faults on and off at the window's edges.
    pub fn faults(&mut self, now: u64, inj: &mut Injector) {
        let begun = self.due(now, self.faults_after_s);
        let ended = self
            .faults_for_s
            .is_some_and(|d| self.due(now, self.faults_after_s + d));
        let phase = u8::from(begun) + u8::from(begun && ended);
        if phase != self.faults_phase {
            if self.faults_phase == 0 {
                event("faults_begin", now);
            }
            if phase == 2 {
                event("faults_end", now);
            }
            self.faults_phase = phase;
        }
        inj.active = phase == 1;
    }

    pub fn burst_due(&mut self, now: u64) -> bool {
        let Some(every) = self.burst_every_ns else {
            return false;
        };
        if self.faults_phase != 1 || now < self.next_burst_ns {
            return false;
        }
        self.next_burst_ns = now + every;
        true
    }

    /// Whether sent frames are held back now: for the hold's length from the first moment
    /// of the fault window, and again every `--late-every-s`. A hold under way runs to its
    /// end even if the window closes meanwhile, so that every hold ends in a burst.
    pub fn holding(&mut self, now: u64) -> bool {
        let Some((hold, every)) = self.late else {
            return false;
        };
        if self.late_until_ns != 0 {
            if now < self.late_until_ns {
                return true;
            }
            self.late_until_ns = 0;
            return false;
        }
        if self.faults_phase != 1 || now < self.next_late_ns {
            return false;
        }
        self.late_until_ns = now + hold;
        self.next_late_ns = now + every;
        true
    }
}

/// Set when a line could not be written because the reader of stdout has gone away: the
/// device then stops as on SIGTERM (`main` checks [`stdout_closed`]), so that its link is
/// removed and its pty closed, and exits 0 without a message, as Unix tools do. Not by
/// SIGPIPE's default disposition: a process killed by a signal would leave its `--link`
/// behind. (Rust ignores SIGPIPE, so the closed reader comes back as `BrokenPipe` from
/// the write; the clients' `armd_client::out` does the same for them, but a device does
/// not link the client library for one line of it.)
static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);

pub fn stdout_closed() -> bool {
    STDOUT_CLOSED.load(Ordering::Relaxed)
}

/// One line on stdout (a closed reader is noted, see [`STDOUT_CLOSED`]).
pub fn line(text: std::fmt::Arguments) {
    use std::io::Write;
    // Stdout is line-buffered: the line is written (or fails) here, not later.
    match writeln!(std::io::stdout().lock(), "{text}") {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
            STDOUT_CLOSED.store(true, Ordering::Relaxed)
        }
        Err(e) => eprintln!("arm-vdev: cannot write to stdout: {e}"),
        Ok(()) => {}
    }
}

/// One JSON event line on stdout.
pub fn event(name: &str, t_ns: u64) {
    line(format_args!("{{\"event\":\"{name}\",\"t_ns\":{t_ns}}}"));
}

/// One JSON event line with a count.
pub fn event_n(name: &str, t_ns: u64, key: &str, n: u64) {
    line(format_args!(
        "{{\"event\":\"{name}\",\"t_ns\":{t_ns},\"{key}\":{n}}}"
    ));
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn late_holds_repeat_within_the_fault_window_and_each_runs_to_its_end() {
        let plan = Plan {
            after_usr1: false,
            stall: None,
            flood: None,
            amps_off: None,
            close_after_s: None,
            faults_after_s: 1.0,
            faults_for_s: Some(0.76),
            garbage_bursts: 0.0,
            late: Some((40, 0.25)),
        };
        let mut t = Timeline::new(plan, 0);
        let mut inj = Injector::new(1, 0.0, 0.0);
        let mut holding = |t: &mut Timeline, now: u64| {
            t.faults(now, &mut inj);
            t.holding(now)
        };
        // Nothing before the window opens.
        assert!(!holding(&mut t, 999 * MS));
        // A hold from the window's start, 40 ms long, then again 250 ms later.
        assert!(holding(&mut t, 1000 * MS));
        assert!(holding(&mut t, 1039 * MS));
        assert!(!holding(&mut t, 1040 * MS));
        assert!(!holding(&mut t, 1249 * MS));
        assert!(holding(&mut t, 1250 * MS));
        assert!(!holding(&mut t, 1290 * MS));
        // The last one starts before the window closes (at 1760 ms) and still runs to its
        // end, so that it ends in its burst; none starts after.
        assert!(holding(&mut t, 1750 * MS));
        assert!(holding(&mut t, 1770 * MS));
        assert!(!holding(&mut t, 1790 * MS));
        assert!(!holding(&mut t, 2000 * MS));
    }
}
