#!/usr/bin/env python3
"""The reference the core's trajectory generator (core/src/traj/otg.rs, rsruckig) is
checked against: the `ruckig` package (the C++ original's own Python binding,
tests/python/requirements.txt), computing the same cases.

Reads a JSON list of cases on stdin, each:
  {"interface": "position" | "velocity",
   "current": {"p": [3], "v": [3], "a": [3]},
   "target":  {"p": [3], "v": [3], "a": [3]},   (p unused by the velocity interface)
   "max":     {"v": [3], "a": [3], "j": [3]},
   "minimum_duration": s (optional),
   "times":   [s, ...]}                            (from the motion's start)
and prints a JSON list, one entry per case:
  {"duration": s, "samples": [{"p": [3], "v": [3], "a": [3]}, ...]}
or {"error": "..."} for a case the generator refused. Floats are printed as Python's repr,
which reads back exactly.
"""

import json
import sys

from ruckig import ControlInterface, InputParameter, Result, Ruckig, Trajectory

DOFS = 3
INTERFACES = {
    "position": ControlInterface.Position,
    "velocity": ControlInterface.Velocity,
}


def triple(case, section, key):
    value = case[section][key]
    if len(value) != DOFS or not all(isinstance(x, (int, float)) for x in value):
        raise ValueError(f"{section}.{key} must be {DOFS} numbers, got {value!r}")
    return [float(x) for x in value]


def compute(otg, case):
    inp = InputParameter(DOFS)
    interface = case.get("interface")
    if interface not in INTERFACES:
        raise ValueError(f"interface must be 'position' or 'velocity', got {interface!r}")
    inp.control_interface = INTERFACES[interface]
    inp.current_position = triple(case, "current", "p")
    inp.current_velocity = triple(case, "current", "v")
    inp.current_acceleration = triple(case, "current", "a")
    inp.target_position = triple(case, "target", "p")
    inp.target_velocity = triple(case, "target", "v")
    inp.target_acceleration = triple(case, "target", "a")
    inp.max_velocity = triple(case, "max", "v")
    inp.max_acceleration = triple(case, "max", "a")
    inp.max_jerk = triple(case, "max", "j")
    if case.get("minimum_duration") is not None:
        inp.minimum_duration = float(case["minimum_duration"])
    traj = Trajectory(DOFS)
    try:
        result = otg.calculate(inp, traj)
    except RuntimeError as e:  # the binding raises on input it rejects
        return {"error": str(e)}
    if result != Result.Working:
        return {"error": str(result)}
    samples = []
    for t in case["times"]:
        p, v, a = traj.at_time(float(t))
        samples.append({"p": list(p), "v": list(v), "a": list(a)})
    return {"duration": traj.duration, "samples": samples}


def main():
    try:
        cases = json.load(sys.stdin)
    except json.JSONDecodeError as e:
        sys.exit(f"ruckig_reference: stdin is not JSON: {e}")
    if not isinstance(cases, list):
        sys.exit("ruckig_reference: stdin must be a JSON list of cases")
    # Offline use: no control cycle, each case planned from its own start.
    otg = Ruckig(DOFS)
    out = []
    for i, case in enumerate(cases):
        try:
            out.append(compute(otg, case))
        except (KeyError, TypeError, ValueError) as e:
            sys.exit(f"ruckig_reference: case {i}: {type(e).__name__}: {e}")
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
