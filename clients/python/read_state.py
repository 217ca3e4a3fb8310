#!/usr/bin/env python3
"""Reads armd's state stream with iceoryx2's own Python package, using only the layout
documented in ipc-types/README.md (no Rust involved).

    pip install -r clients/python/requirements.txt
    python3 clients/python/read_state.py [--prefix arm/] [--count 10]

Prints one line per sample: sequence number, mode, joint angles (rad), tip (in), and the
previous cycle's wall-clock and CPU time (µs). Exits 2 when no daemon is running on the
prefix or it speaks another protocol version, and checks that sequence numbers are
contiguous.
"""

import argparse
import ctypes
import sys
import time

import iceoryx2 as iox2

MODES = ["disabled", "hold", "tracking", "moving", "faulted", "e-stopped"]
PROTOCOL_VERSION = 5


class State(ctypes.Structure):
    """`armd::State` of protocol 3, 288 bytes, fields in the order and types of
    ipc-types/README.md."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("t_ns", ctypes.c_uint64),
        ("q", ctypes.c_double * 3),
        ("qd", ctypes.c_double * 3),
        ("q_des", ctypes.c_double * 3),
        ("qd_des", ctypes.c_double * 3),
        ("qdd_des", ctypes.c_double * 3),
        ("tau", ctypes.c_double * 3),
        ("tip_in", ctypes.c_double * 3),
        ("tip_des_in", ctypes.c_double * 3),
        ("wake_latency_ns", ctypes.c_uint64),
        ("cycle_ns", ctypes.c_uint64),
        ("overruns", ctypes.c_uint64),
        ("setpoints_rejected", ctypes.c_uint64),
        ("protocol_version", ctypes.c_uint32),
        ("mode", ctypes.c_uint32),
        ("controller", ctypes.c_uint32),
        ("faults", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("cycle_cpu_ns", ctypes.c_uint32),
        ("traj_seq", ctypes.c_uint64),
        ("traj_rejected", ctypes.c_uint64),
        ("traj_buffered", ctypes.c_uint32),
        ("traj_capacity", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        # Must equal the Rust #[type_name]; iceoryx2 refuses a mismatch.
        return "armd::State"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--prefix", default="arm/")
    parser.add_argument("--count", type=int, default=10)
    args = parser.parse_args()
    assert ctypes.sizeof(State) == 288 and ctypes.alignment(State) == 8

    iox2.set_log_level(iox2.LogLevel.Error)
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    try:
        service = (
            node.service_builder(iox2.ServiceName.new(args.prefix + "state"))
            .publish_subscribe(State)
            .open()
        )
    except Exception as e:  # the package raises its own exception types
        print(f"no armd is running on prefix `{args.prefix}`: {e}", file=sys.stderr)
        return 2
    subscriber = service.subscriber_builder().create()
    last = None
    seen = 0
    deadline = time.monotonic() + 10
    while seen < args.count and time.monotonic() < deadline:
        sample = subscriber.receive()
        if sample is None:
            time.sleep(0.0005)
            continue
        s = sample.payload().contents
        if s.protocol_version != PROTOCOL_VERSION:
            print(
                f"armd speaks protocol {s.protocol_version}, this client {PROTOCOL_VERSION}",
                file=sys.stderr,
            )
            return 2
        if last is not None and s.seq != last + 1:
            print(f"gap: {last} -> {s.seq}", file=sys.stderr)
        last = s.seq
        seen += 1
        mode = MODES[s.mode] if s.mode < len(MODES) else str(s.mode)
        q = " ".join(f"{v:+.4f}" for v in s.q)
        tip = " ".join(f"{v:+.3f}" for v in s.tip_in)
        cycle = f"cycle {s.cycle_ns / 1e3:.1f} us wall {s.cycle_cpu_ns / 1e3:.1f} us cpu"
        print(f"seq {s.seq} {mode} q {q} tip {tip} {cycle}")
    return 0 if seen == args.count else 1


if __name__ == "__main__":
    sys.exit(main())
