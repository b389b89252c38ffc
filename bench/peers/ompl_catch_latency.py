#!/usr/bin/env python3
"""Planning latencies of OMPL's RRT-Connect and EST on the catching queries: the paper's baseline
setup (OMPL from Python with a Python collision checker, as OMPL + PyBullet), for the replayed
rows of Table I. EST is exposed by the 1.x bindings (PyPI ompl 1.7.0), not by 2.x's, so both
planners run on 1.7.0 in one run.

`flashplan catch --queries-out Q` writes episode k's query (the ready pose, the fastest goal, the
scene) with id k. This plans each with OMPL (the numpy sphere-model checker of ompl_planners.py,
motions at 0.02 rad, OMPL's default planner settings) and writes, per planner, one latency in ms
per episode, in episode order, for `flashplan catch --replay NAME=FILE`. An episode without a
query (no IK solution) gets the planner's median; a query OMPL does not solve within the time
limit gets the time limit (the catch is then too late, as it would be).

    pip install ompl==1.7.0 numpy
    target/release/flashplan catch --planners "" --zero-latency --episodes 1000 --sweep-throws 0 \\
        --queries-out /tmp/catch-queries.json --out /tmp/catch-q
    python3 bench/peers/ompl_catch_latency.py --queries /tmp/catch-queries.json --episodes 1000 \\
        --planners rrtconnect,est --out bench/results/catch
"""
import argparse
import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ompl_planners import SphereModel, plan_all  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--queries", required=True, help="--queries-out of `flashplan catch`")
    ap.add_argument("--episodes", type=int, required=True)
    ap.add_argument("--planners", default="rrtconnect")
    ap.add_argument("--time-limit", type=float, default=1.0)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    data = json.loads(Path(args.queries).read_text())
    model = SphereModel("catcher")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = args.planners.split(",")
    rows = plan_all(model, data["queries"], data["floor_z"], names, args.time_limit)
    for name in names:
        mine = {r["id"]: r for r in rows if r["planner"] == name}
        solved = [r["planning_time_us"] / 1000 for r in mine.values() if r["success"]]
        median = statistics.median(solved) if solved else args.time_limit * 1000
        lines = []
        for k in range(args.episodes):
            r = mine.get(k)
            ms = median if r is None else (r["planning_time_us"] / 1000 if r["success"] else args.time_limit * 1000)
            lines.append(f"{ms:.4f}")
        (out / f"ompl_{name}_latency_ms.txt").write_text("\n".join(lines) + "\n")
        print(f"{name}: {len(solved)}/{len(mine)} solved, median {median:.1f} ms, "
              f"p90 {sorted(solved)[int(0.9 * (len(solved) - 1))]:.1f} ms", file=sys.stderr)


if __name__ == "__main__":
    main()
