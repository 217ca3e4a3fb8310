//! trajectory_msgs/JointTrajectory → the daemon's trajectory points, with
//! joint_trajectory_controller's rules: a zero stamp means now, a later one starts then,
//! points already past are dropped and a message wholly in the past is refused; the first
//! point replaces whatever runs (`point_flag::REPLACE`: the path goes on from the state
//! commanded now, without a stop); given velocities and accelerations are used, absent
//! velocities come from the neighbouring points (Catmull-Rom) and absent accelerations are
//! 0. (An empty message, which stops the arm, is the caller's: `Sender::stop`.)

use crate::ros::msgs::{JointTrajectory, JointTrajectoryPoint};
use crate::ros::JOINTS;
use armd_core::supervisor::{path_within_limits, Limits, TrajPoint, Violation};
use armd_core::traj::Setpoint;
use armd_ipc_types::{point_flag, State};
use std::fmt;

/// Points must be at least this far ahead of the newest state to be taken in time.
pub const LEAD_NS: u64 = 5_000_000;
/// Points one message may hold: the daemon's queue of 1024, less room for the next.
pub const MAX_POINTS: usize = 1000;
const REST_QD: f64 = 1e-6;
const REST_QDD: f64 = 1e-4;

/// Why a message is refused, in FollowJointTrajectory's terms (its result codes).
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    /// The joint names are not armd's (INVALID_JOINTS).
    Joints(String),
    /// The points are malformed or beyond the arm (INVALID_GOAL).
    Goal(String),
    /// Every point is already in the past (OLD_HEADER_TIMESTAMP).
    Old(String),
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::Joints(s) | Refusal::Goal(s) | Refusal::Old(s) => f.write_str(s),
        }
    }
}

impl From<Refusal> for String {
    fn from(r: Refusal) -> String {
        r.to_string()
    }
}

/// One point for the daemon (token and seq are the sender's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// When it is due, daemon time, ns.
    pub t_ns: u64,
    /// Joint angles, rad.
    pub q: [f64; 3],
    /// Joint speeds, rad/s.
    pub qd: [f64; 3],
    /// Joint accelerations, rad/s².
    pub qdd: [f64; 3],
    /// `point_flag` bits (`REPLACE` on the first point, `LAST` on the last).
    pub flags: u32,
}

/// The message's points in the daemon's terms, or why it is refused. `now` is the newest
/// state (its time, and the commanded state the path goes on from); `offset_ns` maps the
/// system clock of the stamps to the daemon's (CLOCK_REALTIME − CLOCK_MONOTONIC).
pub fn plan(msg: &JointTrajectory, now: &State, offset_ns: i128) -> Result<Vec<Point>, Refusal> {
    if msg.points.is_empty() {
        return Err(Refusal::Goal("the trajectory has no points".into()));
    }
    if msg.points.len() > MAX_POINTS {
        return Err(Refusal::Goal(format!(
            "{} points; at most {MAX_POINTS} in one message",
            msg.points.len()
        )));
    }
    let order = joint_order(&msg.joint_names)?;
    let stamp = i128::from(msg.header.stamp.to_nanos());
    let start = if stamp == 0 {
        i128::from(now.t_ns)
    } else {
        stamp - offset_ns
    };
    let earliest = i128::from(now.t_ns + LEAD_NS);
    let mut kept = Vec::with_capacity(msg.points.len());
    let mut before = -1;
    for (i, p) in msg.points.iter().enumerate() {
        let d = duration_ns(p, i)?;
        if d <= before {
            return Err(Refusal::Goal(format!(
                "point {i}: time_from_start {:.9} s is not after point {}'s",
                d as f64 * 1e-9,
                i - 1
            )));
        }
        before = d;
        let v = values(p, &order, i)?;
        let t = start + d;
        if t > earliest {
            kept.push((t as u64, v));
        }
    }
    if kept.is_empty() {
        let late = (i128::from(now.t_ns) - start - before).max(0) as f64 * 1e-9;
        return Err(Refusal::Old(format!(
            "every point is in the past: the last one was due {late:.3} s ago (the header \
             stamp is too old)"
        )));
    }
    Ok(smooth(&kept, now))
}

/// The indices of joint1..3 in the message's order.
fn joint_order(names: &[String]) -> Result<[usize; 3], Refusal> {
    let find = |j: &str| names.iter().position(|n| n == j);
    match (
        names.len(),
        find(JOINTS[0]),
        find(JOINTS[1]),
        find(JOINTS[2]),
    ) {
        (3, Some(a), Some(b), Some(c)) => Ok([a, b, c]),
        _ => Err(Refusal::Joints(format!(
            "joint_names must be joint1, joint2, joint3 in any order, got {names:?}"
        ))),
    }
}

fn duration_ns(p: &JointTrajectoryPoint, i: usize) -> Result<i128, Refusal> {
    let d = p.time_from_start;
    if d.sec < 0 || d.nanosec >= 1_000_000_000 {
        return Err(Refusal::Goal(format!(
            "point {i}: a negative or malformed time_from_start: {d:?}"
        )));
    }
    Ok(i128::from(d.sec) * 1_000_000_000 + i128::from(d.nanosec))
}

/// Positions, and the velocities and accelerations when given, in armd's joint order.
type Values = ([f64; 3], Option<[f64; 3]>, Option<[f64; 3]>);

fn values(p: &JointTrajectoryPoint, order: &[usize; 3], i: usize) -> Result<Values, Refusal> {
    let pick = |v: &[f64], what: &str| -> Result<Option<[f64; 3]>, Refusal> {
        match v.len() {
            0 => Ok(None),
            3 if v.iter().all(|x| x.is_finite()) => Ok(Some(order.map(|k| v[k]))),
            3 => Err(Refusal::Goal(format!(
                "point {i}: {what} not finite: {v:?}"
            ))),
            n => Err(Refusal::Goal(format!("point {i}: {n} {what} for 3 joints"))),
        }
    };
    let q = pick(&p.positions, "positions")?
        .ok_or_else(|| Refusal::Goal(format!("point {i} has no positions")))?;
    Ok((
        q,
        pick(&p.velocities, "velocities")?,
        pick(&p.accelerations, "accelerations")?,
    ))
}

/// Velocities where absent: Catmull-Rom between the neighbours (from the commanded state
/// now before the first point), 0 at the last; accelerations 0 where absent.
fn smooth(kept: &[(u64, Values)], now: &State) -> Vec<Point> {
    let n = kept.len();
    let at = |i: usize| -> (f64, [f64; 3]) {
        if i == 0 {
            (now.t_ns as f64 * 1e-9, now.q_des)
        } else {
            let (t, (q, _, _)) = kept[i - 1];
            (t as f64 * 1e-9, q)
        }
    };
    (0..n)
        .map(|i| {
            let (t, (q, qd, qdd)) = kept[i];
            let qd = qd.unwrap_or_else(|| {
                if i + 1 == n {
                    return [0.0; 3];
                }
                let (t0, q0) = at(i);
                let (t1, (q1, _, _)) = kept[i + 1];
                let dt = t1 as f64 * 1e-9 - t0;
                std::array::from_fn(|j| (q1[j] - q0[j]) / dt)
            });
            let qdd = qdd.unwrap_or([0.0; 3]);
            let mut flags = if i == 0 { point_flag::REPLACE } else { 0 };
            let at_rest =
                qd.iter().all(|v| v.abs() <= REST_QD) && qdd.iter().all(|a| a.abs() <= REST_QDD);
            if i + 1 == n && at_rest {
                flags |= point_flag::LAST;
            }
            Point {
                t_ns: t,
                q,
                qd,
                qdd,
                flags,
            }
        })
        .collect()
}

/// The daemon's own checks of `points`, made before anything is sent, so that a plan it
/// would refuse part-way is refused whole: every point within the soft joint and speed
/// limits, and the path between consecutive points (from the state commanded now) too.
pub fn check(
    points: &[Point],
    now: &State,
    limits: &armd_ipc_types::Limits,
) -> Result<(), Refusal> {
    let l = Limits::from_published(limits);
    let mut previous = TrajPoint {
        t_ns: now.t_ns,
        seq: 0,
        state: setpoint(now.q_des, now.qd_des, now.qdd_des),
        last: false,
    };
    for (i, p) in points.iter().enumerate() {
        let point = TrajPoint {
            t_ns: p.t_ns,
            seq: i as u64 + 1,
            state: setpoint(p.q, p.qd, p.qdd),
            last: false,
        };
        l.check_state(&point.state)
            .map_err(|v| Refusal::Goal(format!("point {i}: {}", violation(&v, limits))))?;
        if !path_within_limits(&l, &previous, &point) {
            return Err(Refusal::Goal(format!(
                "point {i}: the path to it from {} leaves the soft joint limits or exceeds \
                 the speed limits (limits.q_min_rad, q_max_rad, qd_max_rad_s): give it more \
                 time or points in between",
                if i == 0 {
                    "the pose now"
                } else {
                    "the point before"
                }
            )));
        }
        previous = point;
    }
    Ok(())
}

fn setpoint(q: [f64; 3], qd: [f64; 3], qdd: [f64; 3]) -> Setpoint {
    Setpoint {
        q: q.into(),
        qd: qd.into(),
        qdd: qdd.into(),
    }
}

fn violation(v: &Violation, l: &armd_ipc_types::Limits) -> String {
    match *v {
        Violation::NonFinite { joint } => format!("{} is not finite", JOINTS[joint]),
        Violation::OutsideJointLimits { joint, q } => format!(
            "{} at {q:.4} rad is outside its soft limits [{}, {}] rad",
            JOINTS[joint], l.q_min_rad[joint], l.q_max_rad[joint]
        ),
        Violation::OverSpeed { joint, qd } => format!(
            "{} at {:.3} rad/s is over its speed limit of {} rad/s",
            JOINTS[joint],
            qd.abs(),
            l.qd_max_rad_s[joint]
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::{Header, RosDuration, Time};

    /// time_from_start (s), positions, velocities if given.
    type TestPoint = (f64, [f64; 3], Option<[f64; 3]>);

    fn msg(names: &[&str], stamp_ns: i64, pts: &[TestPoint]) -> JointTrajectory {
        JointTrajectory {
            header: Header {
                stamp: Time::from_nanos(stamp_ns),
                frame_id: String::new(),
            },
            joint_names: names.iter().map(|s| s.to_string()).collect(),
            points: pts
                .iter()
                .map(|(t, q, qd)| JointTrajectoryPoint {
                    positions: q.to_vec(),
                    velocities: qd.map(|v| v.to_vec()).unwrap_or_default(),
                    time_from_start: RosDuration {
                        sec: t.trunc() as i32,
                        nanosec: (t.fract() * 1e9).round() as u32,
                    },
                    ..JointTrajectoryPoint::default()
                })
                .collect(),
        }
    }

    fn now() -> State {
        State {
            t_ns: 10_000_000_000,
            q_des: [0.0, 1.0, 0.5],
            ..State::default()
        }
    }

    const J: [&str; 3] = ["joint1", "joint2", "joint3"];

    #[test]
    fn stamps_order_and_velocities_follow_the_controllers_rules() {
        // Stamp 0: now. Names in another order are mapped to armd's.
        let m = msg(
            &["joint3", "joint1", "joint2"],
            0,
            &[(0.5, [0.3, 0.1, 1.2], None), (1.0, [0.4, 0.2, 1.4], None)],
        );
        let p = plan(&m, &now(), 0).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(p[0].t_ns, 10_500_000_000);
        assert_eq!(p[0].q, [0.1, 1.2, 0.3]);
        assert_eq!(p[0].flags, point_flag::REPLACE);
        assert_eq!(p[1].flags, point_flag::LAST);
        // Catmull-Rom from the commanded state now to the next point: (q1 − q_now)/1 s.
        let want = [0.2 - 0.0, 1.4 - 1.0, 0.4 - 0.5];
        assert!(
            p[0].qd.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12),
            "{:?}",
            p[0].qd
        );
        // A stamp on the system clock maps to the daemon's; points already past are dropped.
        let offset = 1_000_000_000_000i128;
        let m = msg(
            &J,
            (offset as i64) + 9_000_000_000,
            &[(0.5, [0.0; 3], None), (1.5, [0.1; 3], Some([0.0; 3]))],
        );
        let p = plan(&m, &now(), offset).unwrap();
        assert_eq!((p.len(), p[0].t_ns), (1, 10_500_000_000));
        let old = msg(
            &J,
            (offset as i64) + 1_000_000_000,
            &[(0.5, [0.0; 3], None)],
        );
        assert!(matches!(plan(&old, &now(), offset), Err(Refusal::Old(e)) if e.contains("past")));
        // Given velocities are kept; a last point still moving is not flagged LAST.
        let m = msg(&J, 0, &[(1.0, [0.1; 3], Some([0.5; 3]))]);
        let p = plan(&m, &now(), 0).unwrap();
        assert_eq!((p[0].qd, p[0].flags), ([0.5; 3], point_flag::REPLACE));
    }

    #[test]
    fn bad_messages_are_refused_by_name_and_kind() {
        let e = plan(
            &msg(&["a", "b", "c"], 0, &[(1.0, [0.0; 3], None)]),
            &now(),
            0,
        );
        assert!(matches!(e, Err(Refusal::Joints(e)) if e.contains("joint_names")));
        let mut m = msg(&J, 0, &[(1.0, [0.0; 3], None)]);
        m.points[0].positions.pop();
        let goal = |m: &JointTrajectory| match plan(m, &now(), 0) {
            Err(Refusal::Goal(e)) => e,
            other => panic!("{other:?}"),
        };
        assert!(goal(&m).contains("2 positions"));
        m.points[0].positions = vec![f64::NAN, 0.0, 0.0];
        assert!(goal(&m).contains("not finite"));
        assert!(goal(&msg(&J, 0, &[])).contains("no points"));
        let m = msg(&J, 0, &[(1.0, [0.0; 3], None), (1.0, [0.1; 3], None)]);
        assert!(goal(&m).contains("point 1: time_from_start 1.000000000 s is not after"));
    }
}
