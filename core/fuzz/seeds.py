#!/usr/bin/env python3
"""Writes the seed inputs of the daemon's fuzz targets into corpus/<target>/seed-*.

The byte layouts are those of ipc-types/README.md (little-endian, repr(C)):
Setpoint (88 B) = token u64, seq u64, q/qd/qdd 3 x f64 each;
Command (128 B) = token u64, values 9 x f64, code u32, arg u32, pid u32,
protocol_version u32, name 32 B. Check the seeds pass the invariants by running a built
target on them: `cargo +nightly fuzz run <target> corpus/<target>/seed-* -- -runs=0`.
Run: `python3 seeds.py` from core/fuzz.
"""

import math
import os
import struct

NAN, INF = float("nan"), float("inf")
Q0 = (0.0, math.pi, math.pi / 2)  # plant.initial_q_rad
TOKEN = 1  # the first token of a daemon with token seed 1 (armd_fuzz::TOKEN_SEED)
CODES = dict(enable=1, disable=2, estop=3, reset=4, hold=5, move_joint=6, move_cartesian=7,
             select=8, gains=9, take=10, release=11, status=12, step=13)


def setpoint(seq, q, qd=(0, 0, 0), qdd=(0, 0, 0), token=TOKEN):
    return struct.pack("<QQ9d", token, seq, *q, *qd, *qdd)


def command(code, values=(), arg=0, token=0, pid=1, version=1, name=b"fuzz-seed"):
    """pid 1 is always alive: the daemon sees a live client."""
    v = list(values) + [0.0] * (9 - len(values))
    code = CODES.get(code, code)
    return struct.pack("<Q9dIIII32s", token, *v, code, arg, pid, version, name)


def stream(first, n, amp=0.02):
    out = []
    for i in range(n):
        t = i * 1e-3
        s, c = math.sin(3 * t), math.cos(3 * t)
        q = [x + amp * s for x in Q0]
        out.append(setpoint(first + i, q, [3 * amp * c] * 3, [-9 * amp * s] * 3))
    return out


def cyc(n):
    """The count byte for about n cycles (armd_fuzz::cycles_of): 0..=31, else hundreds."""
    return n if n <= 31 else min(255, 223 + -(-n // 100))


def rec(cycles, payload):
    return bytes([cyc(cycles)]) + payload


ENABLE = rec(5, command("enable"))
TAKE = rec(1, command("take"))
RELEASE = rec(1, command("release", token=TOKEN))

COMMAND_SEEDS = {
    "status": [rec(1, command("status"))],
    "enable-disable": [ENABLE, rec(5, command("disable"))],
    "move-joint": [ENABLE, rec(2100, command("move_joint", (0.3, 2.8, 1.3, 2.0))),
                   rec(5, command("hold"))],
    "move-cartesian": [ENABLE, rec(3100, command("move_cartesian", (19.1, 3.9, -2.2, 3.0)))],
    "move-then-hold": [ENABLE, rec(100, command("move_joint", (-0.5, 2.5, 1.0, 1.0))),
                       rec(5, command("hold"))],
    "estop-reset": [ENABLE, rec(5, command("estop")), rec(1, command("enable")),
                    rec(1, command("reset")), ENABLE],
    "step": [ENABLE, rec(100, command("step", (2, 0.1))), rec(100, command("step", (3, -0.2)))],
    "gains": [ENABLE, rec(50, command("gains", (100, 100, 50, 2, 2, 1, 1, 1, 0.5)))],
    "gains-ctc": [ENABLE, rec(5, command("select", arg=5)),
                  rec(50, command("gains", (1600, 1600, 1600, 80, 80, 80)))],
    "gains-bad": [rec(1, command("gains", (NAN, 1, 1, 1, 1, 1))),
                  rec(1, command("gains", (-1, 1, 1, 1, 1, 1))),
                  rec(1, command("gains", (1e9, 1, 1, 1, 1, 1)))],
    "control": [TAKE, rec(1, command("release")), RELEASE,
                rec(1, command("take", pid=2**31 - 2)), TAKE],
    "move-bad": [rec(1, command("move_joint", (0, 3, 1, 1))), ENABLE,
                 rec(1, command("move_joint", (9, Q0[1], Q0[2], 1))),
                 rec(1, command("move_joint", (Q0[0], Q0[1], Q0[2], 0))),
                 rec(1, command("move_joint", (2, Q0[1], Q0[2], 0.01))),
                 rec(1, command("move_cartesian", (100, 0, 0, 1))),
                 rec(1, command("move_cartesian", (INF, 0, 0, 1)))],
    "unknown": [rec(1, command(99)), rec(1, command("enable", version=2)),
                rec(1, command("select", arg=17)), rec(1, command("step", (4, 0.1)))],
    # A second move while the first runs fast toward joint 1's limit: it used to overshoot.
    "move-in-motion": [ENABLE, rec(400, command("move_joint", (2.99, Q0[1], Q0[2], 0.6))),
                       rec(20, command("status")),
                       rec(1500, command("move_joint", (2.99, Q0[1], Q0[2], 1.0)))],
    "controllers": [ENABLE] + [rec(20, command("select", arg=c)) for c in (0, 1, 2, 3, 4, 5, 3)],
}


def setpoint_seeds():
    seeds = {}
    for law, name in enumerate(["off", "pd", "pid", "pid-ff", "model-ff", "ctc"]):
        seeds[name] = bytes([law]) + b"".join(rec(1, s) for s in stream(1, 40))
    good = stream(1, 3)
    q2 = list(struct.unpack("<QQ9d", good[2])[2:5])
    edges = [good[0], good[1],
             setpoint(3, [NAN, q2[1], q2[2]]),
             setpoint(3, q2, (0, INF, 0)),
             setpoint(3, [q2[0], q2[1], 3.0]),
             setpoint(3, q2, (11, 0, 0)),
             setpoint(3, [q2[0], q2[1] + 0.2, q2[2]]),
             setpoint(3, q2, token=7),
             setpoint(1, q2),
             good[2]]
    seeds["edges"] = bytes([3]) + b"".join(rec(1, s) for s in edges)
    flood = b"".join(rec(0, s) for s in stream(1, 40)) + rec(200, stream(41, 1)[0])
    seeds["flood-then-timeout"] = bytes([3]) + flood
    return seeds


def session_seeds():
    def cmd(cycles, payload):
        return bytes([1, cyc(cycles)]) + payload

    def sp(cycles, payload):
        return bytes([0, cyc(cycles)]) + payload

    start = cmd(1, command("enable")) + cmd(1, command("take"))
    tracking = start + b"".join(sp(1, s) for s in stream(1, 30))
    move = cmd(1100, command("move_joint", (0.3, 2.8, 1.3, 1.0)))
    seeds = {
        "track-release-move": tracking + cmd(10, command("release", token=TOKEN)) + move,
        "track-then-move": tracking + move,
        "track-timeout": tracking + cmd(100, command("status")),
        "track-estop": tracking + cmd(5, command("estop")) + sp(1, stream(31, 1)[0]),
    }
    for name in ["move-joint", "estop-reset", "step", "controllers"]:
        seeds[name] = b"".join(bytes([1]) + r for r in COMMAND_SEEDS[name])
    return seeds


def write(target, seeds):
    os.makedirs(f"corpus/{target}", exist_ok=True)
    for name, data in seeds.items():
        with open(f"corpus/{target}/seed-{name}", "wb") as f:
            f.write(data)


write("command", {k: b"".join(v) for k, v in COMMAND_SEEDS.items()})
write("setpoint", setpoint_seeds())
write("session", session_seeds())
