#!/usr/bin/env python3
"""Uniform time scaling (FlashPlan) vs time-optimal path parameterization (toppra), same paths.

FlashPlan scales the executed curve q(s) uniformly (t = s T*). toppra (PyPI `toppra` 0.6)
re-parameterizes the same geometric path time-optimally under the same limits: joint velocity
limits and joint torque limits, with inverse dynamics from Pinocchio on the project's URDF (the
same model FlashPlan uses, tested to 1e-9). Uniform scaling can never beat time-optimal, so the
ratio T*_uniform / T_toppra is >= 1; the script checks it and reports its distribution.

The path is the one `flashplan timing` scaled: its knots (s_i, q_i) through a clamped cubic
spline (zero end velocities), which is exactly FlashPlan's `Spline` executed curve.

    pip install toppra pin
    cargo build --release
    target/release/flashplan plan --planner rrtconnect --queries data/queries-dev.json --simplify --out /tmp/r.json
    target/release/flashplan timing --results /tmp/r.json --out /tmp/t.json
    python3 bench/peers/toppra_compare.py --timing /tmp/t.json [--limit 50]
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import toppra as ta
import toppra.algorithm as algo
import toppra.constraint as constraint

ROOT = Path(__file__).resolve().parents[2]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--timing", required=True, help="output of `flashplan timing`")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--gridpoints", type=int, default=400)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    ta.setup_logging("WARNING")
    timing = json.loads(Path(args.timing).read_text())
    config = json.loads((ROOT / "robot/panda.json").read_text())
    ee = config["end_effectors"][timing["end_effector"]]
    model = pin.buildModelFromUrdf(str(ROOT / "robot" / ee["urdf"]))
    data = model.createData()
    prof = config["limit_profiles"][timing["limits"]]
    vlim = np.array(prof["velocity"])
    tlim = np.array(prof["effort"])

    def inverse_dynamics(q, qd, qdd):
        return pin.rnea(model, data, np.asarray(q), np.asarray(qd), np.asarray(qdd))

    rows = []
    paths = timing["paths"][: args.limit] if args.limit else timing["paths"]
    for p in paths:
        s = np.array(p["knots_s"])
        q = np.array(p["knots_q"])
        path = ta.SplineInterpolator(s, q, bc_type="clamped")
        pc_vel = constraint.JointVelocityConstraint(np.stack([-vlim, vlim], axis=1))
        pc_tau = constraint.JointTorqueConstraint(inverse_dynamics, np.stack([-tlim, tlim], axis=1), np.zeros(7))
        instance = algo.TOPPRA([pc_vel, pc_tau], path, gridpoints=np.linspace(0, 1, args.gridpoints), parametrizer="ParametrizeConstAccel")
        traj = instance.compute_trajectory(0, 0)
        if traj is None:
            print(f"id {p['id']}: toppra failed", file=sys.stderr)
            continue
        rows.append({"id": p["id"], "t_uniform": p["t_star"], "t_toppra": float(traj.duration), "ratio": p["t_star"] / float(traj.duration),
                     "binding": p["binding"]})
    r = np.array([x["ratio"] for x in rows])
    summary = {"paths": len(rows), "ratio_median": float(np.median(r)), "ratio_min": float(r.min()), "ratio_p90": float(np.percentile(r, 90)),
               "ratio_max": float(r.max()), "below_one": int((r < 0.999).sum()),
               "torque_bound": sum(1 for x in rows if x["binding"] == "torque"), "limits": timing["limits"],
               "end_effector": timing["end_effector"]}
    print(json.dumps(summary, indent=2))
    if args.out:
        Path(args.out).write_text(json.dumps({"summary": summary, "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
