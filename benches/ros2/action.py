"""A 10 s trajectory through /arm/follow_joint_trajectory against the same path from
arm-traj, measured in one run on the simulated arm.

  .venv-ros2/bin/python benches/ros2/action.py [TARGET_DIR]

TARGET_DIR holds the built armd, arm-ros2, arm-traj, arm-logger and armctl (default
target/release); the tests' venv (tests/python/ros2-venv.sh) supplies rclpy and
control_msgs (run it with the variables tests/src/ros2.rs sets, or from the repository
root, where this script sets them). First `arm-traj circle` runs the report's circle
(10 s, with its lead-in) while arm-logger records every state sample; the desired path
the daemon followed (q, q̇, q̈ of every 20 ms) becomes one FollowJointTrajectory goal,
sent by an rclpy ActionClient to a daemon started afresh (the same start pose and
controller state), recorded the same way. Prints a
Markdown table: the tip's RMS error (|tip − tip_des|, every sample while the path moves)
of both runs and their ratio, and the goal's result.
"""

import csv
import glob
import math
import os
import signal
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
VENV = os.path.join(ROOT, ".venv-ros2")
INTERFACES = os.path.join(VENV, "interfaces")
os.environ.setdefault("ROS_DOMAIN_ID", "78")
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
sys.path.insert(0, os.path.join(INTERFACES, "lib/python3.11/site-packages"))

import rclpy  # noqa: E402
from builtin_interfaces.msg import Duration  # noqa: E402
from control_msgs.action import FollowJointTrajectory  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from trajectory_msgs.msg import JointTrajectoryPoint  # noqa: E402

PREFIX = "bench-action/"
EVERY_S = 0.02
LEAD_S = 0.5


def run(target, *args, **kw):
    return subprocess.run([f"{target}/{args[0]}", "--prefix", PREFIX, *args[1:]],
                          capture_output=True, text=True, check=True, **kw)


def recording(target, out):
    return subprocess.Popen([f"{target}/arm-logger", "--prefix", PREFIX, "--out", out,
                             "--format", "csv"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def rows(logger, out):
    logger.send_signal(signal.SIGINT)
    logger.wait(timeout=20)
    (path,) = glob.glob(f"{out}/*.csv")
    with open(path) as f:
        return [{k: float(v) if k != "mode" else v for k, v in r.items()}
                for r in csv.DictReader(f)]


def moving(rs):
    """The samples from the first to the last whose desired speed is not zero."""
    idx = [i for i, r in enumerate(rs)
           if max(abs(r[f"qd_des{j}"]) for j in (1, 2, 3)) > 1e-6]
    return rs[idx[0]:idx[-1] + 1]


def tip_rms(rs):
    sq = [sum((r[k] - r[f"{k}_des"]) ** 2 for k in ("x", "y", "z")) for r in rs]
    return math.sqrt(sum(sq) / len(sq))


def goal_of(path):
    goal = FollowJointTrajectory.Goal()
    goal.trajectory.joint_names = ["joint1", "joint2", "joint3"]
    t0 = path[0]["t"]
    next_t = t0
    for r in path:
        if r["t"] + 1e-9 < next_t:
            continue
        next_t += EVERY_S
        t = r["t"] - t0 + LEAD_S
        p = JointTrajectoryPoint(
            positions=[r[f"q_des{j}"] for j in (1, 2, 3)],
            velocities=[r[f"qd_des{j}"] for j in (1, 2, 3)],
            accelerations=[r[f"qdd_des{j}"] for j in (1, 2, 3)],
            time_from_start=Duration(sec=round(t * 1e9) // 10**9,
                                     nanosec=round(t * 1e9) % 10**9))
        goal.trajectory.points.append(p)
    # At rest at the end, as the path ends.
    last = goal.trajectory.points[-1]
    last.velocities = [0.0] * 3
    last.accelerations = [0.0] * 3
    return goal


def follow(goal):
    rclpy.init()
    node = rclpy.create_node("bench_fjt")
    client = ActionClient(node, FollowJointTrajectory, "/arm/follow_joint_trajectory")
    assert client.wait_for_server(timeout_sec=20), "no action server"
    sent = client.send_goal_async(goal)
    rclpy.spin_until_future_complete(node, sent, timeout_sec=20)
    result = sent.result().get_result_async()
    rclpy.spin_until_future_complete(node, result, timeout_sec=60)
    r = result.result()
    node.destroy_node()
    rclpy.shutdown()
    return r.status, r.result.error_code, r.result.error_string


class Armd:
    """armd (the simulated arm, from power-on) and arm-ros2 beside it, enabled."""

    def __init__(self, target):
        self.target = target
        self.daemon = subprocess.Popen([f"{target}/armd", "--prefix", PREFIX, "--no-mlock"],
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(1.0)
        self.node = subprocess.Popen(
            [f"{target}/arm-ros2", "--prefix", PREFIX, "--allow-commands"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        run(target, "armctl", "enable")

    def __enter__(self):
        return self

    def __exit__(self, *_):
        for p in (self.node, self.daemon):
            p.send_signal(signal.SIGINT)
            p.wait(timeout=20)


def main():
    target = sys.argv[1] if len(sys.argv) > 1 else "target/release"
    work = f"/tmp/armd-bench-action-{os.getpid()}"
    try:
        # Each run on a daemon of its own, from power-on: the same start pose, and the
        # controller's state (the integral) the same.
        with Armd(target):
            logger = recording(target, f"{work}/traj")
            time.sleep(0.5)
            run(target, "arm-traj", "circle", "--no-progress")
            time.sleep(0.3)
            ref = moving(rows(logger, f"{work}/traj"))
        goal = goal_of(ref)
        with Armd(target):
            logger = recording(target, f"{work}/action")
            time.sleep(0.5)
            status, code, why = follow(goal)
            time.sleep(0.3)
            got = moving(rows(logger, f"{work}/action"))
    finally:
        subprocess.run(["rm", "-rf", work])

    # The same window: the goal's first 0.5 s (from the held pose to its first point)
    # moves a little too, so both end where their paths end and last as long as arm-traj's.
    span = ref[-1]["t"] - ref[0]["t"]
    got = [r for r in got if r["t"] >= got[-1]["t"] - span - 1e-9]
    a, b = tip_rms(ref), tip_rms(got)
    print(f"{len(goal.trajectory.points)} points every {EVERY_S * 1e3:.0f} ms; "
          f"goal status {status}, error_code {code} ({why!r}); "
          f"moving {ref[-1]['t'] - ref[0]['t']:.2f} s vs {got[-1]['t'] - got[0]['t']:.2f} s")
    print()
    print("| path | tip RMS error | samples |")
    print("|---|---:|---:|")
    print(f"| arm-traj circle | {a * 1e3:.3f} mil (1e-3 in) | {len(ref)} |")
    print(f"| the same path through the action | {b * 1e3:.3f} mil | {len(got)} |")
    print(f"| ratio | {b / a:.3f}× | |")


if __name__ == "__main__":
    main()
