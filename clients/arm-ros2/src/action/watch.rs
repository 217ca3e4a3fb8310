//! How a FollowJointTrajectory goal fares, judged on every state sample of the daemon by
//! joint_trajectory_controller's rules: the path tolerances while the trajectory runs, the
//! goal tolerances from its end on, within the goal time tolerance (0: no time limit), and
//! the daemon's own mode (an e-stop, a fault or a lost trajectory ends the goal).

use super::msgs::{code, Goal, JointTolerance};
use crate::urdf::JOINTS;
use armd_ipc_types::State;
use armd_plan::ros::progress::{Following, Progress};
use armd_plan::ros::Refusal;

/// One joint's tolerances; 0 is not enforced.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Tol {
    pub position: f64,
    pub velocity: f64,
}

/// A goal's tolerances, per joint in armd's order.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Tolerances {
    pub path: [Tol; 3],
    pub goal: [Tol; 3],
    /// Seconds after the trajectory's end to be within the goal tolerances; 0: no limit.
    pub goal_time_s: f64,
}

/// JTC's rule for one value: > 0 is the goal's, −1 erases it, 0 keeps the default.
fn resolve_one(default: f64, given: f64, what: &str) -> Result<f64, Refusal> {
    if given > 0.0 {
        Ok(given)
    } else if (given + 1.0).abs() < f64::from(f32::EPSILON) {
        Ok(0.0)
    } else if given == 0.0 {
        Ok(default)
    } else {
        Err(Refusal::Goal(format!(
            "{what} is {given}: a tolerance is > 0, 0 (the default) or -1 (none)"
        )))
    }
}

fn resolve_joints(
    defaults: &[Tol; 3],
    given: &[JointTolerance],
    what: &str,
) -> Result<[Tol; 3], Refusal> {
    let mut out = *defaults;
    for t in given {
        let j = JOINTS.iter().position(|n| *n == t.name).ok_or_else(|| {
            Refusal::Joints(format!(
                "{what} names joint {:?}; armd's joints are joint1, joint2, joint3",
                t.name
            ))
        })?;
        let at = |field: &str| format!("{what} of {}: {field}", t.name);
        out[j].position = resolve_one(defaults[j].position, t.position, &at("position"))?;
        out[j].velocity = resolve_one(defaults[j].velocity, t.velocity, &at("velocity"))?;
        // No measured acceleration: JTC, too, checks acceleration only where the hardware
        // reports one, so an acceleration tolerance is accepted and never violated.
        resolve_one(0.0, t.acceleration, &at("acceleration"))?;
    }
    Ok(out)
}

/// The goal's tolerances over `defaults`, or why they are refused.
pub fn resolve(defaults: &Tolerances, goal: &Goal) -> Result<Tolerances, Refusal> {
    if !goal.component_path_tolerance.is_empty() || !goal.component_goal_tolerance.is_empty() {
        return Err(Refusal::Joints(
            "component tolerances are for multi-DOF joints, and armd has none".into(),
        ));
    }
    let d = goal.goal_time_tolerance;
    let goal_time = f64::from(d.sec) + f64::from(d.nanosec) * 1e-9;
    Ok(Tolerances {
        path: resolve_joints(&defaults.path, &goal.path_tolerance, "path_tolerance")?,
        goal: resolve_joints(&defaults.goal, &goal.goal_tolerance, "goal_tolerance")?,
        goal_time_s: resolve_one(defaults.goal_time_s, goal_time, "goal_time_tolerance")?,
    })
}

/// What a state sample says of the goal.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    Going,
    Succeeded,
    /// Ended with the error code and string; the arm is to stop and hold.
    Aborted(i32, String),
}

/// A running goal.
#[derive(Debug, Clone)]
pub struct Watch {
    tol: Tolerances,
    follow: Following,
}

impl Watch {
    /// A goal whose points were sent at `sent_ns`, its last due at `end_ns` (daemon time).
    pub fn new(tol: Tolerances, sent_ns: u64, end_ns: u64) -> Self {
        Self {
            tol,
            follow: Following::new(sent_ns, end_ns),
        }
    }

    pub fn step(&mut self, s: &State) -> Verdict {
        if let Progress::Left(why) = self.follow.step(s) {
            return abort(code::INVALID_GOAL, why);
        }
        if !self.follow.started() {
            return Verdict::Going;
        }
        let end_ns = self.follow.end_ns();
        if s.t_ns < end_ns {
            return match outside(&self.tol.path, s) {
                Some(why) => abort(
                    code::PATH_TOLERANCE_VIOLATED,
                    format!("Aborted due to path tolerance violation: {why}"),
                ),
                None => Verdict::Going,
            };
        }
        let late_s = (s.t_ns - end_ns) as f64 * 1e-9;
        match outside(&self.tol.goal, s) {
            None => Verdict::Succeeded,
            Some(why) if self.tol.goal_time_s > 0.0 && late_s > self.tol.goal_time_s => abort(
                code::GOAL_TOLERANCE_VIOLATED,
                format!(
                    "Aborted due to goal_time_tolerance exceeding by {:.3} seconds: {why}",
                    late_s - self.tol.goal_time_s
                ),
            ),
            Some(_) => Verdict::Going,
        }
    }
}

fn abort(code: i32, why: String) -> Verdict {
    Verdict::Aborted(code, why)
}

/// The first tolerance `s` is outside of (desired − actual), named.
fn outside(tol: &[Tol; 3], s: &State) -> Option<String> {
    (0..3).find_map(|j| {
        let e_q = s.q_des[j] - s.q[j];
        let e_qd = s.qd_des[j] - s.qd[j];
        let t = tol[j];
        if t.position > 0.0 && e_q.abs() > t.position {
            Some(format!(
                "{} position error {e_q:.6} rad, tolerance {} rad",
                JOINTS[j], t.position
            ))
        } else if t.velocity > 0.0 && e_qd.abs() > t.velocity {
            Some(format!(
                "{} velocity error {e_qd:.6} rad/s, tolerance {} rad/s",
                JOINTS[j], t.velocity
            ))
        } else {
            None
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::RosDuration;
    use armd_ipc_types::Mode;

    fn tol(name: &str, position: f64, velocity: f64) -> JointTolerance {
        JointTolerance {
            name: name.into(),
            position,
            velocity,
            acceleration: 0.0,
        }
    }

    fn goal() -> Goal {
        Goal {
            trajectory: Default::default(),
            multi_dof_trajectory: Default::default(),
            path_tolerance: vec![],
            component_path_tolerance: vec![],
            goal_tolerance: vec![],
            component_goal_tolerance: vec![],
            goal_time_tolerance: RosDuration::default(),
        }
    }

    fn defaults() -> Tolerances {
        Tolerances {
            path: [Tol {
                position: 0.1,
                velocity: 0.0,
            }; 3],
            goal: [Tol {
                position: 0.02,
                velocity: 0.01,
            }; 3],
            goal_time_s: 0.5,
        }
    }

    #[test]
    fn tolerances_follow_the_controllers_conventions() {
        // 0 keeps the default, > 0 replaces it, -1 erases it; by joint name.
        let mut g = goal();
        g.path_tolerance = vec![tol("joint2", 0.05, 0.0), tol("joint3", -1.0, 0.0)];
        g.goal_tolerance = vec![tol("joint1", 0.0, -1.0)];
        g.goal_time_tolerance = RosDuration {
            sec: 1,
            nanosec: 250_000_000,
        };
        let t = resolve(&defaults(), &g).unwrap();
        let pos = t.path.map(|t| t.position);
        assert_eq!(pos, [0.1, 0.05, 0.0]);
        assert_eq!(
            t.goal[0],
            Tol {
                position: 0.02,
                velocity: 0.0
            }
        );
        assert_eq!(t.goal[1], defaults().goal[1]);
        assert_eq!(t.goal_time_s, 1.25);
        // Anything else is refused, naming the joint or the value.
        g.goal_tolerance = vec![tol("elbow", 0.1, 0.0)];
        assert!(matches!(resolve(&defaults(), &g), Err(Refusal::Joints(e)) if e.contains("elbow")));
        g.goal_tolerance = vec![tol("joint1", -0.5, 0.0)];
        let e = resolve(&defaults(), &g).unwrap_err().to_string();
        assert!(
            e.contains("goal_tolerance of joint1: position is -0.5"),
            "{e}"
        );
    }

    const MS: u64 = 1_000_000;

    fn state(t_ms: u64, mode: Mode, err_q: f64, qd: f64) -> State {
        State {
            t_ns: t_ms * MS,
            mode: mode as u32,
            q_des: [0.5, 0.0, 0.0],
            q: [0.5 - err_q, 0.0, 0.0],
            qd: [qd, 0.0, 0.0],
            ..State::default()
        }
    }

    #[test]
    fn a_goal_runs_within_its_path_tolerance_and_ends_in_its_goal_tolerance_in_time() {
        // Sent at 1 s, ending at 2 s; the daemon starts tracking a cycle later.
        let mut w = Watch::new(defaults(), MS * 1000, MS * 2000);
        assert_eq!(w.step(&state(1001, Mode::Hold, 0.0, 0.0)), Verdict::Going);
        assert_eq!(
            w.step(&state(1500, Mode::Tracking, 0.09, 0.3)),
            Verdict::Going
        );
        // After the end: not yet at rest within 0.01 rad/s, then at rest, 0.015 rad off.
        assert_eq!(
            w.step(&state(2100, Mode::Hold, 0.015, 0.02)),
            Verdict::Going
        );
        assert_eq!(
            w.step(&state(2200, Mode::Hold, 0.015, 0.0)),
            Verdict::Succeeded
        );

        // The path tolerance: 0.1 rad of position error while running.
        let mut w = Watch::new(defaults(), MS * 1000, MS * 2000);
        w.step(&state(1001, Mode::Tracking, 0.0, 0.0));
        match w.step(&state(1400, Mode::Tracking, 0.1001, 0.0)) {
            Verdict::Aborted(c, why) => {
                assert_eq!(c, code::PATH_TOLERANCE_VIOLATED);
                assert!(why.contains("joint1 position error 0.100100 rad"), "{why}");
            }
            v => panic!("{v:?}"),
        }

        // The goal time: still 0.03 rad off 0.5 s after the end, and 0.001 s more.
        let mut w = Watch::new(defaults(), MS * 1000, MS * 2000);
        w.step(&state(1001, Mode::Tracking, 0.0, 0.0));
        assert_eq!(w.step(&state(2500, Mode::Hold, 0.03, 0.0)), Verdict::Going);
        match w.step(&state(2501, Mode::Hold, 0.03, 0.0)) {
            Verdict::Aborted(c, why) => {
                assert_eq!(c, code::GOAL_TOLERANCE_VIOLATED);
                assert!(why.contains("exceeding by 0.001 seconds"), "{why}");
            }
            v => panic!("{v:?}"),
        }
    }

    #[test]
    fn the_daemon_leaving_the_trajectory_ends_the_goal() {
        let aborted = |w: &mut Watch, s: State| match w.step(&s) {
            Verdict::Aborted(c, why) => (c, why),
            v => panic!("{v:?}"),
        };
        // An e-stop mid-run.
        let mut w = Watch::new(defaults(), MS * 1000, MS * 2000);
        w.step(&state(1001, Mode::Tracking, 0.0, 0.0));
        let (c, why) = aborted(&mut w, state(1200, Mode::EStopped, 0.0, 0.0));
        assert_eq!(
            (c, why.as_str()),
            (code::INVALID_GOAL, "armd went e-stopped during the goal")
        );
        // Holding before the end: the daemon stopped the trajectory.
        let mut w = Watch::new(defaults(), MS * 1000, MS * 2000);
        w.step(&state(1001, Mode::Tracking, 0.0, 0.0));
        let (_, why) = aborted(&mut w, state(1500, Mode::Hold, 0.0, 0.0));
        assert!(why.contains("0.500 s before its end"), "{why}");
        // Never tracking within 200 ms of sending.
        let mut w = Watch::new(defaults(), MS * 1000, MS * 2000);
        assert_eq!(w.step(&state(1200, Mode::Hold, 0.0, 0.0)), Verdict::Going);
        let (_, why) = aborted(&mut w, state(1201, Mode::Hold, 0.0, 0.0));
        assert!(why.contains("did not take the trajectory"), "{why}");
    }
}
