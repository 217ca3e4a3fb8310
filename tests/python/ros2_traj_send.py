"""Publishes trajectory_msgs/JointTrajectory on /arm/joint_trajectory from a real rclpy, for
tests/tests/ros2_node.rs.

usage: ros2_traj_send.py PLAN_JSON
PLAN_JSON: a list of messages, each {"after_s": seconds to wait after the previous one (or
after the subscriber is matched, for the first), "stamp_in_s": the header stamp this long
after publishing, on the system clock (null: stamp 0, which means now), "points":
[[time_from_start_s, [q1, q2, q3], [qd1, qd2, qd3] or null]]}.
Prints one JSON line per message: the system time it was published at and its stamp.
"""

import json
import sys
import time

import rclpy
from builtin_interfaces.msg import Duration
from rclpy.duration import Duration as RclpyDuration
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


def main():
    plan = json.loads(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("traj_sender")
    pub = node.create_publisher(JointTrajectory, "/arm/joint_trajectory", 10)
    # Discovery is two-sided: this publisher can see arm-ros2's subscriber before arm-ros2
    # has matched this publisher, and a volatile message sent in between is dropped there.
    # A /joint_states sample from arm-ros2 means its participant has matched this one's
    # endpoints (both are announced together), so the plan starts after that.
    heard = []
    node.create_subscription(JointState, "/joint_states", heard.append, 10)
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() == 0 or not heard:
        if time.monotonic() > deadline:
            raise SystemExit("arm-ros2's /arm/joint_trajectory subscriber never matched")
        rclpy.spin_once(node, timeout_sec=0.05)
    for m in plan:
        time.sleep(m["after_s"])
        msg = JointTrajectory()
        now = time.time_ns()
        stamp = 0 if m["stamp_in_s"] is None else now + int(m["stamp_in_s"] * 1e9)
        msg.header.stamp.sec = stamp // 10**9
        msg.header.stamp.nanosec = stamp % 10**9
        msg.joint_names = ["joint1", "joint2", "joint3"]
        for t, q, qd in m["points"]:
            p = JointTrajectoryPoint()
            p.positions = q
            if qd is not None:
                p.velocities = qd
            ns = round(t * 1e9)
            p.time_from_start = Duration(sec=ns // 10**9, nanosec=ns % 10**9)
            msg.points.append(p)
        pub.publish(msg)
        print(json.dumps({"published_ns": now, "stamp_ns": stamp}), flush=True)
    # Not between messages (an acknowledgement can take a heartbeat period, and the plan's
    # times are the test's), but before the node goes: every message delivered.
    if not pub.wait_for_all_acked(RclpyDuration(seconds=10)):
        raise SystemExit("arm-ros2 did not acknowledge the JointTrajectory messages within 10 s")
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
