//! `arm-ros2` in a real ROS 2 graph: a real rclpy (ROS 2 Jazzy on rmw_fastrtps_cpp, the DDS
//! a stock Jazzy uses) finds the node, reads /joint_states and (as a late joiner)
//! /robot_description, and calls the Trigger services, against armd on the simulated plant.
//! The URDF's geometry is checked by walking it in Python, joint by joint, against
//! `armctl fk`; DDS stays on loopback (checked in /proc/net/igmp).

use armd_tests::daemon::Armd;
use armd_tests::ros2::{dds_multicast_off_loopback, domain, rclpy, ros2_python, Node};
use armd_tests::{run, stderr, stdout};
use serde_json::Value;

const IN_TO_M: f64 = 0.0254;
const POSES: [[f64; 3]; 3] = [[0.3, 0.5, -0.2], [-1.0, 2.0, 1.0], [2.5, -0.4, 0.7]];

fn status(armd: &Armd) -> Value {
    let out = armd.armctl("status", &["--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    serde_json::from_str(&stdout(&out)).unwrap()
}

fn fk_m(q: [f64; 3]) -> [f64; 3] {
    let [a, b, c] = q.map(|v| v.to_string());
    let out = run("armctl", &["fk", "--json", "--", &a, &b, &c]);
    assert!(out.status.success(), "{}", stderr(&out));
    let p: Value = serde_json::from_str(&stdout(&out)).unwrap();
    ["x", "y", "z"].map(|k| p[k].as_f64().unwrap() * IN_TO_M)
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Every /tf message: one stamp, rooted at base_link, its tool0 where `armctl fk` puts
/// the tip for the /joint_states message of that stamp (1e-6 in); returns how many matched.
fn tf_matches_fk(got: &Value) -> usize {
    let states = got["joint_states"].as_array().unwrap();
    let mut matched = 0;
    for m in got["tf_tool0"].as_array().unwrap() {
        assert_eq!(m["root"], "base_link", "{m}");
        let stamps = m["stamps"].as_array().unwrap();
        assert_eq!(stamps.len(), 1, "one stamp per /tf message: {m}");
        let Some(js) = states.iter().find(|s| s["stamp_ns"] == stamps[0]) else {
            continue;
        };
        let q = floats(&js["position"]);
        let want = fk_m([q[0], q[1], q[2]]);
        let have = floats(&m["p"]);
        let err_in = have
            .iter()
            .zip(want)
            .map(|(a, b)| (a - b).abs() / IN_TO_M)
            .fold(0.0, f64::max);
        assert!(
            err_in < 1e-6,
            "tool0 {have:?} vs armctl fk {want:?} at {q:?}"
        );
        matched += 1;
    }
    matched
}

fn check(python: &std::path::Path, domain: &str, args: &[&str]) -> Value {
    let out = rclpy(python, "ros2_node_check.py", domain, args);
    assert!(
        out.status.success(),
        "rclpy: {}\n{}",
        stderr(&out),
        stdout(&out)
    );
    serde_json::from_str(&stdout(&out)).unwrap_or_else(|e| panic!("{e}: {}", stdout(&out)))
}

#[test]
fn a_stock_ros2_sees_the_arm_its_description_and_only_the_estop_without_allow_commands() {
    let Some(python) = ros2_python() else { return };
    let armd = Armd::start("ros2_node_ro", &[]);
    let domain = domain(0);
    let mut node = Node::start(&armd.prefix, &domain, &[]);
    let poses: Vec<String> = POSES
        .iter()
        .map(|q| format!("{},{},{}", q[0], q[1], q[2]))
        .collect();
    let mut args = vec!["armd", "enable", "disable", "reset", "estop"];
    args.extend(poses.iter().map(String::as_str));
    let got = check(&python, &domain, &args);
    assert!(node.alive(), "arm-ros2 exited");
    assert_eq!(
        dds_multicast_off_loopback(),
        Vec::<String>::new(),
        "DDS multicast beyond lo"
    );

    // The graph.
    assert!(
        got["nodes"]
            .as_array()
            .unwrap()
            .contains(&serde_json::json!(["armd", "/"])),
        "{}",
        got["nodes"]
    );
    assert_eq!(
        got["topics"]["/joint_states"],
        serde_json::json!(["sensor_msgs/msg/JointState"])
    );
    assert_eq!(
        got["topics"]["/robot_description"],
        serde_json::json!(["std_msgs/msg/String"])
    );

    // /joint_states: armd's joints and angles, stamped on the system clock.
    let s = status(&armd);
    let q = floats(&s["q"]);
    let states = got["joint_states"].as_array().unwrap();
    let mut lag_ns: Vec<i64> = Vec::new();
    for m in states {
        assert_eq!(m["name"], serde_json::json!(["joint1", "joint2", "joint3"]));
        assert_eq!(m["frame_id"], "base_link");
        let p = floats(&m["position"]);
        assert!(
            p.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-9),
            "{p:?} vs armctl {q:?}"
        );
        lag_ns.push(m["received_ns"].as_i64().unwrap() - m["stamp_ns"].as_i64().unwrap());
    }
    // A message cannot arrive before its sample was taken, and the promptest one shows how
    // far a stamp can be from the receiver's clock (the median would measure this busy
    // machine's scheduling of the Python receiver, not the stamps).
    lag_ns.sort_unstable();
    assert!(lag_ns[0] > -1_000_000, "a stamp in the future: {lag_ns:?}");
    assert!(
        lag_ns[0] < 50_000_000,
        "stamp to receipt, at the least {} ns: {lag_ns:?}",
        lag_ns[0]
    );

    // /robot_description: three revolute joints with the daemon's limits, and a geometry
    // whose tool frame is where `armctl fk` puts the tip.
    let joints = &got["urdf_joints"];
    let lim = &s["limits"];
    for (i, j) in ["joint1", "joint2", "joint3"].iter().enumerate() {
        assert_eq!(joints[j]["type"], "revolute", "{j}");
        let l = &joints[j]["limit"];
        let want = [
            floats(&lim["q_min_rad"])[i],
            floats(&lim["q_max_rad"])[i],
            floats(&lim["qd_max_rad_s"])[i],
            floats(&lim["tau_max_nm"])[i],
        ];
        let have = ["lower", "upper", "velocity", "effort"].map(|k| l[k].as_f64().unwrap());
        assert_eq!(have, want, "{j}");
    }
    let pose = [q[0], q[1], q[2]];
    let at_rest = floats(&got["tool0_m"]);
    let want = fk_m(pose);
    assert!(
        at_rest.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-9),
        "{at_rest:?} vs {want:?}"
    );
    // /tf: the same frames, from armd's angles.
    let matched = tf_matches_fk(&got);
    assert!(
        matched >= 10,
        "{matched} /tf messages matched a joint state: {}",
        got["tf_tool0"]
    );
    for (p, q) in got["tool0_at_m"].as_array().unwrap().iter().zip(POSES) {
        let (have, want) = (floats(p), fk_m(q));
        assert!(
            have.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-9),
            "at {q:?}: URDF {have:?}, armctl fk {want:?}"
        );
    }

    // Read-only: every command refused with the reason, but the e-stop, which takes effect.
    let answers = got["services"].as_array().unwrap();
    for a in &answers[..3] {
        assert_eq!(a["success"], false, "{a}");
        assert!(
            a["message"].as_str().unwrap().contains("--allow-commands"),
            "{a}"
        );
    }
    assert_eq!(answers[3]["success"], true, "{}", answers[3]);
    // And a trajectory is not passed on (the daemon never sees a point).
    let plan = serde_json::json!([{"after_s": 0.0, "stamp_in_s": null,
        "points": [[1.0, [0.5, q[1], q[2]], null]]}]);
    send(&python, &domain, &plan);
    std::thread::sleep(std::time::Duration::from_millis(300));
    assert_eq!(status(&armd)["trajectory"]["points_accepted"], 0);
    let s = status(&armd);
    assert_eq!(s["mode"], "e-stopped", "{s}");
    assert!(
        floats(&s["q"])
            .iter()
            .zip(&q)
            .all(|(a, b)| (a - b).abs() < 1e-9),
        "the arm moved"
    );
}

#[test]
fn with_allow_commands_the_trigger_services_enable_and_disable_the_arm() {
    let Some(python) = ros2_python() else { return };
    let armd = Armd::start("ros2_node_rw", &[]);
    let domain = domain(1);
    let _node = Node::start(&armd.prefix, &domain, &["--allow-commands"]);
    let got = check(&python, &domain, &["armd", "enable"]);
    let a = &got["services"][0];
    assert_eq!(a["success"], true, "{a}");
    assert_eq!(status(&armd)["mode"], "hold");
    // Moved away from the hanging pose, /tf follows the joints: checked at a pose where
    // every joint is off zero and link 3 is not in line with link 2.
    let out = armd.armctl(
        "move",
        &["--joint", "0.3,0.5,0.2", "--duration", "1.5", "--wait"],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let got = check(&python, &domain, &["armd"]);
    assert!(tf_matches_fk(&got) >= 10, "{}", got["tf_tool0"]);
    let q = floats(&got["joint_states"][0]["position"]);
    assert!(
        (q[0] - 0.3).abs() < 0.05 && (q[1] - 0.5).abs() < 0.05,
        "not moved: {q:?}"
    );
    let got = check(&python, &domain, &["armd", "disable"]);
    assert_eq!(got["services"][0]["success"], true, "{}", got["services"]);
    assert_eq!(status(&armd)["mode"], "disabled");
}

/// Every state sample while `f` runs (a thread drains the daemon's stream meanwhile).
fn recorded<T>(armd: &Armd, f: impl FnOnce() -> T) -> (T, Vec<armd_ipc_types::State>) {
    use std::sync::atomic::{AtomicBool, Ordering};
    let done = std::sync::Arc::new(AtomicBool::new(false));
    let stop = done.clone();
    let prefix = armd.prefix.clone();
    let (ready_tx, ready) = std::sync::mpsc::channel();
    // iceoryx2's ports stay on the thread that made them.
    let rec = std::thread::spawn(move || {
        let conn = armd_client::Connection::connect(&prefix, "ros2-traj-test").unwrap();
        let states = conn.state_subscriber_with_buffer(1024).unwrap();
        ready_tx.send(()).unwrap();
        let mut all = Vec::new();
        while !stop.load(Ordering::Acquire) {
            states.drain(|s| all.push(*s));
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        states.drain(|s| all.push(*s));
        all
    });
    ready.recv().unwrap();
    let out = f();
    done.store(true, Ordering::Release);
    (out, rec.join().unwrap())
}

/// |Δq̇_des| of joint 1 between two samples, per period between them: a cycle the host
/// delayed (missed deadlines) spans several periods of motion, which is not a jump.
fn speed_change_per_period(a: &armd_ipc_types::State, b: &armd_ipc_types::State) -> f64 {
    let periods = ((b.t_ns - a.t_ns) as f64 / 1e6).round().max(1.0);
    (b.qd_des[0] - a.qd_des[0]).abs() / periods
}

/// The largest `speed_change_per_period` between consecutive samples.
fn largest_speed_change(states: &[&armd_ipc_types::State]) -> f64 {
    states
        .windows(2)
        .map(|w| speed_change_per_period(w[0], w[1]))
        .fold(0.0, f64::max)
}

/// Publishes `plan` (ros2_traj_send.py); per message, when it was published and its
/// stamp, system clock, ns.
fn send(python: &std::path::Path, domain: &str, plan: &Value) -> Vec<(i128, i128)> {
    let out = rclpy(python, "ros2_traj_send.py", domain, &[&plan.to_string()]);
    assert!(out.status.success(), "rclpy: {}", stderr(&out));
    let ns = |v: &Value, k: &str| i128::from(v[k].as_i64().unwrap());
    stdout(&out)
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .map(|v| (ns(&v, "published_ns"), ns(&v, "stamp_ns")))
        .collect()
}

#[test]
fn joint_trajectories_from_rclpy_are_followed_replaced_without_a_stop_and_stopped_by_an_empty_one()
{
    use std::f64::consts::{FRAC_PI_2, PI};
    let Some(python) = ros2_python() else { return };
    let armd = Armd::start("ros2_node_traj", &[]);
    let domain = domain(2);
    let _node = Node::start(&armd.prefix, &domain, &["--allow-commands"]);
    let out = armd.armctl("enable", &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    let offset = armd_tests::clock_offset_ns();
    // A: stamped 0.3 s after it is published, through joint 1 = 0.6 at +1 s to 1.2 at rest
    // at +2 s (no velocities: Catmull-Rom); B, published 1.6 s after A (during A's second
    // segment, at speed), stamp 0: to 1.6 at rest 1 s later, replacing A.
    let plan = serde_json::json!([
        {"after_s": 0.0, "stamp_in_s": 0.3, "points": [
            [1.0, [0.6, PI, FRAC_PI_2], null], [2.0, [1.2, PI, FRAC_PI_2], [0.0, 0.0, 0.0]]]},
        {"after_s": 1.6, "stamp_in_s": null, "points": [[1.0, [1.6, PI, FRAC_PI_2], [0.0, 0.0, 0.0]]]},
    ]);
    let (published, states) = recorded(&armd, || {
        let p = send(&python, &domain, &plan);
        std::thread::sleep(std::time::Duration::from_millis(1500));
        p
    });
    let mono = |sys: i128| (sys - offset) as u64;
    let at = |t: u64| states.iter().min_by_key(|s| s.t_ns.abs_diff(t)).unwrap();
    // The arm is at A's first point at its time (the path passes through the points).
    let t1 = mono(published[0].1 + 1_000_000_000);
    let s1 = at(t1);
    assert!(
        s1.t_ns.abs_diff(t1) < 2_000_000,
        "no sample near the point's time"
    );
    assert!(
        (s1.q_des[0] - 0.6).abs() < 0.005,
        "at A's first point's time: {:?}",
        s1.q_des
    );
    // From there to the end of B: moving all along (no stop where B replaced A), the
    // speed continuous from one cycle to the next.
    let end_b = mono(published[1].0) + 1_000_000_000;
    let run: Vec<_> = states
        .iter()
        .filter(|s| s.t_ns >= t1 && s.t_ns + 150_000_000 <= end_b)
        .collect();
    assert!(run.len() > 1000, "{} samples", run.len());
    let slowest = run.iter().map(|s| s.qd_des[0]).fold(f64::MAX, f64::min);
    assert!(slowest > 0.05, "the speed dipped to {slowest} rad/s");
    let jump = largest_speed_change(&run);
    assert!(jump < 0.02, "speed jumped {jump} rad/s in one cycle");
    // B's end: holding its point, past where A would have stopped.
    let last = states.last().unwrap();
    assert_eq!(last.mode, armd_ipc_types::Mode::Hold.code(), "{last:?}");
    assert!((last.q_des[0] - 1.6).abs() < 1e-9, "{:?}", last.q_des);

    // C: back to 0 over 3 s; 1 s in, an empty message stops the arm where it is, smoothly.
    let plan = serde_json::json!([
        {"after_s": 0.0, "stamp_in_s": null, "points": [[3.0, [0.0, PI, FRAC_PI_2], [0.0, 0.0, 0.0]]]},
        {"after_s": 1.0, "stamp_in_s": null, "points": []},
    ]);
    let (_, states) = recorded(&armd, || {
        send(&python, &domain, &plan);
        std::thread::sleep(std::time::Duration::from_millis(1000));
    });
    let last = states.last().unwrap();
    assert_eq!(last.mode, armd_ipc_types::Mode::Hold.code(), "{last:?}");
    assert!(
        last.q_des[0] > 0.1 && last.q_des[0] < 1.5,
        "stopped partway: {:?}",
        last.q_des
    );
    let moving: Vec<_> = states
        .iter()
        .filter(|s| s.mode == armd_ipc_types::Mode::Tracking.code())
        .collect();
    let jump = largest_speed_change(&moving);
    assert!(jump < 0.05, "speed jumped {jump} rad/s in one cycle");
}

/// Runs `plan` through ros2_action_client.py; per goal, its record.
fn goals(python: &std::path::Path, domain: &str, plan: &Value) -> Vec<Value> {
    let out = rclpy(
        python,
        "ros2_action_client.py",
        domain,
        &[&plan.to_string()],
    );
    assert!(out.status.success(), "rclpy: {}", stderr(&out));
    serde_json::from_str(&stdout(&out)).unwrap()
}

/// A goal's status (action_msgs/GoalStatus), error code and error string.
fn ended(g: &Value) -> (i64, i64, &str) {
    assert_eq!(g["accepted"], true, "{g}");
    (
        g["status"].as_i64().unwrap(),
        g["error_code"].as_i64().unwrap(),
        g["error_string"].as_str().unwrap(),
    )
}

const SUCCEEDED: i64 = 4;
const CANCELED: i64 = 5;
const ABORTED: i64 = 6;

#[test]
fn follow_joint_trajectory_goals_from_rclpy_succeed_abort_on_tolerances_cancel_and_preempt() {
    use armd_ipc_types::Mode;
    use std::f64::consts::{FRAC_PI_2, PI};
    let Some(python) = ros2_python() else { return };
    let armd = Armd::start("ros2_node_action", &[]);
    let domain = domain(3);
    let _node = Node::start(&armd.prefix, &domain, &["--allow-commands"]);
    let out = armd.armctl("enable", &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    let offset = armd_tests::clock_offset_ns();
    let q = |j1: f64| serde_json::json!([j1, PI, FRAC_PI_2]);
    let rest = serde_json::json!([0.0, 0.0, 0.0]);
    let plan = serde_json::json!([
        // 0: to 0.5 in 1 s, within 0.01 rad of it within 1 s of the end.
        {"points": [[1.0, q(0.5), rest]], "goal_tolerance": [["joint1", 0.01, 0.0]],
         "goal_time_tolerance_s": 1.0},
        // 1: a path tolerance no arm keeps while moving (then 0.5 s to stop and hold).
        {"points": [[1.0, q(-0.5), rest]], "path_tolerance": [["joint1", 1e-5, 0.0]]},
        // 2: a goal tolerance no arm reaches, 0.05 s allowed after the end.
        {"after_s": 0.5, "points": [[0.6, q(0.0123456), rest]], "goal_tolerance": [["joint1", 1e-12, 0.0]],
         "goal_time_tolerance_s": 0.05},
        // 3–5: refused before anything moves.
        {"joint_names": ["a", "b", "c"], "points": [[1.0, q(0.5), null]]},
        {"stamp_in_s": -10.0, "points": [[1.0, q(0.5), null]]},
        {"points": [[1.0, q(100.0), null]]},
        // 6: canceled 0.7 s into a 2 s move (then 0.5 s to stop and hold).
        {"points": [[2.0, q(1.0), rest]], "cancel_after_s": 0.7},
        // 7, 8: a goal preempted 0.8 s in by another.
        {"after_s": 0.5, "points": [[2.0, q(-1.0), rest]], "wait": false},
        {"after_s": 0.8, "points": [[1.5, q(0.3), rest]]},
    ]);
    let (got, states) = recorded(&armd, || goals(&python, &domain, &plan));
    assert_eq!(got.len(), 9, "{got:?}");
    let mono = |g: &Value, k: &str| (i128::from(g[k].as_i64().unwrap()) - offset) as u64;
    let during = |a: u64, b: u64| states.iter().filter(move |s| s.t_ns >= a && s.t_ns <= b);
    let last_before = |t: u64| states.iter().rev().find(|s| s.t_ns <= t).unwrap();

    // 0: succeeded there; feedback at the node's 100 Hz, desired − actual = error.
    assert_eq!(ended(&got[0]), (SUCCEEDED, 0, "Goal successfully reached!"));
    let end0 = last_before(mono(&got[0], "ended_ns"));
    assert!((end0.q[0] - 0.5).abs() < 0.01, "{:?}", end0.q);
    let fb = got[0]["feedback"].as_array().unwrap();
    assert!(fb.len() >= 50, "{} feedback messages in 1 s", fb.len());
    for f in fb {
        assert_eq!(
            f["names"],
            serde_json::json!(["joint1", "joint2", "joint3"])
        );
        let [d, a, e] = ["desired", "actual", "error"].map(|k| floats(&f[k]));
        assert!((0..3).all(|j| (d[j] - a[j] - e[j]).abs() < 1e-12), "{f}");
    }

    // 1: aborted on the path tolerance at once; the arm stopped and holds short of -0.5.
    let (status, code, why) = ended(&got[1]);
    assert_eq!((status, code), (ABORTED, -4), "{why}");
    assert!(
        why.starts_with("Aborted due to path tolerance violation: joint1"),
        "{why}"
    );
    let (t1, e1) = (mono(&got[1], "answered_ns"), mono(&got[1], "ended_ns"));
    assert!(
        e1 - t1 < 500_000_000,
        "ended {} ms in",
        (e1 - t1) / 1_000_000
    );
    let stopping: Vec<_> = during(t1, mono(&got[2], "sent_ns")).collect();
    let held = stopping.last().unwrap();
    assert_eq!(held.mode, Mode::Hold.code(), "{held:?}");
    assert!(held.q_des[0] > 0.2, "went on toward -0.5: {:?}", held.q_des);
    let jump = largest_speed_change(&stopping);
    assert!(
        jump < 0.05,
        "speed jumped {jump} rad/s in one cycle while stopping"
    );

    // 2: aborted on the goal tolerance once the goal time is past, not before.
    let (status, code, why) = ended(&got[2]);
    assert_eq!((status, code), (ABORTED, -5), "{why}");
    assert!(
        why.starts_with("Aborted due to goal_time_tolerance exceeding by"),
        "{why}"
    );
    let took = mono(&got[2], "ended_ns") - mono(&got[2], "sent_ns");
    assert!(
        took >= 650_000_000,
        "ended {} ms after it was sent",
        took / 1_000_000
    );

    // 3–5: each refused with its code and reason; the arm did not move meanwhile.
    let codes: Vec<_> = got[3..6].iter().map(ended).collect();
    assert_eq!(codes[0].1, -2, "{codes:?}");
    assert!(codes[0].2.contains("joint_names"), "{codes:?}");
    assert_eq!(codes[1].1, -3, "{codes:?}");
    assert!(codes[1].2.contains("past"), "{codes:?}");
    assert_eq!(codes[2].1, -1, "{codes:?}");
    assert!(codes[2].2.contains("outside its soft limits"), "{codes:?}");
    let still = during(mono(&got[3], "sent_ns"), mono(&got[5], "ended_ns"));
    assert!(still.clone().count() > 5);
    assert!(still
        .clone()
        .all(|s| s.mode == Mode::Hold.code() && s.qd_des == [0.0; 3]));

    // 6: canceled (the cancel accepted for that goal), stopped smoothly partway, holding.
    assert_eq!(ended(&got[6]).0, CANCELED, "{}", got[6]);
    assert_eq!(
        (
            got[6]["cancel_return_code"].as_i64(),
            got[6]["canceling"].as_i64()
        ),
        (Some(0), Some(1))
    );
    let after = last_before(mono(&got[7], "sent_ns"));
    assert_eq!(after.mode, Mode::Hold.code());
    assert!(
        after.q_des[0] > 0.05 && after.q_des[0] < 0.9,
        "{:?}",
        after.q_des
    );
    let stop: Vec<_> = during(mono(&got[6], "answered_ns"), mono(&got[7], "sent_ns")).collect();
    let jump = largest_speed_change(&stop);
    assert!(
        jump < 0.05,
        "speed jumped {jump} rad/s in one cycle while stopping"
    );

    // 7, 8: the first aborted as preempted; the second replaced it without a stop (the
    // daemon tracking throughout, the speed continuous) and succeeded at 0.3.
    let (status, code, why) = ended(&got[7]);
    assert_eq!(
        (status, code, why),
        (
            ABORTED,
            -1,
            "Current goal preempted by new incoming action."
        )
    );
    assert_eq!(ended(&got[8]).0, SUCCEEDED, "{}", got[8]);
    let through: Vec<_> = during(
        mono(&got[7], "answered_ns") + 50_000_000,
        mono(&got[8], "answered_ns") + 1_400_000_000,
    )
    .collect();
    assert!(through.len() > 1500, "{} samples", through.len());
    assert!(through.iter().all(|s| s.mode == Mode::Tracking.code()));
    let jump = largest_speed_change(&through);
    assert!(
        jump < 0.05,
        "speed jumped {jump} rad/s in one cycle at the preemption"
    );
    let last = states.last().unwrap();
    assert!((last.q[0] - 0.3).abs() < 0.01, "{:?}", last.q);
}

#[test]
fn goals_are_refused_naming_why_while_read_only_disabled_or_held_and_nothing_moves() {
    use std::f64::consts::{FRAC_PI_2, PI};
    let Some(python) = ros2_python() else { return };
    let armd = Armd::start("ros2_node_action_no", &[]);
    let (ro, rw) = (domain(4), domain(5));
    let _read_only = Node::start(&armd.prefix, &ro, &[]);
    let _allowed = Node::start(&armd.prefix, &rw, &["--allow-commands"]);
    let plan = serde_json::json!([{"points": [[1.0, [0.5, PI, FRAC_PI_2], null]]}]);
    let before = status(&armd);
    let got = goals(&python, &rw, &plan);
    let (status_code, code, why) = ended(&got[0]);
    assert_eq!((status_code, code), (ABORTED, -1), "{why}");
    assert!(why.starts_with("armd is disabled"), "{why}");
    let out = armd.armctl("enable", &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    let got = goals(&python, &ro, &plan);
    let (_, code, why) = ended(&got[0]);
    assert_eq!(code, -1, "{why}");
    assert!(
        why.contains("read-only") && why.contains("--allow-commands"),
        "{why}"
    );
    // Control held by another client (this test): the daemon's reason.
    let conn = armd_client::Connection::connect(&armd.prefix, "ros2-holder").unwrap();
    let timeout = std::time::Duration::from_secs(2);
    let reply = conn.request(armd_client::take_control(), timeout).unwrap();
    let token = armd_client::check(&reply).unwrap().token;
    let got = goals(&python, &rw, &plan);
    let (_, code, why) = ended(&got[0]);
    assert_eq!(code, -1, "{why}");
    assert!(why.contains("control is held by another client"), "{why}");
    conn.request(armd_client::release_control(token), timeout)
        .unwrap();
    let after = status(&armd);
    assert_eq!(after["mode"], "hold");
    let (a, b) = (floats(&after["q"]), floats(&before["q"]));
    assert!(
        (0..3).all(|j| (a[j] - b[j]).abs() < 1e-6),
        "the arm moved: {b:?} → {a:?}"
    );
}
