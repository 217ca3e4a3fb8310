"""Reads what arm-zenoh publishes with Zenoh's own Python binding and decodes it with
implementations that are not the project's: the State by the offsets of
ipc-types/README.md (struct), the ROS 2 JointState by rosbags (type hash and CDR), the
attachment by its documented layout and the GID by PyPI's xxhash. Prints one JSON object.

usage: remote_check.py ENDPOINT ROBOT DOMAIN SAMPLES
"""

import json
import struct
import sys
import threading
import time

import xxhash
import zenoh
from rosbags.typesys import Stores, get_typestore

endpoint, robot, domain, want = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
store = get_typestore(Stores.ROS2_JAZZY)
js_hash = store.hash_rihs01("sensor_msgs/msg/JointState")

conf = zenoh.Config()
conf.insert_json5("mode", '"client"')
conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
conf.insert_json5("scouting/multicast/enabled", "false")
session = zenoh.open(conf)

lock = threading.Lock()
states, joints = [], []


def on_state(s):
    b = s.payload.to_bytes()
    seq, t_ns = struct.unpack_from("<QQ", b, 0)
    q = struct.unpack_from("<3d", b, 16)
    with lock:
        states.append({"seq": seq, "t_ns": t_ns, "q": q, "len": len(b), "encoding": str(s.encoding)})


def on_joint(s):
    att = s.attachment.to_bytes() if s.attachment is not None else b""
    msg = store.deserialize_cdr(s.payload.to_bytes(), "sensor_msgs/msg/JointState")
    with lock:
        joints.append({
            "key": str(s.key_expr),
            "names": list(msg.name),
            "stamp_ns": msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
            "position": [float(x) for x in msg.position],
            "velocity_len": len(msg.velocity),
            "effort_len": len(msg.effort),
            "att_len": len(att),
            "att_seq": struct.unpack_from("<q", att, 0)[0] if len(att) == 33 else None,
            "att_ts": struct.unpack_from("<q", att, 8)[0] if len(att) == 33 else None,
            "att_gid": att[17:].hex() if len(att) == 33 else None,
            "att_len_byte": att[16] if len(att) == 33 else None,
        })


sub_state = session.declare_subscriber(f"armd/{robot}/state", on_state)
sub_joint = session.declare_subscriber(f"{domain}/joint_states/**", on_joint)
deadline = time.time() + 20
while time.time() < deadline:
    with lock:
        if len(states) >= want and len(joints) >= want:
            break
    time.sleep(0.01)
wall_ns = time.time_ns()
sub_state.undeclare()
sub_joint.undeclare()

tokens = [str(r.ok.key_expr) for r in session.liveliness().get(f"@ros2_lv/{domain}/**", timeout=2.0) if r.ok]
alive = [str(r.ok.key_expr) for r in session.liveliness().get(f"armd/{robot}/alive", timeout=2.0) if r.ok]
mp = [t for t in tokens if "/MP/" in t]
print(json.dumps({
    "js_hash": js_hash,
    "states": states[:want],
    "joints": joints[:want],
    "wall_ns": wall_ns,
    "tokens": tokens,
    "mp_gid": xxhash.xxh3_128_intdigest(mp[0]).to_bytes(16, "little").hex() if mp else None,
    "alive": alive,
}))
session.close()
