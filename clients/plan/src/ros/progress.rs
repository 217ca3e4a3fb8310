//! How a trajectory sent into the daemon's buffer fares, told from the daemon's state: it
//! starts (the daemon tracking), ends (holding from its end on), or is left early (a fault,
//! an e-stop, a disable; holding before its end: a point refused, control taken).

use armd_client::mode_text;
use armd_ipc_types::{Mode, State};

/// How long the daemon may take to start following a trajectory sent.
const START_NS: u64 = 200_000_000;

/// Where a trajectory sent stands, from the state stream.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// Not started yet, or under way (or tracking past its end, settling).
    Running,
    /// Holding at its end.
    Done,
    /// The daemon left it, for the reason given.
    Left(String),
}

/// Follows one trajectory sent in the state stream ([`Following::step`]).
#[derive(Debug, Clone)]
pub struct Following {
    sent_ns: u64,
    end_ns: u64,
    started: bool,
}

impl Following {
    /// A trajectory sent at `sent_ns` whose last point is due at `end_ns` (daemon time).
    pub fn new(sent_ns: u64, end_ns: u64) -> Self {
        Self {
            sent_ns,
            end_ns,
            started: false,
        }
    }

    /// Whether the daemon has been seen following it.
    pub fn started(&self) -> bool {
        self.started
    }

    /// When its last point is due (daemon time).
    pub fn end_ns(&self) -> u64 {
        self.end_ns
    }

    /// Where the trajectory stands after the state `s`.
    pub fn step(&mut self, s: &State) -> Progress {
        let tracking = s.mode == Mode::Tracking as u32;
        let holding = s.mode == Mode::Hold as u32;
        if !tracking && !holding {
            return Progress::Left(format!("armd went {} during the goal", mode_text(s.mode)));
        }
        if !self.started {
            if tracking {
                self.started = true;
            } else if s.t_ns > self.sent_ns + START_NS {
                return Progress::Left(
                    "armd did not take the trajectory: it refused a point (armctl status \
                     shows why)"
                        .into(),
                );
            }
            return Progress::Running;
        }
        match (holding, s.t_ns >= self.end_ns) {
            (false, _) => Progress::Running,
            (true, true) => Progress::Done,
            (true, false) => Progress::Left(format!(
                "armd stopped following the trajectory {:.3} s before its end (a point \
                 refused, or control taken: armctl status shows which)",
                (self.end_ns - s.t_ns) as f64 * 1e-9
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(ms: u64, mode: Mode) -> State {
        State {
            t_ns: ms * 1_000_000,
            mode: mode as u32,
            ..State::default()
        }
    }

    #[test]
    fn a_trajectory_starts_runs_past_its_end_while_settling_and_is_done_holding() {
        // Sent at 1 s, due to end at 2 s; the newest state before the points arrived holds.
        let mut f = Following::new(1_000_000_000, 2_000_000_000);
        assert_eq!(f.step(&at(1000, Mode::Hold)), Progress::Running);
        assert!(!f.started());
        assert_eq!(f.step(&at(1001, Mode::Tracking)), Progress::Running);
        assert_eq!(f.step(&at(2001, Mode::Tracking)), Progress::Running);
        assert_eq!(f.step(&at(2002, Mode::Hold)), Progress::Done);
        // Holding before the end, and a fault, are left early.
        let mut f = Following::new(1_000_000_000, 2_000_000_000);
        f.step(&at(1001, Mode::Tracking));
        assert!(matches!(f.step(&at(1500, Mode::Hold)), Progress::Left(_)));
        assert_eq!(
            f.step(&at(1501, Mode::Faulted)),
            Progress::Left("armd went faulted during the goal".into())
        );
    }
}
