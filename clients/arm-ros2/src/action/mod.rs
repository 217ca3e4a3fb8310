//! /arm/follow_joint_trajectory (control_msgs/action/FollowJointTrajectory), the interface
//! MoveIt's controller manager drives, by joint_trajectory_controller's rules: one goal runs
//! at a time, a new one replaces its trajectory without a stop and aborts it ("preempted"),
//! a cancel stops the arm smoothly, a tolerance violated stops it and aborts the goal.
//!
//! ros2-client's `AsyncActionServer` keeps the goals' states and the status topic; the node's
//! loop polls it (`now_or_never`: every call here returns at once), so the action shares the
//! loop, the connection and the control token of the topics and the services.
//!
//! ROS 2's goal response carries no reason, so a goal armd will not run is accepted and
//! aborted at once with the result code and string (as ROS 1's controller did), before
//! anything moves: the client learns why.

pub mod msgs;
pub mod watch;

use crate::control::Control;
use crate::msgs::Time;
use crate::urdf::JOINTS;
use armd_ipc_types::State;
use armd_plan::ros::Refusal;
use armd_plan::ros::Sent;
use futures::FutureExt as _;
use msgs::{code, Feedback, Goal, Outcome};
use ros2_client::action::{AsyncActionServer, ExecutingGoalHandle, GoalEndStatus};
use watch::{Tolerances, Verdict, Watch};

pub type Server = AsyncActionServer<Goal, Outcome, Feedback>;
type Handle = ExecutingGoalHandle<Goal>;

struct Active {
    handle: Handle,
    watch: Watch,
}

/// The action's goals: the running one, and the ended ones whose result the client has not
/// asked for yet.
pub struct FollowJointTrajectory {
    server: Server,
    defaults: Tolerances,
    active: Option<Active>,
    ended: Vec<(Handle, GoalEndStatus, Outcome)>,
}

impl FollowJointTrajectory {
    pub fn new(server: Server, defaults: Tolerances) -> Self {
        Self {
            server,
            defaults,
            active: None,
            ended: Vec::new(),
        }
    }

    /// Takes the goals that arrived: each one is checked whole and sent, or ended at once.
    pub fn take_goals(&mut self, control: &mut Control, now: &State, offset_ns: i128) {
        while let Some(Ok(new)) = self.server.receive_new_goal().now_or_never() {
            let Some(goal) = self.server.get_new_goal(new.clone()) else {
                continue;
            };
            // Accepting answers the client and puts the goal on the status topic.
            let Some(Ok(accepted)) = self.server.accept_goal(new).now_or_never() else {
                continue;
            };
            let Some(Ok(handle)) = self.server.start_executing_goal(accepted).now_or_never() else {
                continue;
            };
            match self.start(&goal, control, now, offset_ns) {
                Ok((sent, tol)) => {
                    self.end_active(
                        GoalEndStatus::Aborted,
                        code::INVALID_GOAL,
                        "Current goal preempted by new incoming action.",
                    );
                    eprintln!(
                        "arm-ros2: follow_joint_trajectory: goal {:?}: {} points, ending {:.3} s \
                         from now",
                        handle.goal_id(),
                        sent.points,
                        sent.end_ns.saturating_sub(now.t_ns) as f64 * 1e-9
                    );
                    self.active = Some(Active {
                        handle,
                        watch: Watch::new(tol, now.t_ns, sent.end_ns),
                    });
                }
                Err((code, why)) => {
                    eprintln!(
                        "arm-ros2: follow_joint_trajectory: goal {:?} refused: {why}",
                        handle.goal_id()
                    );
                    self.ended
                        .push((handle, GoalEndStatus::Aborted, outcome(code, &why)));
                }
            }
        }
    }

    fn start(
        &self,
        goal: &Goal,
        control: &mut Control,
        now: &State,
        offset_ns: i128,
    ) -> Result<(Sent, Tolerances), (i32, String)> {
        let coded = |r: Refusal| match r {
            Refusal::Joints(s) => (code::INVALID_JOINTS, s),
            Refusal::Goal(s) => (code::INVALID_GOAL, s),
            Refusal::Old(s) => (code::OLD_HEADER_TIMESTAMP, s),
        };
        if !goal.multi_dof_trajectory.points.is_empty()
            || !goal.multi_dof_trajectory.joint_names.is_empty()
        {
            return Err(coded(Refusal::Joints(
                "a multi-DOF trajectory: armd's joints are revolute (joint1..3)".into(),
            )));
        }
        let tol = watch::resolve(&self.defaults, goal).map_err(coded)?;
        let sent = control
            .trajectory(&goal.trajectory, now, offset_ns)
            .map_err(coded)?;
        Ok((sent, tol))
    }

    /// A /arm/joint_trajectory message replaced the running goal's trajectory.
    pub fn replaced_by_topic(&mut self) {
        self.end_active(
            GoalEndStatus::Aborted,
            code::INVALID_GOAL,
            "Current goal replaced by a message on /arm/joint_trajectory.",
        );
    }

    /// Answers cancel requests: the running goal stops smoothly and ends CANCELED.
    pub fn take_cancels(&mut self, control: &mut Control) {
        while let Some(Ok(request)) = self.server.receive_cancel_request().now_or_never() {
            let running = self
                .active
                .as_ref()
                .map(|a| a.handle.goal_id())
                .filter(|id| request.contains_goal(id));
            let _ = self
                .server
                .respond_to_cancel_requests(&request, running.into_iter())
                .now_or_never();
            if running.is_some() {
                if let Err(why) = control.stop() {
                    eprintln!("arm-ros2: follow_joint_trajectory: cancel: {why}");
                }
                self.end_active(
                    GoalEndStatus::Canceled,
                    code::SUCCESSFUL,
                    "Goal canceled: the arm stops and holds.",
                );
            }
        }
    }

    /// Judges the running goal on one state sample; a violation stops the arm.
    pub fn watch(&mut self, s: &State, control: &mut Control) {
        let Some(active) = &mut self.active else {
            return;
        };
        match active.watch.step(s) {
            Verdict::Going => {}
            Verdict::Succeeded => self.end_active(
                GoalEndStatus::Succeeded,
                code::SUCCESSFUL,
                "Goal successfully reached!",
            ),
            Verdict::Aborted(c, why) => {
                eprintln!("arm-ros2: follow_joint_trajectory: {why}");
                let _ = control.stop();
                self.end_active(GoalEndStatus::Aborted, c, &why);
            }
        }
    }

    /// The running goal's feedback for the state `s`, stamped `stamp_ns` (system clock).
    pub fn feedback(&self, s: &State, stamp_ns: i64) {
        if let Some(a) = &self.active {
            let _ = self
                .server
                .publish_feedback(a.handle.clone(), feedback(s, stamp_ns))
                .now_or_never();
        }
    }

    /// Sends the results the clients have asked for.
    pub fn send_results(&mut self) {
        let server = &self.server;
        self.ended.retain(|(handle, status, result)| {
            server
                .send_result_response(handle.clone(), *status, result.clone())
                .now_or_never()
                .is_none()
        });
    }

    fn end_active(&mut self, status: GoalEndStatus, code: i32, why: &str) {
        if let Some(a) = self.active.take() {
            self.ended.push((a.handle, status, outcome(code, why)));
        }
    }
}

fn outcome(error_code: i32, why: &str) -> Outcome {
    Outcome {
        error_code,
        error_string: why.to_string(),
    }
}

fn feedback(s: &State, stamp_ns: i64) -> Feedback {
    use crate::msgs::{Header, JointTrajectoryPoint};
    let point = |q: [f64; 3], qd: [f64; 3]| JointTrajectoryPoint {
        positions: q.to_vec(),
        velocities: qd.to_vec(),
        ..JointTrajectoryPoint::default()
    };
    let sub = |a: [f64; 3], b: [f64; 3]| std::array::from_fn::<f64, 3, _>(|j| a[j] - b[j]);
    Feedback {
        header: Header {
            stamp: Time::from_nanos(stamp_ns),
            frame_id: String::new(),
        },
        joint_names: JOINTS.iter().map(|j| j.to_string()).collect(),
        desired: point(s.q_des, s.qd_des),
        actual: point(s.q, s.qd),
        error: point(sub(s.q_des, s.q), sub(s.qd_des, s.qd)),
        ..Feedback::default()
    }
}
