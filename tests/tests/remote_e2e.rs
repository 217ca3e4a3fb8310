//! armd over Zenoh: a real daemon, a real `arm-zenoh` on a loopback port, and clients that
//! reach it only through the network: `armctl --remote`, and Zenoh's own Python binding,
//! which decodes what the bridge publishes without the project's code (the State by the
//! README's offsets, the ROS 2 JointState by rosbags, the GID by xxhash).

use armd_tests::bridge::{python_has_zenoh, Bridge};
use armd_tests::daemon::Armd;
use armd_tests::{bin, stderr, stdout};
use serde_json::Value;
use std::process::Command;

fn armctl_remote(b: &Bridge, sub: &str, args: &[&str]) -> std::process::Output {
    Command::new(bin("armctl"))
        .arg(sub)
        .args(b.remote_args())
        .args(args)
        .output()
        .expect("spawn armctl")
}

fn json(o: &std::process::Output) -> Value {
    assert!(o.status.success(), "{}{}", stdout(o), stderr(o));
    serde_json::from_str(&stdout(o)).unwrap_or_else(|e| panic!("{e}: {}", stdout(o)))
}

fn keys(v: &Value) -> Vec<String> {
    let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
    k.sort();
    k
}

#[test]
fn armctl_remote_prints_what_armctl_prints_locally_and_commands_the_same_daemon() {
    let armd = Armd::start("remote_armctl", &[]);
    let bridge = Bridge::start(&armd.prefix, "remote_armctl", &[]);
    let local = json(&armd.armctl("status", &["--json"]));
    let remote = json(&armctl_remote(&bridge, "status", &["--json"]));
    assert_eq!(keys(&local), keys(&remote), "the same JSON object");
    for k in [
        "mode",
        "controller",
        "faults",
        "control",
        "gains",
        "traj_capacity",
    ] {
        assert_eq!(local[k], remote[k], "{k}");
    }
    assert!(
        remote["seq"].as_u64() > local["seq"].as_u64(),
        "a newer state"
    );
    assert!(remote["timing"].is_object() && remote["ipc"].is_object());

    // Commands through the bridge reach the daemon: the local view shows their effect.
    let o = armctl_remote(&bridge, "enable", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = armctl_remote(
        &bridge,
        "move",
        &["--joint", "0.2,2.9,1.4", "--duration", "0.5", "--wait"],
    );
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("done in"), "{}", stdout(&o));
    let after = json(&armd.armctl("status", &["--json"]));
    assert_eq!(after["mode"], "hold");
    let q: Vec<f64> = after["q_des"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for (got, want) in q.iter().zip([0.2, 2.9, 1.4]) {
        assert!((got - want).abs() < 1e-9, "q_des {q:?}");
    }
    // A refusal is the daemon's, worded as locally, exit 2.
    let o = armctl_remote(&bridge, "reset", &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("reset refused"), "{}", stderr(&o));
    // `watch` over the network: lines with increasing sequence numbers.
    let o = armctl_remote(&bridge, "watch", &["--count", "3", "--json"]);
    let seqs: Vec<u64> = stdout(&o)
        .lines()
        .map(|l| {
            serde_json::from_str::<Value>(l).unwrap()["seq"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert_eq!(seqs.len(), 3, "{}", stderr(&o));
    assert!(seqs.windows(2).all(|w| w[1] > w[0]), "{seqs:?}");
}

#[test]
fn a_missing_bridge_or_robot_is_named_and_exits_1() {
    let armd = Armd::start("remote_missing", &[]);
    let bridge = Bridge::start(&armd.prefix, "remote_missing", &[]);
    let o = Command::new(bin("armctl"))
        .args([
            "status",
            "--remote",
            &bridge.endpoint,
            "--robot",
            "elsewhere",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("no arm-zenoh serves robot `elsewhere`"),
        "{}",
        stderr(&o)
    );
    let closed = format!("tcp/127.0.0.1:{}", armd_tests::bridge::free_port());
    let o = Command::new(bin("armctl"))
        .args(["status", "--remote", &closed])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains(&closed), "{}", stderr(&o));
    assert!(
        !stderr(&o).contains(".rs:"),
        "no source locations: {}",
        stderr(&o)
    );
}

#[test]
fn zenohs_python_binding_decodes_the_state_and_ros2s_joint_states_independently() {
    if !python_has_zenoh() {
        return;
    }
    let armd = Armd::start("remote_python", &[]);
    let bridge = Bridge::start(&armd.prefix, "remote_python", &["--ros-domain", "3"]);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/python/remote_check.py");
    let o = Command::new("python3")
        .args([script, &bridge.endpoint, &bridge.robot, "3", "50"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}\n{}", stderr(&o), bridge.log());
    let r: Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    let states = r["states"].as_array().unwrap();
    let joints = r["joints"].as_array().unwrap();
    assert_eq!((states.len(), joints.len()), (50, 50), "{r}");
    // The State: its size and encoding, consecutive cycles, the arm at home.
    let seq: Vec<u64> = states.iter().map(|s| s["seq"].as_u64().unwrap()).collect();
    assert!(
        seq.windows(2).all(|w| w[1] == w[0] + 1),
        "every sample, in order: {seq:?}"
    );
    assert_eq!(states[0]["len"], 288);
    assert!(
        states[0]["encoding"]
            .as_str()
            .unwrap()
            .ends_with(";armd.State.v5"),
        "{}",
        states[0]["encoding"]
    );
    // JointState: the key carries the hash rosbags computes; names, positions.
    let hash = r["js_hash"].as_str().unwrap();
    let key = format!("3/joint_states/sensor_msgs::msg::dds_::JointState_/{hash}");
    let offset = armd_tests::clock_offset_ns();
    let mut matched = 0;
    for j in joints {
        assert_eq!(j["key"].as_str().unwrap(), key);
        assert_eq!(
            j["names"],
            serde_json::json!(["joint1", "joint2", "joint3"])
        );
        assert_eq!(
            (j["velocity_len"].as_u64(), j["effort_len"].as_u64()),
            (Some(3), Some(3))
        );
        // The header stamp is the system-clock instant of the daemon's sample (ROS time,
        // as tf2 and RViz expect): less the clocks' offset, the State of the same cycle.
        let mono = j["stamp_ns"].as_i64().unwrap() as i128 - offset;
        let same_cycle = states
            .iter()
            .find(|s| (i128::from(s["t_ns"].as_u64().unwrap()) - mono).abs() < 500_000);
        if let Some(s) = same_cycle {
            assert_eq!(j["position"], serde_json::json!(s["q"]));
            matched += 1;
        }
        assert_eq!(
            (j["att_len"].as_u64(), j["att_len_byte"].as_u64()),
            (Some(33), Some(16))
        );
        assert_eq!(
            j["att_gid"], r["mp_gid"],
            "GID = XXH3-128 of the publisher's token"
        );
        let age = r["wall_ns"].as_i64().unwrap() - j["att_ts"].as_i64().unwrap();
        assert!(
            (0..60_000_000_000).contains(&age),
            "source time is the wall clock: {age} ns"
        );
    }
    assert!(
        matched >= 40,
        "{matched} of 50 JointStates matched a State by stamp less the clock offset"
    );
    let att: Vec<i64> = joints
        .iter()
        .map(|j| j["att_seq"].as_i64().unwrap())
        .collect();
    assert!(
        att.windows(2).all(|w| w[1] == w[0] + 1),
        "attachment sequence numbers {att:?}"
    );
    // The graph: a node token and a publisher token, as rmw_zenoh declares them.
    let tokens: Vec<&str> = r["tokens"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    assert!(
        tokens
            .iter()
            .any(|t| t.starts_with("@ros2_lv/3/") && t.ends_with("/0/0/NN/%/%/arm_zenoh")),
        "{tokens:?}"
    );
    assert!(
        tokens.iter().any(|t| t
            .contains("/MP/%/%/arm_zenoh/%joint_states/sensor_msgs::msg::dds_::JointState_/")
            && t.contains(hash)),
        "{tokens:?}"
    );
    assert!(
        tokens.iter().any(|t| t.contains(
            "/0/2/MS/%/%/arm_zenoh/%arm%joint_trajectory/trajectory_msgs::msg::dds_::JointTrajectory_/RIHS01_"
        )),
        "the trajectory subscription's token: {tokens:?}"
    );
    assert_eq!(
        r["alive"],
        serde_json::json!([format!("armd/{}/alive", bridge.robot)])
    );
}
