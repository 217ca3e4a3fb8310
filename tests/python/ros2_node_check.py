"""A real rclpy (ROS 2 Jazzy, rmw_fastrtps_cpp) against arm-ros2, for tests/tests/ros2_node.rs.

Prints one JSON object: what the graph shows, the /joint_states received (names, positions,
stamps beside this process's clock on receipt), /robot_description as a late joiner gets it,
and the answers of the Trigger services named on the command line, in order.

usage: ros2_node_check.py NODE_NAME [--no-tf] [SERVICE | Q1,Q2,Q3 ...]   (e.g. estop enable 0.1,0.2,0.3)
The poses given are where the URDF's tool0 is computed (joint by joint, mimic joints as
URDF defines them), for comparison with `armctl fk`.
Discovery stays on this machine: the caller sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
and its own ROS_DOMAIN_ID.
"""

import json
import math
import sys
import time
import xml.etree.ElementTree as ET

POSES = []
WANT_TF = True

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage


def rot(axis, a):
    """The rotation matrix of angle a about a unit axis (Rodrigues)."""
    x, y, z = axis
    c, s, t = math.cos(a), math.sin(a), 1 - math.cos(a)
    return [[t*x*x + c, t*x*y - s*z, t*x*z + s*y],
            [t*x*y + s*z, t*y*y + c, t*y*z - s*x],
            [t*x*z - s*y, t*y*z + s*x, t*z*z + c]]


def rpy(r, p, y):
    return mul(rot((0, 0, 1), y), mul(rot((0, 1, 0), p), rot((1, 0, 0), r)))


def mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def apply(m, v):
    return [sum(m[i][k] * v[k] for k in range(3)) for i in range(3)]


def floats(text):
    return [float(v) for v in text.split()]


def urdf_joints(text):
    """Every joint of a URDF: type, parent, child, origin, axis, limit, mimic."""
    joints = {}
    for j in ET.fromstring(text).findall("joint"):
        o = j.find("origin")
        lim = j.find("limit")
        mimic = j.find("mimic")
        joints[j.get("name")] = {
            "type": j.get("type"),
            "parent": j.find("parent").get("link"),
            "child": j.find("child").get("link"),
            "xyz": floats(o.get("xyz", "0 0 0")) if o is not None else [0, 0, 0],
            "rpy": floats(o.get("rpy", "0 0 0")) if o is not None else [0, 0, 0],
            "axis": floats(j.find("axis").get("xyz")) if j.find("axis") is not None else [1, 0, 0],
            "limit": None if lim is None else {k: float(lim.get(k)) for k in
                                                ("lower", "upper", "velocity", "effort")},
            "mimic": None if mimic is None else {
                "joint": mimic.get("joint"),
                "multiplier": float(mimic.get("multiplier", "1")),
                "offset": float(mimic.get("offset", "0"))},
        }
    return joints


def frame_position(joints, frame, positions):
    """Where `frame` is in the root link's frame, m, for joint positions {name: rad}
    (mimic joints follow their joint as URDF says: multiplier * q + offset)."""
    chain = []
    while True:
        j = next((n for n, d in joints.items() if d["child"] == frame), None)
        if j is None:
            break
        chain.append(j)
        frame = joints[j]["parent"]
    r = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    p = [0.0, 0.0, 0.0]
    for name in reversed(chain):
        d = joints[name]
        p = [a + b for a, b in zip(p, apply(r, d["xyz"]))]
        r = mul(r, rpy(*d["rpy"]))
        if d["type"] in ("revolute", "continuous"):
            m = d["mimic"]
            q = (m["multiplier"] * positions[m["joint"]] + m["offset"]) if m else positions[name]
            r = mul(r, rot(d["axis"], q))
    return p


def quat_matrix(x, y, z, w):
    return [[1 - 2*(y*y + z*z), 2*(x*y - z*w), 2*(x*z + y*w)],
            [2*(x*y + z*w), 1 - 2*(x*x + z*z), 2*(y*z - x*w)],
            [2*(x*z - y*w), 2*(y*z + x*w), 1 - 2*(x*x + y*y)]]


def tf_chain(transforms, frame):
    """`frame`'s origin in the root frame of one /tf message, m."""
    by_child = {t["child"]: t for t in transforms}
    chain = []
    while frame in by_child:
        chain.append(by_child[frame])
        frame = by_child[frame]["parent"]
    r = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    p = [0.0, 0.0, 0.0]
    for t in reversed(chain):
        p = [a + b for a, b in zip(p, apply(r, t["xyz"]))]
        r = mul(r, quat_matrix(*t["xyzw"]))
    return {"root": frame, "p": p}


def until(node, what, done, timeout_s=20.0):
    deadline = time.monotonic() + timeout_s
    while not done():
        if time.monotonic() > deadline:
            raise SystemExit(f"timed out waiting for {what}")
        rclpy.spin_once(node, timeout_sec=0.05)


def main():
    global POSES
    name = sys.argv[1]
    args = sys.argv[2:]
    global WANT_TF
    WANT_TF = "--no-tf" not in args
    args = [a for a in args if a != "--no-tf"]
    POSES = [[float(v) for v in a.split(",")] for a in args if "," in a]
    services = [a for a in args if "," not in a]
    rclpy.init()
    node = rclpy.create_node("armd_probe")
    out = {}

    def graph():
        nodes = node.get_node_names_and_namespaces()
        topics = dict(node.get_topic_names_and_types())
        return nodes, topics

    until(node, "the node and its topics in the graph",
          lambda: (name, "/") in graph()[0] and "/joint_states" in graph()[1]
          and "/robot_description" in graph()[1])
    nodes, topics = graph()
    out["nodes"] = [list(n) for n in nodes]
    out["topics"] = {k: v for k, v in topics.items()
                     if k in ("/joint_states", "/robot_description")}

    states = []

    def on_state(msg):
        now = time.time_ns()
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        states.append({"name": list(msg.name), "position": list(msg.position),
                       "velocity": list(msg.velocity), "effort": list(msg.effort),
                       "frame_id": msg.header.frame_id,
                       "stamp_ns": stamp, "received_ns": now})

    tf = []

    def on_tf(msg):
        stamps = {t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec
                  for t in msg.transforms}
        tf.append({"stamps": sorted(stamps), "transforms": [
            {"parent": t.header.frame_id, "child": t.child_frame_id,
             "xyz": [t.transform.translation.x, t.transform.translation.y,
                     t.transform.translation.z],
             "xyzw": [t.transform.rotation.x, t.transform.rotation.y,
                      t.transform.rotation.z, t.transform.rotation.w]}
            for t in msg.transforms]})

    node.create_subscription(JointState, "/joint_states", on_state, 10)
    if WANT_TF:
        node.create_subscription(TFMessage, "/tf", on_tf, 100)
    until(node, "20 /joint_states (and /tf)",
          lambda: len(states) >= 20 and (len(tf) >= 20 or not WANT_TF))
    out["joint_states"] = states
    # Each /tf message's tool0, composed parent by parent up to its root, with the stamp.
    out["tf_tool0"] = [{"stamps": m["stamps"], **tf_chain(m["transforms"], "tool0")}
                       for m in tf]

    # A late joiner: subscribed long after the description was published.
    latched = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    description = []
    node.create_subscription(String, "/robot_description",
                             lambda m: description.append(m.data), latched)
    until(node, "/robot_description", lambda: description)
    out["robot_description"] = description[0]
    joints = urdf_joints(description[0])
    out["urdf_joints"] = joints
    last = states[-1]
    out["tool0_m"] = frame_position(joints, "tool0", dict(zip(last["name"], last["position"])))
    # And at poses of the caller's choice (argv: --pose q1,q2,q3 ...), the same walk.
    out["tool0_at_m"] = [frame_position(joints, "tool0", dict(zip(["joint1", "joint2", "joint3"], q)))
                         for q in POSES]

    answers = []
    for s in services:
        client = node.create_client(Trigger, f"/{name}/{s}")
        if not client.wait_for_service(timeout_sec=20.0):
            raise SystemExit(f"no service /{name}/{s}")
        future = client.call_async(Trigger.Request())
        until(node, f"the answer of /{name}/{s}", future.done)
        r = future.result()
        answers.append({"service": s, "success": r.success, "message": r.message})
    out["services"] = answers
    print(json.dumps(out))
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
