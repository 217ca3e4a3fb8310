//! The node: one loop at `--rate-hz` that publishes the newest state as /joint_states,
//! judges the running action goal on every state sample, and answers the Trigger services
//! and the action; ros2-client's spinner (discovery, the ROS graph) runs on a thread of its
//! own. The daemon's loop neither knows nor waits for any of it.

use crate::action::{self, FollowJointTrajectory};
use crate::cli::Cli;
use crate::control::Control;
use crate::dds::Env;
use crate::msgs::Time;
use crate::msgs::{
    Header, JointState, JointTrajectory, TfMessage, TriggerRequest, TriggerResponse,
};
use crate::urdf::{self, BASE_FRAME, JOINTS};
use anyhow::{anyhow, Context as _};
use armd_client::clock::{self, WallClock};
use armd_client::{Connection, StateSubscriber};
use armd_config::Config;
use armd_ipc_types::{CommandCode, State};
use ros2_client::action::{ActionServerQosPolicies, AsyncActionServer};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    ActionTypeName, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Server, ServiceMapping, ServiceTypeName, Subscription,
};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

const CLIENT_NAME: &str = "arm-ros2";
/// The longest the loop sleeps: how long a service request may wait at most.
const MAX_SLEEP: Duration = Duration::from_millis(5);
/// How long after a sample's time the daemon has published it (its cycle takes tens of µs;
/// a later wake-up only ages the message).
const PUBLISHED_AFTER_NS: u64 = 150_000;
/// How soon to look again when the due sample was not there yet.
const RETRY: Duration = Duration::from_micros(200);

/// The Trigger services: their name under the node, the command, and whether they are
/// served without `--allow-commands` (only the e-stop: stopping is always allowed).
const TRIGGERS: [(&str, CommandCode, bool); 4] = [
    ("enable", CommandCode::Enable, false),
    ("disable", CommandCode::Disable, false),
    ("estop", CommandCode::EStop, true),
    ("reset", CommandCode::Reset, false),
];

type Trigger = Server<TriggerRequest, TriggerResponse>;

fn ros<E: std::error::Error + Send + Sync + 'static>(
    what: &str,
) -> impl Fn(E) -> anyhow::Error + '_ {
    move |e| anyhow::Error::new(e).context(format!("ROS 2: cannot create {what}"))
}

pub fn run(cli: &Cli, cfg: &Config, env: &Env, stop: &AtomicBool) -> anyhow::Result<()> {
    let conn = Connection::connect(&cli.prefix, CLIENT_NAME)?;
    let timeout = Duration::from_millis(cli.timeout_ms);
    let limits = conn.limits(timeout)?.ok_or_else(|| {
        anyhow!(
            "the daemon on prefix {:?} published no limits within {timeout:?}",
            cli.prefix
        )
    })?;
    let states = conn.state_subscriber()?;

    let context = env.context()?;
    let name = NodeName::new(&cli.namespace, &cli.node_name)
        .with_context(|| format!("bad node name {:?} in {:?}", cli.node_name, cli.namespace))?;
    let mut node = context
        .new_node(name, NodeOptions::new().enable_rosout(false))
        .map_err(ros("the node"))?;
    let spinner = node.spinner().map_err(ros("the node's spinner"))?;
    std::thread::Builder::new()
        .name("ros2-spinner".into())
        .spawn(move || futures::executor::block_on(spinner.spin()))
        .context("cannot start the spinner thread")?;

    let description = latched(&mut node, "robot_description", "std_msgs", "String")?;
    description
        .publish(urdf::urdf(cfg.model.link_length_in, &limits))
        .context("cannot publish /robot_description")?;
    let joint_states = joint_states(&mut node)?;
    let tf = if cli.no_tf {
        None
    } else {
        Some(tf_publisher(&mut node)?)
    };
    let private = private_namespace(&cli.namespace, &cli.node_name);
    let servers = TRIGGERS
        .iter()
        .map(|(base, _, _)| trigger(&mut node, &private, base))
        .collect::<anyhow::Result<Vec<_>>>()?;
    eprintln!(
        "arm-ros2: node {private} on ROS_DOMAIN_ID {}{}, /joint_states at {} Hz; commands {}",
        env.domain_id,
        if env.localhost_only {
            " (localhost only)"
        } else {
            ""
        },
        cli.rate_hz,
        if cli.allow_commands {
            "allowed"
        } else {
            "refused but e-stop (--allow-commands)"
        }
    );

    let trajectories = trajectory_subscription(&mut node)?;
    let mut follow = FollowJointTrajectory::new(action_server(&mut node)?, cli.tolerances());
    let mut control = Control::new(&conn, timeout, cli.allow_commands, limits);
    let mut clock = WallClock::new();
    let mut pace = Pace::new(cli.rate_hz);
    while !stop.load(Ordering::Relaxed) {
        if let Some(now) = pace.newest {
            if let Some(msg) = newest(&trajectories) {
                topic_trajectory(&msg, &now, &mut control, &mut follow, clock.offset_ns());
            }
            follow.take_goals(&mut control, &now, clock.offset_ns());
        }
        follow.take_cancels(&mut control);
        if let Some(s) = pace.due(&states, |s| follow.watch(s, &mut control)) {
            let stamp_ns = clock.stamp_ns(s.t_ns);
            // A full writer queue is DDS's to resolve; the next state follows a period later.
            let _ = joint_states.publish(joint_state(&s, stamp_ns));
            if let Some(tf) = &tf {
                let q_tf = crate::tf::transforms(s.q, cfg.model.link_length_in, stamp_ns);
                let _ = tf.publish(q_tf);
            }
            follow.feedback(&s, stamp_ns);
        }
        follow.send_results();
        for (server, (_, code, always)) in servers.iter().zip(TRIGGERS) {
            serve(server, || control.command(code, always));
        }
        std::thread::sleep(pace.wait());
    }
    // Control given back, if held: the arm comes to rest and holds.
    let _ = control.stop();
    Ok(())
}

/// Which state samples become messages: one per `1 / rate` of the daemon's time, on a grid,
/// published as soon as it is read (not the newest at a timer of our own, which would add
/// up to a period of age).
struct Pace {
    period_ns: u64,
    next_ns: u64,
    /// The newest sample read: where a trajectory starts from.
    newest: Option<State>,
}

impl Pace {
    fn new(rate_hz: f64) -> Self {
        Self {
            period_ns: (1e9 / rate_hz).round() as u64,
            next_ns: 0,
            newest: None,
        }
    }

    /// How long to sleep: until the due sample has been published (the daemon's clock is
    /// this machine's CLOCK_MONOTONIC), so that it is published within a fraction of a
    /// millisecond and the loop wakes once per message, not once per daemon cycle.
    fn wait(&self) -> Duration {
        let now = clock::monotonic_ns();
        let ready = self.next_ns + PUBLISHED_AFTER_NS;
        if self.next_ns == 0 || ready <= now {
            return RETRY;
        }
        Duration::from_nanos(ready - now).min(MAX_SLEEP)
    }

    /// The newest unread sample if one is due (the older unread ones are not published);
    /// `each` sees every unread sample, oldest first.
    fn due(&mut self, states: &StateSubscriber, mut each: impl FnMut(&State)) -> Option<State> {
        let mut last = None;
        states.drain(|s| {
            each(s);
            last = Some(*s);
        });
        let s = last?;
        self.newest = Some(s);
        if s.t_ns < self.next_ns {
            return None;
        }
        // On the grid after `s`; after a stall, from `s` on (no burst of old samples).
        self.next_ns = if s.t_ns - self.next_ns < self.period_ns {
            self.next_ns + self.period_ns
        } else {
            s.t_ns + self.period_ns
        };
        Some(s)
    }
}

/// A /arm/joint_trajectory message: followed (replacing a running action goal, which ends
/// aborted, as in joint_trajectory_controller), or, empty, a smooth stop.
fn topic_trajectory(
    msg: &JointTrajectory,
    now: &State,
    control: &mut Control,
    follow: &mut FollowJointTrajectory,
    offset_ns: i128,
) {
    let done = if msg.points.is_empty() {
        control
            .stop()
            .map(|()| "empty: the arm stops and holds".to_string())
    } else {
        control
            .trajectory(msg, now, offset_ns)
            .map(|s| {
                format!(
                    "{} points sent, replacing what ran, ending {:.3} s from now",
                    s.points,
                    s.end_ns.saturating_sub(now.t_ns) as f64 * 1e-9
                )
            })
            .map_err(String::from)
    };
    match done {
        Ok(what) => {
            follow.replaced_by_topic();
            eprintln!("arm-ros2: /arm/joint_trajectory: {what}");
        }
        Err(why) => eprintln!("arm-ros2: /arm/joint_trajectory refused: {why}"),
    }
}

/// /arm/follow_joint_trajectory with rclcpp_action's default QoS: the services reliable,
/// volatile, keep last 10, the feedback the same, the status transient local, keep last 1.
fn action_server(node: &mut Node) -> anyhow::Result<action::Server> {
    let service = reliable(Durability::Volatile, 10);
    let qos = ActionServerQosPolicies {
        goal_service: service.clone(),
        result_service: service.clone(),
        cancel_service: service.clone(),
        feedback_publisher: service,
        status_publisher: reliable(Durability::TransientLocal, 1),
    };
    let name = Name::new("/arm", "follow_joint_trajectory")
        .map_err(ros("/arm/follow_joint_trajectory"))?;
    let server = node
        .create_action_server(
            ServiceMapping::Enhanced,
            &name,
            &ActionTypeName::new("control_msgs", "FollowJointTrajectory"),
            qos,
        )
        .map_err(ros("/arm/follow_joint_trajectory"))?;
    Ok(AsyncActionServer::new(server))
}

/// The newest message waiting on `sub` (older ones are replaced by it anyway, as a newer
/// JointTrajectory replaces an older one in joint_trajectory_controller).
fn newest(sub: &Subscription<JointTrajectory>) -> Option<JointTrajectory> {
    let mut last = None;
    while let Ok(Some((m, _))) = sub.take() {
        last = Some(m);
    }
    last
}

/// /arm/joint_trajectory, as joint_trajectory_controller of a controller named `arm`
/// subscribes it: reliable, volatile, keep last 10.
fn trajectory_subscription(node: &mut Node) -> anyhow::Result<Subscription<JointTrajectory>> {
    let topic = node
        .create_topic(
            &Name::new("/arm", "joint_trajectory").map_err(ros("/arm/joint_trajectory"))?,
            MessageTypeName::new("trajectory_msgs", "JointTrajectory"),
            &reliable(Durability::Volatile, 10),
        )
        .map_err(ros("/arm/joint_trajectory"))?;
    node.create_subscription(&topic, None)
        .map_err(ros("/arm/joint_trajectory"))
}

/// Answers every request waiting on `server` with `answer()`.
fn serve(server: &Trigger, mut answer: impl FnMut() -> TriggerResponse) {
    while let Ok(Some((id, _))) = server.receive_request() {
        // A client that left before its answer is not the node's problem.
        let _ = server.send_response(id, answer());
    }
}

/// The node's private namespace (`~` in rclpy): `/<namespace>/<node>`.
fn private_namespace(namespace: &str, node: &str) -> String {
    let ns = namespace.trim_end_matches('/');
    format!("{ns}/{node}")
}

/// sensor_msgs/JointState of `s`: armd's joint angles, the filtered velocity and the
/// commanded torque as effort, stamped with the sample's system-clock time.
pub fn joint_state(s: &State, stamp_ns: i64) -> JointState {
    JointState {
        header: Header {
            stamp: Time::from_nanos(stamp_ns),
            frame_id: BASE_FRAME.to_string(),
        },
        name: JOINTS.iter().map(|j| j.to_string()).collect(),
        position: s.q.to_vec(),
        velocity: s.qd.to_vec(),
        effort: s.tau.to_vec(),
    }
}

/// Reliable, keeping the last `depth` samples.
fn reliable(durability: Durability, depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(durability)
        .history(History::KeepLast { depth })
}

/// /joint_states with joint_state_broadcaster's QoS: reliable, volatile, keep last 10.
fn joint_states(node: &mut Node) -> anyhow::Result<Publisher<JointState>> {
    let qos = reliable(Durability::Volatile, 10);
    let topic = node
        .create_topic(
            &Name::new("/", "joint_states").map_err(ros("/joint_states"))?,
            MessageTypeName::new("sensor_msgs", "JointState"),
            &qos,
        )
        .map_err(ros("/joint_states"))?;
    node.create_publisher(&topic, None)
        .map_err(ros("/joint_states"))
}

/// /tf with tf2's QoS (robot_state_publisher's): reliable, volatile, keep last 100.
fn tf_publisher(node: &mut Node) -> anyhow::Result<Publisher<TfMessage>> {
    let topic = node
        .create_topic(
            &Name::new("/", "tf").map_err(ros("/tf"))?,
            MessageTypeName::new("tf2_msgs", "TFMessage"),
            &reliable(Durability::Volatile, 100),
        )
        .map_err(ros("/tf"))?;
    node.create_publisher(&topic, None).map_err(ros("/tf"))
}

/// A topic that keeps its last message for late joiners (robot_state_publisher's QoS for
/// /robot_description: reliable, transient local, keep last 1).
fn latched(node: &mut Node, base: &str, pkg: &str, ty: &str) -> anyhow::Result<Publisher<String>> {
    let qos = reliable(Durability::TransientLocal, 1);
    let topic = node
        .create_topic(
            &Name::new("/", base).map_err(ros(base))?,
            MessageTypeName::new(pkg, ty),
            &qos,
        )
        .map_err(ros(base))?;
    node.create_publisher(&topic, None).map_err(ros(base))
}

/// A std_srvs/Trigger server `<private>/<base>`, with rclpy's default service QoS.
fn trigger(node: &mut Node, private: &str, base: &str) -> anyhow::Result<Trigger> {
    let qos = reliable(Durability::Volatile, 10);
    let name = Name::new(private, base).map_err(ros(base))?;
    node.create_server(
        ServiceMapping::Enhanced,
        &name,
        &ServiceTypeName::new("std_srvs", "Trigger"),
        qos.clone(),
        qos,
    )
    .map_err(ros(base))
}
