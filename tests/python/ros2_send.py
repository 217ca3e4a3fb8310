"""Publishes one trajectory_msgs/msg/JointTrajectory on /arm/joint_trajectory as an
rmw_zenoh_cpp publisher would (the data key with rosbags' type hash, CDR by rosbags, the
33-byte attachment), after waiting up to 10 s for a matching subscriber. Prints whether it
matched.

usage: ros2_send.py ENDPOINT DOMAIN JSON   (JSON: {"names": [...], "points": [[t_s, [q...]], ...]})
"""

import json
import sys
import time

import numpy as np
import zenoh
from rosbags.typesys import Stores, get_typestore

endpoint, domain, spec = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3])
ts = get_typestore(Stores.ROS2_JAZZY)
T = ts.types
name = "trajectory_msgs/msg/JointTrajectory"
empty = np.array([], dtype=np.float64)
points = [
    T["trajectory_msgs/msg/JointTrajectoryPoint"](
        positions=np.array(q, dtype=np.float64), velocities=empty, accelerations=empty,
        effort=empty,
        time_from_start=T["builtin_interfaces/msg/Duration"](
            sec=round(t * 1e9) // 10**9, nanosec=round(t * 1e9) % 10**9))
    for t, q in spec["points"]
]
msg = T[name](
    header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""),
    joint_names=spec["names"], points=points)
key = f"{domain}/arm/joint_trajectory/trajectory_msgs::msg::dds_::JointTrajectory_/{ts.hash_rihs01(name)}"

conf = zenoh.Config()
conf.insert_json5("mode", '"client"')
conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
conf.insert_json5("scouting/multicast/enabled", "false")
session = zenoh.open(conf)
pub = session.declare_publisher(key)
deadline = time.time() + 10
while not pub.matching_status.matching and time.time() < deadline:
    time.sleep(0.01)
matched = pub.matching_status.matching
attachment = (1).to_bytes(8, "little") + time.time_ns().to_bytes(8, "little") + bytes([16]) + bytes(16)
pub.put(bytes(ts.serialize_cdr(msg, name)), attachment=attachment)
session.close()
print("matched" if matched else "unmatched")
