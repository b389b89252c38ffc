#!/usr/bin/env python3
"""FlashPlan's time scaling (uniform T* and its own TOPP-RA) vs toppra, on the same paths.

FlashPlan scales the executed curve q(s) uniformly (t = s T*) or time-optimally (TOPP-RA in
Rust, `flashplan timing --method topp`). toppra (PyPI `toppra` 0.6) re-parameterizes the same
geometric path time-optimally under the same limits: joint velocity limits and joint torque
limits, with inverse dynamics from Pinocchio on the project's URDF (the same model FlashPlan
uses, tested to 1e-9), on the same grid with the same discretization (interpolation: each
interval's s'' within the limits at both of its ends). Reported: T_flashplan_topp / T_toppra
(should be ~1), T*_uniform / T_toppra (>= 1), and, with --trajectories, the peak of
|tau| / tau_max and |qd| / v_max of FlashPlan's sampled TOPP trajectories recomputed here with
Pinocchio's RNEA (an independent check of the profile).

The path is the one `flashplan timing` scaled: its knots (s_i, q_i) through a clamped cubic
spline (zero end velocities), which is exactly FlashPlan's `Spline` executed curve.

    pip install toppra pin
    cargo build --release
    target/release/flashplan plan --planner rrtconnect --queries data/queries-dev.json --simplify --out /tmp/r.json
    target/release/flashplan timing --results /tmp/r.json --method topp --grid 400 \
        --trajectory-out /tmp/traj.json --out /tmp/t.json
    python3 bench/peers/toppra_compare.py --timing /tmp/t.json --trajectories /tmp/traj.json \
        --gridpoints 401 --out bench/results/toppra_rrtc_dev.json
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
    ap.add_argument("--trajectories", default=None, help="--trajectory-out of `flashplan timing --method topp`")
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
        pc_tau = constraint.JointTorqueConstraint(inverse_dynamics, np.stack([-tlim, tlim], axis=1), np.zeros(7),
                                                  discretization_scheme=constraint.DiscretizationType.Interpolation)
        instance = algo.TOPPRA([pc_vel, pc_tau], path, gridpoints=np.linspace(0, 1, args.gridpoints), parametrizer="ParametrizeConstAccel")
        traj = instance.compute_trajectory(0, 0)
        if traj is None:
            print(f"id {p['id']}: toppra failed", file=sys.stderr)
            continue
        t_ta = float(traj.duration)
        row = {"id": p["id"], "t_uniform": p["t_star"], "t_toppra": t_ta, "ratio": p["t_star"] / t_ta, "binding": p["binding"]}
        if "t_topp" in p:
            row["t_flashplan_topp"] = p["t_topp"]
            row["topp_vs_toppra"] = p["t_topp"] / t_ta
        rows.append(row)
    r = np.array([x["ratio"] for x in rows])
    summary = {"paths": len(rows), "gridpoints": args.gridpoints,
               "uniform_vs_toppra_median": float(np.median(r)), "uniform_vs_toppra_min": float(r.min()),
               "uniform_vs_toppra_p90": float(np.percentile(r, 90)), "uniform_vs_toppra_max": float(r.max()),
               "below_one": int((r < 0.999).sum()),
               "torque_bound": sum(1 for x in rows if x["binding"] == "torque"), "limits": timing["limits"],
               "end_effector": timing["end_effector"]}
    c = np.array([x["topp_vs_toppra"] for x in rows if "topp_vs_toppra" in x])
    if len(c):
        summary.update({"flashplan_topp_vs_toppra_median": float(np.median(c)), "flashplan_topp_vs_toppra_min": float(c.min()),
                        "flashplan_topp_vs_toppra_max": float(c.max()),
                        "within_2_percent": int((np.abs(c - 1) <= 0.02).sum())})
    if args.trajectories:
        peaks = []
        for tr in json.loads(Path(args.trajectories).read_text())["trajectories"]:
            tau = np.array([inverse_dynamics(q, qd, qdd) for q, qd, qdd in zip(tr["q"], tr["qd"], tr["qdd"])])
            peaks.append((float(np.max(np.abs(tau) / tlim)), float(np.max(np.abs(np.array(tr["qd"])) / vlim))))
        pt = np.array(peaks)
        summary.update({"recomputed_torque_peak_median": float(np.median(pt[:, 0])), "recomputed_torque_peak_max": float(pt[:, 0].max()),
                        "recomputed_velocity_peak_max": float(pt[:, 1].max()), "trajectories_checked": len(peaks)})
    print(json.dumps(summary, indent=2))
    if args.out:
        Path(args.out).write_text(json.dumps({"summary": summary, "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
