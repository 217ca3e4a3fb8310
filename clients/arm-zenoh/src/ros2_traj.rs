//! ROS 2's trajectory topic: `trajectory_msgs/msg/JointTrajectory` on `/arm/joint_trajectory`
//! (the topic interface of ros2_control's joint_trajectory_controller). Each message goes
//! through armd_plan::ros, as arm-ros2's on DDS do: joint_trajectory_controller's rules (the
//! stamp, a newer message replacing the running one without a stop, the given velocities
//! and accelerations), the daemon's own checks of the whole path, then the daemon's
//! trajectory buffer, under the bridge's control (taken with the first message, given back
//! when the trajectory has ended, on an empty message, which stops the arm, and when the
//! bridge stops).

use crate::ros2::{entity_token, topic_key};
use armd_client::clock::WallClock;
use armd_client::Connection;
use armd_ipc_types::State;
use armd_plan::ros::msgs::JointTrajectory;
use armd_plan::ros::progress::{Following, Progress};
use armd_plan::ros::Sender;
use std::time::Duration;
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

/// A JointTrajectory from its CDR bytes (with the encapsulation header), or why not.
pub fn decode(cdr_bytes: &[u8]) -> Result<JointTrajectory, String> {
    cdr::deserialize(cdr_bytes)
        .map_err(|e| format!("not a trajectory_msgs/msg/JointTrajectory in CDR: {e}"))
}

/// The subscription, the trajectory under way, and where refusals are told.
pub struct Trajectories<'a> {
    sub: Subscriber<FifoChannelHandler<Sample>>,
    _token: LivelinessToken,
    notices: Publisher<'static>,
    sender: Sender<'a>,
    clock: WallClock,
    /// The trajectory sent last, while it runs.
    running: Option<Following>,
}

impl<'a> Trajectories<'a> {
    pub fn new(
        session: &Session,
        domain: u32,
        notices_key: String,
        conn: &'a Connection,
        timeout: Duration,
    ) -> anyhow::Result<Self> {
        let limits = conn
            .limits(timeout)?
            .ok_or_else(|| anyhow::anyhow!("the daemon published no limits within {timeout:?}"))?;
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
            sender: Sender::new(conn, timeout, limits),
            clock: WallClock::new(),
            running: None,
        })
    }

    /// Tells a refusal or an outcome: the bridge's log, and `armd/<robot>/notices`.
    fn notice(&self, text: &str) {
        eprintln!("arm-zenoh: {TOPIC}: {text}");
        let _ = self.notices.put(format!("{TOPIC}: {text}")).wait();
    }

    /// One turn, with `now` the newest state: takes the messages that arrived, and gives
    /// control back once the trajectory has ended.
    pub fn turn(&mut self, now: Option<&State>) {
        while let Ok(Some(s)) = self.sub.try_recv() {
            let Some(now) = now else {
                self.notice("refused: no state from armd yet");
                continue;
            };
            match decode(&s.payload().to_bytes()) {
                Ok(msg) => self.take(&msg, now),
                Err(e) => self.notice(&format!("refused: {e}")),
            }
        }
        let (Some(running), Some(now)) = (self.running.as_mut(), now) else {
            return;
        };
        let ended = match running.step(now) {
            Progress::Running => return,
            Progress::Done => "done".to_string(),
            Progress::Left(why) => format!("ended early: {why}"),
        };
        self.running = None;
        self.sender.stop();
        self.notice(&ended);
    }

    fn take(&mut self, msg: &JointTrajectory, now: &State) {
        if msg.points.is_empty() {
            self.sender.stop();
            self.running = None;
            self.notice("empty: the arm stops and holds");
            return;
        }
        match self.sender.send(msg, now, self.clock.offset_ns()) {
            Ok(sent) => {
                self.running = Some(Following::new(now.t_ns, sent.end_ns));
                self.notice(&format!(
                    "accepted: {} points, replacing what ran, ending {:.3} s from now",
                    sent.points,
                    sent.end_ns.saturating_sub(now.t_ns) as f64 * 1e-9
                ));
            }
            Err(why) => self.notice(&format!("refused: {why}")),
        }
    }

    /// The bridge is stopping: the arm comes to rest along its path and holds.
    pub fn stop(&mut self) {
        self.sender.stop();
    }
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
    fn rosbags_bytes_decode_field_by_field() {
        let m = decode(&unhex(ROSBAGS_TRAJECTORY)).unwrap();
        assert_eq!(m.joint_names, ["joint3", "joint1", "joint2"]);
        assert_eq!(m.header.stamp.to_nanos(), 0);
        assert_eq!(m.points.len(), 2);
        assert_eq!(m.points[0].positions, [1.5, 0.1, 3.0]);
        assert_eq!(m.points[0].velocities, [0.0; 3]);
        assert_eq!(m.points[1].positions, [1.4, 0.2, 2.9]);
        let t = m.points[1].time_from_start;
        assert_eq!((t.sec, t.nanosec), (3, 0));
        let t = m.points[0].time_from_start;
        assert_eq!((t.sec, t.nanosec), (1, 500_000_000));
        let e = decode(&[0, 1, 0, 0, 7]).unwrap_err();
        assert!(e.contains("not a trajectory_msgs"), "{e}");
    }
}
