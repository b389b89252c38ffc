#!/usr/bin/env python3
"""Peer benchmark: Pinocchio vs FlashPlan on the same states, in the same run.

Times FK, the frame Jacobian, RNEA, CRBA, gravity and ABA with Pinocchio's Python bindings
(PyPI `pin`; per-call cost, Python call overhead included: the wheel ships an incomplete set of
C++ headers, so Pinocchio's C++ API cannot be compiled against here), then runs
`flashplan bench robot` on the same states and prints a table of ratios. Each state is timed
over many back-to-back calls, best of several rounds; the median over states is reported.

    pip install pin
    cargo build --release
    python3 bench/peers/pinocchio_dynamics.py [--end-effector catcher] [--out bench/results/robot.json]
"""
import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parents[2]


def python_median_ns(states, fn, reps=300):
    best = []
    for s in states:
        b = float("inf")
        for _ in range(3):
            t0 = time.perf_counter_ns()
            for _ in range(reps):
                fn(s)
            b = min(b, (time.perf_counter_ns() - t0) / reps)
        best.append(b)
    return float(np.median(best))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--end-effector", default="catcher", choices=["none", "hand", "catcher"])
    ap.add_argument("--out", default=None)
    args = ap.parse_args()

    config = json.loads((ROOT / "robot/panda.json").read_text())
    ee = config["end_effectors"][args.end_effector]
    urdf = ROOT / "robot" / ee["urdf"]
    fixture = json.loads((ROOT / "tests/fixtures/pinocchio_dynamics.json").read_text())
    states = fixture["variants"][args.end_effector]
    work = Path(tempfile.mkdtemp(prefix="flashplan-peer-"))
    states_json = work / "states.json"
    states_json.write_text(json.dumps([{k: s[k] for k in ("q", "qd", "qdd", "tau")} for s in states]))
    states_txt = work / "states.txt"
    states_txt.write_text("\n".join(" ".join(repr(x) for k in ("q", "qd", "qdd", "tau") for x in s[k]) for s in states) + "\n")

    # Pinocchio Python bindings.
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    tip = model.getFrameId(ee["tip_link"])
    arr = [{k: np.array(s[k]) for k in ("q", "qd", "qdd", "tau")} for s in states]
    py = {
        "fk": python_median_ns(arr, lambda s: (pin.forwardKinematics(model, data, s["q"]), pin.updateFramePlacement(model, data, tip))),
        "fk_jacobian": python_median_ns(arr, lambda s: pin.computeFrameJacobian(model, data, s["q"], tip, pin.LOCAL_WORLD_ALIGNED)),
        "rnea": python_median_ns(arr, lambda s: pin.rnea(model, data, s["q"], s["qd"], s["qdd"])),
        "crba": python_median_ns(arr, lambda s: pin.crba(model, data, s["q"])),
        "gravity": python_median_ns(arr, lambda s: pin.computeGeneralizedGravity(model, data, s["q"])),
        "aba": python_median_ns(arr, lambda s: pin.aba(model, data, s["q"], s["qd"], s["tau"])),
    }

    # FlashPlan, same states, same run.
    exe_fp = ROOT / "target/release/flashplan"
    out = subprocess.run([str(exe_fp), "bench", "robot", "--states", str(states_json), "--end-effector", args.end_effector],
                         check=True, capture_output=True, text=True)
    fp = {k: v["median_ns"] for k, v in json.loads(out.stdout)["results"].items()}

    rows = []
    print(f"end effector {args.end_effector}, {len(states)} states, pinocchio {pin.__version__}")
    print("| operation | FlashPlan (ns) | Pinocchio via Python (ns) | ratio FlashPlan / Pinocchio |")
    print("|---|---|---|---|")
    for op in ["fk", "fk_jacobian", "rnea", "crba", "gravity", "aba"]:
        rows.append({"op": op, "flashplan_ns": fp[op], "pinocchio_python_ns": py[op]})
        print(f"| {op} | {fp[op]:.0f} | {py[op]:.0f} | {fp[op] / py[op]:.2f} |")
    print(f"| ik | {fp['ik']:.0f} | - | - |")
    result = {"end_effector": args.end_effector, "states": len(states), "pinocchio": pin.__version__, "rows": rows,
              "flashplan_ik_ns": fp["ik"]}
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
