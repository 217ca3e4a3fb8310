#!/usr/bin/env python3
"""Moves joint 1 along a buffered trajectory with iceoryx2's own Python package, written from
ipc-types/README.md alone (no Rust involved): takes control, sends time-stamped points ahead
of time on the trajectory service, waits until the daemon reports the trajectory finished
(or the arm back in hold), releases control and prints what happened.

    pip install -r clients/python/requirements.txt
    python3 clients/python/send_trajectory.py [--prefix arm/] [--enable] [--size 0.2]

The path is the lab report's cubic for joint 1: from the held pose by --size rad in
--duration s, and back in as long again; the other joints hold. Points every --every s,
the first --lead s after the newest state's time, the last one flagged LAST and at rest.

Exit codes: 0 the trajectory finished and control was released; 1 it did not (a refused
point, an underrun, a fault, a timeout); 2 no daemon on the prefix, or a daemon of another
protocol version.
"""

import argparse
import ctypes
import os
import sys
import time

import iceoryx2 as iox2

PROTOCOL_VERSION = 5

# Codes of ipc-types/README.md.
MODES = ["disabled", "hold", "tracking", "moving", "faulted", "e-stopped"]
MODE_HOLD, MODE_TRACKING = 1, 2
CMD_ENABLE, CMD_TAKE_CONTROL, CMD_RELEASE_CONTROL, CMD_GET_STATUS = 1, 10, 11, 12
EV_MODE_CHANGED, EV_FAULT = 1, 2
EV_TRAJECTORY_DONE, EV_TRAJECTORY_UNDERRUN, EV_POINT_REJECTED = 9, 10, 11
POINT_LAST = 1 << 0
POINT_REJECTIONS = [
    "non-finite value",
    "outside the joint limits",
    "over the speed limit",
    "the path to it leaves the joint or speed limits",
    "sender does not hold control",
    "daemon is not in hold or following a trajectory",
    "sequence number not newer",
    "its time has passed",
    "its time is not after the previous point's",
    "the trajectory buffer is full",
    "a last point must be at rest",
    "the tip leaves the Cartesian safe volume",
]
# The daemon's queue of unread points (the trajectory service's subscriber buffer).
POINT_QUEUE = 1024


# The state layout is read_state.py's (one copy of it; this directory is on sys.path when
# the script runs).
from read_state import State  # noqa: E402


class TrajectoryPoint(ctypes.Structure):
    """`armd::TrajectoryPoint`, 104 bytes."""

    _fields_ = [
        ("token", ctypes.c_uint64),
        ("seq", ctypes.c_uint64),
        ("t_ns", ctypes.c_uint64),
        ("q", ctypes.c_double * 3),
        ("qd", ctypes.c_double * 3),
        ("qdd", ctypes.c_double * 3),
        ("flags", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "armd::TrajectoryPoint"


class Command(ctypes.Structure):
    """`armd::Command`, 128 bytes."""

    _fields_ = [
        ("token", ctypes.c_uint64),
        ("values", ctypes.c_double * 9),
        ("code", ctypes.c_uint32),
        ("arg", ctypes.c_uint32),
        ("pid", ctypes.c_uint32),
        ("protocol_version", ctypes.c_uint32),
        ("name", ctypes.c_uint8 * 32),
    ]

    @staticmethod
    def type_name() -> str:
        return "armd::Command"


class Reply(ctypes.Structure):
    """`armd::Reply`, 248 bytes."""

    _fields_ = [
        ("token", ctypes.c_uint64),
        ("seq", ctypes.c_uint64),
        ("gains", ctypes.c_double * 9),
        ("status", ctypes.c_uint32),
        ("code", ctypes.c_uint32),
        ("mode", ctypes.c_uint32),
        ("controller", ctypes.c_uint32),
        ("faults", ctypes.c_uint32),
        ("holder_pid", ctypes.c_uint32),
        ("protocol_version", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("message", ctypes.c_uint8 * 96),
        ("holder_name", ctypes.c_uint8 * 32),
    ]

    @staticmethod
    def type_name() -> str:
        return "armd::Reply"


class Event(ctypes.Structure):
    """`armd::Event`, 32 bytes."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("t_ns", ctypes.c_uint64),
        ("kind", ctypes.c_uint32),
        ("mode", ctypes.c_uint32),
        ("faults", ctypes.c_uint32),
        ("detail", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "armd::Event"


for t, size in [(State, 288), (TrajectoryPoint, 104), (Command, 128), (Reply, 248), (Event, 32)]:
    assert ctypes.sizeof(t) == size and ctypes.alignment(t) == 8, t


def text(buf) -> str:
    """A NUL-padded UTF-8 text field."""
    return bytes(buf).split(b"\0", 1)[0].decode("utf-8", "replace")


def mode_name(code: int) -> str:
    return MODES[code] if code < len(MODES) else f"mode {code}"


class Failed(Exception):
    """Why the run did not end as planned (exit code 1)."""


class Mismatch(Exception):
    """A daemon of another protocol version (exit code 2)."""


class Daemon:
    """The daemon's services as this client uses them: opened, never created."""

    def __init__(self, prefix: str):
        self.node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)

        def open_pubsub(suffix, payload):
            name = iox2.ServiceName.new(prefix + suffix)
            return self.node.service_builder(name).publish_subscribe(payload).open()

        self.state = open_pubsub("state", State).subscriber_builder().create()
        self.events = open_pubsub("events", Event).subscriber_builder().create()
        self.points = open_pubsub("trajectory", TrajectoryPoint).publisher_builder().create()
        command = (
            self.node.service_builder(iox2.ServiceName.new(prefix + "command"))
            .request_response(Command, Reply)
            .open()
        )
        self.client = command.client_builder().create()

    def request(self, code: int, token: int = 0, timeout_s: float = 2.0) -> Reply:
        cmd = Command(code=code, token=token, pid=os.getpid(), protocol_version=PROTOCOL_VERSION)
        name = b"send_trajectory.py"
        cmd.name[: len(name)] = name
        pending = self.client.send_copy(cmd)
        deadline = time.monotonic() + timeout_s
        while True:
            response = pending.receive()
            if response is not None:
                return Reply.from_buffer_copy(response.payload().contents)
            if time.monotonic() > deadline:
                raise Failed(f"no reply to command {code} within {timeout_s} s")
            time.sleep(0.001)

    def latest_state(self, timeout_s: float = 2.0) -> State:
        """The newest state sample (waiting for one if none is unread)."""
        deadline = time.monotonic() + timeout_s
        last = None
        while True:
            while (sample := self.state.receive()) is not None:
                last = State.from_buffer_copy(sample.payload().contents)
            if last is not None:
                return last
            if time.monotonic() > deadline:
                raise Failed(f"no state within {timeout_s} s")
            time.sleep(0.002)

    def drain_states(self):
        states = []
        while (sample := self.state.receive()) is not None:
            states.append(State.from_buffer_copy(sample.payload().contents))
        return states

    def drain_events(self):
        events = []
        while (sample := self.events.receive()) is not None:
            events.append(Event.from_buffer_copy(sample.payload().contents))
        return events


def cubic(q0: float, size: float, duration: float, t: float):
    """The report's cubic: q0 → q0 + size in `duration` s, at rest at both ends; then back
    to q0 in as long again. Returns q, q̇, q̈ at t (exact derivatives)."""
    if t >= 2.0 * duration:
        return q0, 0.0, 0.0
    if t < duration:
        a, b, s = q0, size, t / duration
    else:
        a, b, s = q0 + size, -size, (t - duration) / duration
    q = a + b * (3.0 * s * s - 2.0 * s**3)
    qd = b * (6.0 * s - 6.0 * s * s) / duration
    qdd = b * (6.0 - 12.0 * s) / duration**2
    return q, qd, qdd


def plan(token: int, first_seq: int, t0_ns: int, hold, args):
    """The points: joint 1 on the cubic, joints 2 and 3 held, every `args.every` s from
    t0_ns. A cubic ends with q̈ ≠ 0, but a LAST point must be at rest: the last point is
    sent with q̈ = 0, and the daemon's quintic blends the last interval into it."""
    total = 2.0 * args.duration
    n = int(round(total / args.every))
    points = []
    for k in range(n + 1):
        t = k * args.every
        q, qd, qdd = cubic(hold[0], args.size, args.duration, t)
        p = TrajectoryPoint(token=token, seq=first_seq + k, t_ns=t0_ns + int(round(t * 1e9)))
        p.q[:] = [q, hold[1], hold[2]]
        p.qd[:] = [qd, 0.0, 0.0]
        p.qdd[:] = [qdd, 0.0, 0.0]
        if k == n:
            p.qd[:] = [0.0, 0.0, 0.0]
            p.qdd[:] = [0.0, 0.0, 0.0]
            p.flags = POINT_LAST
        points.append(p)
    return points


def run(d: Daemon, args) -> None:
    s = d.latest_state()
    if s.protocol_version != PROTOCOL_VERSION:
        raise Mismatch(f"armd speaks protocol {s.protocol_version}, this client {PROTOCOL_VERSION}")
    if args.enable and s.mode != MODE_HOLD:
        r = d.request(CMD_ENABLE)
        if r.status != 0:
            raise Failed(f"enable refused ({r.status}): {text(r.message)}")
    reply = d.request(CMD_TAKE_CONTROL)
    if reply.status != 0:
        raise Failed(
            f"take-control refused ({reply.status}): {text(reply.message)} "
            f"(held by {text(reply.holder_name)}, pid {reply.holder_pid})"
        )
    token = reply.token
    print(f"took control: token {token:#x}")
    try:
        follow(d, token, args)
    finally:
        r = d.request(CMD_RELEASE_CONTROL, token=token)
        if r.status != 0:
            raise Failed(f"release-control refused ({r.status}): {text(r.message)}")
        print("released control")


def follow(d: Daemon, token: int, args) -> None:
    d.drain_events()
    s = d.latest_state()
    if s.mode != MODE_HOLD:
        raise Failed(f"armd is {mode_name(s.mode)}: a trajectory starts from hold (use --enable)")
    hold = list(s.q_des)
    rejected_before = s.traj_rejected
    # Stamped ahead of the newest state's time: the first point `lead` s from now.
    t0_ns = s.t_ns + int(args.lead * 1e9)
    # take-control restarted the numbering: seq 1 is the first point.
    points = plan(token, 1, t0_ns, hold, args)
    end_ns = points[-1].t_ns
    print(
        f"sending {len(points)} points (seq 1..{len(points)}), joint 1 from {hold[0]:+.4f} rad "
        f"by {args.size:+.3f} rad and back over {2 * args.duration:.2f} s, the first "
        f"{args.lead * 1e3:.0f} ms after state {s.seq}"
    )
    sent = 0
    took_seq = 0
    tracked = False
    worst = 0.0
    deadline = time.monotonic() + args.lead + 2 * args.duration + args.timeout
    started = time.monotonic()
    while True:
        # Flow control (ipc-types/README.md): points in flight (sent, not yet taken)
        # within the daemon's queue, and buffered + in flight within the buffer.
        s = d.latest_state()
        took_seq = max(took_seq, s.traj_seq)
        while sent < len(points):
            in_flight = sent - took_seq
            if in_flight >= POINT_QUEUE or s.traj_buffered + in_flight >= s.traj_capacity:
                break
            d.points.send_copy(points[sent])
            sent += 1
        for st in d.drain_states() + [s]:
            if st.mode == MODE_TRACKING:
                tracked = True
                worst = max(worst, max(abs(st.q[i] - st.q_des[i]) for i in range(3)))
        for e in d.drain_events():
            if e.kind == EV_POINT_REJECTED:
                why = POINT_REJECTIONS[e.detail] if e.detail < len(POINT_REJECTIONS) else e.detail
                raise Failed(f"a point was refused: {why}")
            if e.kind == EV_TRAJECTORY_UNDERRUN:
                raise Failed(f"the buffer ran dry after point {e.detail}: the arm stopped")
            if e.kind == EV_FAULT:
                raise Failed(f"fault {e.detail:#x}: the daemon is {mode_name(e.mode)}")
            if e.kind == EV_TRAJECTORY_DONE:
                finish(d, e, started, worst, rejected_before, len(points))
                return
            if e.kind == EV_MODE_CHANGED and tracked and e.mode != MODE_TRACKING:
                if e.mode == MODE_HOLD and e.t_ns >= end_ns:
                    finish(d, e, started, worst, rejected_before, len(points))
                    return
                raise Failed(f"the trajectory was interrupted: armd is {mode_name(e.mode)}")
        if time.monotonic() > deadline:
            raise Failed(
                f"no end of the trajectory in time: sent {sent}, the daemon took up to seq "
                f"{took_seq}, mode {mode_name(s.mode)}"
            )
        time.sleep(0.01)


def finish(d: Daemon, e: Event, started: float, worst, rejected_before, n) -> None:
    end = d.latest_state()
    print(
        f"trajectory finished after {time.monotonic() - started:.2f} s (event at daemon time "
        f"{e.t_ns / 1e9:.3f} s): armd is {mode_name(end.mode)} at q1 {end.q_des[0]:+.4f} rad"
    )
    print(
        f"the daemon took {end.traj_seq} of {n} points, refused "
        f"{end.traj_rejected - rejected_before}; largest tracking error {worst:.4f} rad"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--prefix", default=os.environ.get("ARMD_PREFIX", "arm/"))
    parser.add_argument("--enable", action="store_true", help="enable the daemon if disabled")
    parser.add_argument("--size", type=float, default=0.2, help="joint 1's move, rad")
    parser.add_argument("--duration", type=float, default=1.0, help="each way, s")
    parser.add_argument("--every", type=float, default=0.02, help="between points, s")
    # Ahead of the daemon by more than this client's longest stall (100 ms and more on a
    # busy machine), or the first points arrive after their time and are refused.
    parser.add_argument("--lead", type=float, default=0.5, help="first point ahead, s")
    parser.add_argument("--timeout", type=float, default=5.0, help="extra wait at the end, s")
    args = parser.parse_args()

    iox2.set_log_level(iox2.LogLevel.Error)
    try:
        d = Daemon(args.prefix)
    except Exception as e:  # the package raises its own exception types
        print(f"no armd is running on prefix `{args.prefix}`: {e}", file=sys.stderr)
        return 2
    try:
        run(d, args)
    except Failed as e:
        print(f"send_trajectory.py: {e}", file=sys.stderr)
        return 1
    except Mismatch as e:
        print(f"send_trajectory.py: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
