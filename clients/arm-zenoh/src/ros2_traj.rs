//! ROS 2's trajectory topic: `trajectory_msgs/msg/JointTrajectory` on `/arm/joint_trajectory`
//! (the topic interface of ros2_control's joint_trajectory_controller). Each message runs
//! through `arm-traj file`, the same checks and the same time-stamped buffer as a trajectory
//! from the command line: the waypoints become its CSV (`t,q1,q2,q3`), and arm-traj, a child
//! of the bridge on the daemon's shared memory, checks the whole path before it takes
//! control and streams it ahead. Velocities, accelerations and efforts in the message are
//! not used: arm-traj interpolates the positions smoothly, at rest at both ends.

use crate::ros2::{entity_token, topic_key, JOINTS};
use serde::Deserialize;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

/// `rosidl`'s RIHS01 hash of `trajectory_msgs/msg/JointTrajectory`.
pub const JOINT_TRAJECTORY_HASH: &str =
    "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e";
/// rmw_zenoh's mangled DDS name of the type.
pub const JOINT_TRAJECTORY_TYPE: &str = "trajectory_msgs::msg::dds_::JointTrajectory_";
/// The topic, as joint_trajectory_controller names it for a controller called `arm`.
pub const TOPIC: &str = "/arm/joint_trajectory";

#[derive(Debug, Deserialize)]
struct Time {
    _sec: i32,
    _nanosec: u32,
}

#[derive(Debug, Deserialize)]
struct Header {
    _stamp: Time,
    _frame_id: String,
}

#[derive(Debug, Deserialize)]
struct Duration {
    sec: i32,
    nanosec: u32,
}

#[derive(Debug, Deserialize)]
struct Point {
    positions: Vec<f64>,
    _velocities: Vec<f64>,
    _accelerations: Vec<f64>,
    _effort: Vec<f64>,
    time_from_start: Duration,
}

#[derive(Debug, Deserialize)]
struct JointTrajectory {
    _header: Header,
    joint_names: Vec<String>,
    points: Vec<Point>,
}

/// The waypoint CSV of a JointTrajectory's CDR bytes, joints in armd's order; or why not.
/// As joint_trajectory_controller does, a trajectory starts from where the arm is: `from`
/// (the pose the daemon holds) is the row at t = 0 when the first point is later, so the
/// arm reaches each point at its `time_from_start`.
pub fn waypoints_csv(cdr_bytes: &[u8], from: Option<[f64; 3]>) -> Result<String, String> {
    let msg: JointTrajectory = cdr::deserialize(cdr_bytes)
        .map_err(|e| format!("not a trajectory_msgs/msg/JointTrajectory in CDR: {e}"))?;
    let mut order = [0usize; 3];
    if msg.joint_names.len() != 3 {
        return Err(format!(
            "joint_names {:?}: name the arm's three joints, {}",
            msg.joint_names,
            JOINTS.join(", ")
        ));
    }
    for (i, joint) in JOINTS.iter().enumerate() {
        order[i] = msg
            .joint_names
            .iter()
            .position(|n| n == joint)
            .ok_or_else(|| format!("joint_names {:?} lack `{joint}`", msg.joint_names))?;
    }
    if msg.points.is_empty() {
        return Err("the trajectory has no points".to_string());
    }
    let mut csv = String::from("t,q1,q2,q3\n");
    let first = &msg.points[0].time_from_start;
    if let Some(q) = from.filter(|_| first.sec > 0 || first.nanosec > 0) {
        csv.push_str(&format!("0,{},{},{}\n", q[0], q[1], q[2]));
    }
    for (k, p) in msg.points.iter().enumerate() {
        if p.positions.len() != 3 {
            return Err(format!(
                "point {k} has {} positions, not 3",
                p.positions.len()
            ));
        }
        let t = f64::from(p.time_from_start.sec) + f64::from(p.time_from_start.nanosec) * 1e-9;
        let q = order.map(|i| p.positions[i]);
        csv.push_str(&format!("{t},{},{},{}\n", q[0], q[1], q[2]));
    }
    Ok(csv)
}

/// The subscription, the arm-traj run in progress, and where refusals are told.
pub struct Trajectories {
    sub: Subscriber<FifoChannelHandler<Sample>>,
    _token: LivelinessToken,
    notices: Publisher<'static>,
    running: Option<(Child, PathBuf)>,
    prefix: String,
    armd_config: Option<PathBuf>,
    count: u64,
}

impl Trajectories {
    pub fn new(
        session: &Session,
        domain: u32,
        notices_key: String,
        prefix: &str,
        armd_config: Option<PathBuf>,
    ) -> anyhow::Result<Self> {
        let zid = session.zid().to_string();
        let key = topic_key(domain, TOPIC, JOINT_TRAJECTORY_TYPE, JOINT_TRAJECTORY_HASH);
        let token = entity_token(
            domain,
            &zid,
            2,
            "MS",
            TOPIC,
            JOINT_TRAJECTORY_TYPE,
            JOINT_TRAJECTORY_HASH,
        );
        let fail = |what: String| move |e: zenoh::Error| anyhow::anyhow!("{what}: {e}");
        Ok(Self {
            sub: session
                .declare_subscriber(key.clone())
                .wait()
                .map_err(fail(format!("cannot subscribe to `{key}`")))?,
            _token: session
                .liveliness()
                .declare_token(token.clone())
                .wait()
                .map_err(fail(format!("cannot declare `{token}`")))?,
            notices: session
                .declare_publisher(notices_key.clone())
                .encoding(zenoh::bytes::Encoding::TEXT_PLAIN)
                .wait()
                .map_err(fail(format!("cannot publish on `{notices_key}`")))?,
            running: None,
            prefix: prefix.to_string(),
            armd_config,
            count: 0,
        })
    }

    /// Tells a refusal or an outcome: the bridge's log, and `armd/<robot>/notices`.
    fn notice(&self, text: &str) {
        eprintln!("arm-zenoh: {TOPIC}: {text}");
        let _ = self.notices.put(format!("{TOPIC}: {text}")).wait();
    }

    /// One turn: reaps a finished run, then starts the next message's from `from`, the
    /// pose the daemon holds now.
    pub fn turn(&mut self, from: Option<[f64; 3]>) {
        self.reap();
        while let Ok(Some(s)) = self.sub.try_recv() {
            let csv = match waypoints_csv(&s.payload().to_bytes(), from) {
                Ok(csv) => csv,
                Err(e) => {
                    self.notice(&format!("refused: {e}"));
                    continue;
                }
            };
            if self.running.is_some() {
                self.notice("refused: a trajectory is still running (wait for its end)");
                continue;
            }
            if let Err(e) = self.start(&csv) {
                self.notice(&format!("refused: {e}"));
            }
        }
    }

    fn start(&mut self, csv: &str) -> Result<(), String> {
        self.count += 1;
        let path = std::env::temp_dir().join(format!(
            "arm-zenoh-{}-{}.csv",
            std::process::id(),
            self.count
        ));
        std::fs::write(&path, csv).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        let mut cmd = Command::new(arm_traj());
        cmd.args(["--prefix", &self.prefix, "--no-progress"]);
        if let Some(c) = &self.armd_config {
            cmd.arg("--config").arg(c);
        }
        let child = cmd
            .arg("file")
            .arg(&path)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot start arm-traj: {e}"))?;
        self.notice("accepted: running it through arm-traj file");
        self.running = Some((child, path));
        Ok(())
    }

    fn reap(&mut self) {
        let Some((child, _)) = self.running.as_mut() else {
            return;
        };
        let Ok(Some(status)) = child.try_wait() else {
            return;
        };
        let (mut child, path) = self.running.take().expect("checked above");
        let _ = std::fs::remove_file(&path);
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            let _ = std::io::Read::read_to_string(&mut e, &mut err);
        }
        // The bridge's scratch file is no name a ROS 2 user knows.
        let err = err.replace(&format!("{}: ", path.display()), "");
        let why = err.trim().trim_start_matches("arm-traj: ");
        match status.code() {
            Some(0) => self.notice("done"),
            Some(2) => self.notice(&format!("refused: {why}")),
            _ => self.notice(&format!("failed ({status}): {why}")),
        }
    }

    /// Stops a run in progress (the bridge is stopping): arm-traj releases control.
    pub fn stop(&mut self) {
        if let Some((child, path)) = self.running.take() {
            // SAFETY: a signal to our own child; SIGINT makes arm-traj stop and release.
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
            let _ = child.wait_with_output();
            let _ = std::fs::remove_file(&path);
        }
    }
}

/// arm-traj beside this executable (an install puts the binaries together), else on PATH.
fn arm_traj() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(|d| d.join("arm-traj")))
        .filter(|p| p.exists())
        .unwrap_or_else(|| PathBuf::from("arm-traj"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Serialized by rosbags 0.11.9 (docs/ros2.md): joint_names joint3, joint1, joint2;
    /// positions 1.5, 0.1, 3.0 (velocities 0, 0, 0) at 1.5 s and 1.4, 0.2, 2.9 at 3 s.
    const ROSBAGS_TRAJECTORY: &str =
        "000100000000000000000000010000000000000003000000070000006a6f696e7433000007000000\
        6a6f696e74310000070000006a6f696e743200000200000003000000000000000000f83f9a999999\
        9999b93f000000000000084003000000000000000000000000000000000000000000000000000000\
        000000000000000000000000010000000065cd1d0300000000000000666666666666f63f9a999999\
        9999c93f33333333333307400000000000000000000000000300000000000000";

    fn unhex(s: &str) -> Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }

    #[test]
    fn rosbags_bytes_become_waypoints_in_armds_joint_order() {
        let csv = waypoints_csv(&unhex(ROSBAGS_TRAJECTORY), None).unwrap();
        assert_eq!(csv, "t,q1,q2,q3\n1.5,0.1,3,1.5\n3,0.2,2.9,1.4\n");
        let csv = waypoints_csv(&unhex(ROSBAGS_TRAJECTORY), Some([0.0, 3.0, 1.5])).unwrap();
        assert_eq!(csv, "t,q1,q2,q3\n0,0,3,1.5\n1.5,0.1,3,1.5\n3,0.2,2.9,1.4\n");
        let e = waypoints_csv(&[0, 1, 0, 0, 7], None).unwrap_err();
        assert!(e.contains("not a trajectory_msgs"), "{e}");
    }
}
