"""/joint_states latency and arm-ros2's cost, beside rclpy's own, measured in one run.

  .venv-ros2/bin/python benches/ros2/latency.py [TARGET_DIR] [SECONDS]

TARGET_DIR holds the built armd and arm-ros2 (default target/release). Prints a Markdown
table: the age of a /joint_states message at an rclpy callback (receipt on the system
clock minus header.stamp), first for rclpy's own publisher (stamped just before
publish, 100 Hz, another process) and then for arm-ros2 (stamped with the daemon's
sample time, so it includes the daemon → arm-ros2 hop), their ratio; arm-ros2's CPU
and RSS at 100 Hz and at 1 kHz. Everything on ROS_DOMAIN_ID 77, discovery on localhost.
"""

import json
import os
import statistics
import subprocess
import sys
import time

os.environ["ROS_DOMAIN_ID"] = "77"
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

import rclpy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

PUBLISHER = """
import time, rclpy
from sensor_msgs.msg import JointState
rclpy.init(); n = rclpy.create_node("ref_pub")
p = n.create_publisher(JointState, "/ref_joint_states", 10)
while True:
    m = JointState(); m.name = ["joint1", "joint2", "joint3"]
    m.position = [0.0, 3.14, 1.57]; m.velocity = [0.0] * 3; m.effort = [0.0] * 3
    t = time.time_ns(); m.header.stamp.sec = t // 10**9; m.header.stamp.nanosec = t % 10**9
    p.publish(m); time.sleep(0.01)
"""


def ages(node, topic, seconds):
    got = []

    def cb(m):
        got.append(time.time_ns() - (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec))

    sub = node.create_subscription(JointState, topic, cb, 10)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_subscription(sub)
    return got[len(got) // 10:]  # the first tenth is discovery settling


def q(v, p):
    v = sorted(v)
    return v[min(len(v) - 1, int(p * (len(v) - 1)))]


def cpu_s(pid):
    f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def rss_kib(pid):
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def cycle_cpu_us(target, prefix, seconds):
    """The daemon's cycle CPU time per sample of `armctl watch --json` (500 a second)."""
    n = str(int(seconds * 500))
    out = subprocess.run([f"{target}/armctl", "watch", "--prefix", prefix, "--json",
                          "--rate", "500", "--count", n], capture_output=True, text=True)
    return [json.loads(line)["cycle_cpu_ns"] / 1e3 for line in out.stdout.splitlines()]


def main():
    target = sys.argv[1] if len(sys.argv) > 1 else "target/release"
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 10.0
    prefix = f"bench_ros2_{os.getpid()}/"
    rclpy.init()
    node = rclpy.create_node("latency_probe")
    rows = []

    ref = subprocess.Popen([sys.executable, "-c", PUBLISHER])
    time.sleep(2)
    own = ages(node, "/ref_joint_states", seconds)
    ref.kill()

    armd = subprocess.Popen([f"{target}/armd", "--prefix", prefix],
                            stderr=subprocess.DEVNULL)
    time.sleep(2)
    alone = cycle_cpu_us(target, prefix, seconds)
    for rate in (100, 1000):
        node_proc = subprocess.Popen([f"{target}/arm-ros2", "--prefix", prefix,
                                      "--rate-hz", str(rate)], stderr=subprocess.DEVNULL)
        time.sleep(2)
        c0, t0 = cpu_s(node_proc.pid), time.monotonic()
        watch = subprocess.Popen([f"{target}/armctl", "watch", "--prefix", prefix, "--json",
                                  "--rate", "500", "--count", str(int(seconds * 450))],
                                 stdout=subprocess.PIPE, text=True)
        got = ages(node, "/joint_states", seconds)
        beside = [json.loads(line)["cycle_cpu_ns"] / 1e3 for line in watch.stdout]
        watch.wait()
        cpu = (cpu_s(node_proc.pid) - c0) / (time.monotonic() - t0) * 100
        rss = rss_kib(node_proc.pid)
        node_proc.kill()
        node_proc.wait()
        if rate == 100:
            for name, p in (("p50", 0.5), ("p99", 0.99)):
                a, b = q(got, p) / 1e3, q(own, p) / 1e3
                rows.append((f"/joint_states age at an rclpy callback, {name}",
                             f"{a:.0f} µs", f"{b:.0f} µs (rclpy → rclpy)", f"{a / b:.2f}×"))
        a, b = q(beside, 0.99), q(alone, 0.99)
        rows.append((f"daemon cycle CPU p99, arm-ros2 at {rate} Hz + an rclpy subscriber",
                     f"{a:.1f} µs", f"{b:.1f} µs (daemon alone)", f"{a / b:.2f}×"))
        rows.append((f"arm-ros2 CPU at {rate} Hz", f"{cpu:.1f} %", "—", "—"))
        rows.append((f"arm-ros2 RSS at {rate} Hz", f"{rss / 1024:.1f} MiB", "—", "—"))
        rows.append((f"messages received at {rate} Hz", f"{len(got) / (seconds * 0.9):.0f} /s",
                     "—", "—"))
    armd.terminate()
    armd.wait()
    print(f"{seconds:.0f} s per case, {len(own)} reference messages, medians of receipt − stamp")
    print("| metric | arm-ros2 | reference | ratio |")
    print("|---|---:|---:|---:|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print(f"(rclpy's own: p50 {statistics.median(own) / 1e3:.0f} µs over {len(own)} messages)")
    rclpy.shutdown()


if __name__ == "__main__":
    main()
