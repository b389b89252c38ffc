#!/usr/bin/env python3
"""Peer benchmark: OMPL's planners with validity checking through a Python callback.

This is how a Python user of OMPL (PyPI `ompl` 2.x, whose bindings expose RRT, PRM, RRT* and
RRT-Connect) would plan for the Panda: the state validity checker is a Python function, here a
numpy implementation of the same sphere model (parsed from the project's robot/*.urdf and
robot/panda.json: spheres vs boxes, floor, self-collision pairs). Motions are checked by OMPL's
DiscreteMotionValidator at an L2 step of 0.02 rad (ours: 0.02 rad max-norm, so OMPL's check is
at least as fine). Planning time is OMPL's own solve time to the first exact solution.

Writes DIR/ompl_latency.csv and DIR/ompl_summary.csv in the schema of `flashplan bench
planners`; with --with-flashplan it also runs `flashplan bench planners` on the same queries in
the same run and prints a ratio table (plus VAMP's recorded RRT-Connect figures on the dev set).
Our `rrtconnect` balances its trees as VAMP's does; `rrtconnect-alternating` is OMPL's
algorithm (trees swap every iteration), for a like-for-like run pass it to `flashplan bench
planners` yourself.

    pip install ompl==2.0.1 numpy
    cargo build --release
    python3 bench/peers/ompl_planners.py --queries data/queries-dev.json --out bench/results/planners \
        --end-effector hand --limit 100 --with-flashplan
"""
import argparse
import csv
import json
import math
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from ompl import base as ob
from ompl import util as ou
from ompl import geometric as og

ROOT = Path(__file__).resolve().parents[2]
PLANNERS = {"rrt": og.RRT, "prm": og.PRM, "rrtstar": og.RRTstar, "rrtconnect": og.RRTConnect}
# The 1.x bindings (Boost.Python, PyPI ompl 1.7.0) expose EST too; 2.x's do not.
if hasattr(og, "EST"):
    PLANNERS["est"] = og.EST


def rpy_matrix(r, p, y):
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


class SphereModel:
    """The project's sphere collision model, in numpy."""

    def __init__(self, end_effector):
        config = json.loads((ROOT / "robot/panda.json").read_text())
        urdf = ET.parse(ROOT / "robot" / config["end_effectors"][end_effector]["urdf"]).getroot()
        self.joints = []  # (name, parent, child, T_origin, revolute, lo, hi)
        for j in urdf.findall("joint"):
            o = j.find("origin")
            xyz = [float(v) for v in o.get("xyz").split()]
            rpy = [float(v) for v in o.get("rpy").split()]
            t = np.eye(4)
            t[:3, :3] = rpy_matrix(*rpy)
            t[:3, 3] = xyz
            lim = j.find("limit")
            self.joints.append((j.get("name"), j.find("parent").get("link"), j.find("child").get("link"), t,
                                j.get("type") == "revolute",
                                float(lim.get("lower")) if lim is not None else 0.0,
                                float(lim.get("upper")) if lim is not None else 0.0))
        self.lower = np.array([j[5] for j in self.joints if j[4]])
        self.upper = np.array([j[6] for j in self.joints if j[4]])
        self.spheres = {}
        for link in urdf.findall("link"):
            s = [([float(v) for v in c.find("origin").get("xyz").split()], float(c.find("geometry/sphere").get("radius")))
                 for c in link.findall("collision")]
            if s:
                self.spheres[link.get("name")] = (np.array([c for c, _ in s]), np.array([r for _, r in s]))
        self.pairs = [(a, b) for a, b in config["self_collision_pairs"] if a in self.spheres and b in self.spheres]
        base = self.spheres[config["base_link"]]
        self.base = config["base_link"]
        self.boxes_lo = np.zeros((0, 3))
        self.boxes_hi = np.zeros((0, 3))
        self.floor_z = float(np.min(base[0][:, 2] - base[1])) - config["floor_clearance"]

    def set_scene(self, boxes, floor_z):
        c = np.array([b["center"] for b in boxes]).reshape(-1, 3)
        s = np.array([b["size"] for b in boxes]).reshape(-1, 3)
        self.boxes_lo, self.boxes_hi, self.floor_z = c - s / 2, c + s / 2, floor_z

    def world_spheres(self, q):
        frames = {self.base: np.eye(4)}
        k = 0
        for name, parent, child, t, revolute, lo, hi in self.joints:
            m = frames[parent] @ t
            if revolute:
                c, s = math.cos(q[k]), math.sin(q[k])
                m = m @ np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
                k += 1
            frames[child] = m
        return {link: (centers @ frames[link][:3, :3].T + frames[link][:3, 3], r) for link, (centers, r) in self.spheres.items()}

    def is_valid(self, q):
        q = np.asarray(q)
        if np.any(q < self.lower) or np.any(q > self.upper):
            return False
        w = self.world_spheres(q)
        for link, (c, r) in w.items():
            if link != self.base and np.any(c[:, 2] - r < self.floor_z):
                return False
            if len(self.boxes_lo):
                d = np.maximum(np.maximum(self.boxes_lo[None] - c[:, None], c[:, None] - self.boxes_hi[None]), 0.0)
                if np.any((d ** 2).sum(-1) < (r ** 2)[:, None]):
                    return False
        for a, b in self.pairs:
            (ca, ra), (cb, rb) = w[a], w[b]
            d2 = ((ca[:, None] - cb[None]) ** 2).sum(-1)
            if np.any(d2 < (ra[:, None] + rb[None]) ** 2):
                return False
        return True


def plan_all(model, queries, floor_z, names, time_limit):
    ou.setLogLevel(ou.LOG_WARN)
    space = ob.RealVectorStateSpace(7)
    bounds = ob.RealVectorBounds(7)
    for i in range(7):
        bounds.setLow(i, float(model.lower[i]))
        bounds.setHigh(i, float(model.upper[i]))
    space.setBounds(bounds)
    counter = [0]

    def valid(state):
        counter[0] += 1
        return model.is_valid([state[i] for i in range(7)])

    rows = []
    for name in names:
        for q in queries:
            model.set_scene(q["boxes"], floor_z)
            ss = og.SimpleSetup(space)
            # OMPL 2.x (nanobind) takes a Python callable, 1.x a wrapped function.
            checker_fn = getattr(ob, "StateValidityCheckerFn", None)
            ss.setStateValidityChecker(checker_fn(valid) if checker_fn else valid)
            si = ss.getSpaceInformation()
            si.setStateValidityCheckingResolution(0.02 / space.getMaximumExtent())
            if hasattr(ob, "StateValidityCheckerFn"):  # 1.x: scoped states
                start, goal = ob.State(space), ob.State(space)
            else:
                start, goal = space.allocState(), space.allocState()
            for i in range(7):
                start[i], goal[i] = q["q_init"][i], q["q_goal"][i]
            ss.setStartAndGoalStates(start, goal)
            ss.setPlanner(PLANNERS[name](si))
            counter[0] = 0
            status = ss.solve(time_limit)
            solved = bool(ss.haveExactSolutionPath())
            t_us = ss.getLastPlanComputationTime() * 1e6
            length = ss.getSolutionPath().length() if solved else 0.0
            rows.append({"planner": name, "id": q["id"], "success": solved, "planning_time_us": t_us,
                         "path_length": length, "validity_checks": counter[0]})
            print(f"\r{name}: query {q['id']} {'ok' if solved else str(status)}   ", end="", file=sys.stderr)
        print(file=sys.stderr)
    return rows


def percentile(v, p):
    v = sorted(v)
    return v[round((len(v) - 1) * p)] if v else 0.0


def summarize(rows, names, n):
    out = []
    for name in names:
        t = [r["planning_time_us"] for r in rows if r["planner"] == name and r["success"]]
        out.append({"planner": name, "queries": n, "solved": len(t), "success_rate": len(t) / n,
                    "median_us": percentile(t, 0.5), "p90_us": percentile(t, 0.9), "p99_us": percentile(t, 0.99),
                    "max_us": percentile(t, 1.0)})
    return out


def write_csv(path, rows, fields):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--queries", default=str(ROOT / "data/queries-dev.json"))
    ap.add_argument("--out", required=True)
    ap.add_argument("--planners", default="rrt,prm,rrtstar,rrtconnect")
    ap.add_argument("--time-limit", type=float, default=2.0)
    ap.add_argument("--limit", type=int, default=None, help="only the first N queries")
    ap.add_argument("--end-effector", default="catcher", choices=["none", "hand", "catcher"])
    ap.add_argument("--with-flashplan", action="store_true")
    args = ap.parse_args()
    names = args.planners.split(",")
    data = json.loads(Path(args.queries).read_text())
    queries = data["queries"][: args.limit] if args.limit else data["queries"]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model = SphereModel(args.end_effector)
    t0 = time.time()
    rows = plan_all(model, queries, data["floor_z"], names, args.time_limit)
    fields = ["planner", "id", "success", "planning_time_us", "path_length", "validity_checks"]
    write_csv(out / "ompl_latency.csv", rows, fields)
    summary = summarize(rows, names, len(queries))
    write_csv(out / "ompl_summary.csv", summary, list(summary[0].keys()))
    print(f"OMPL done in {time.time() - t0:.0f} s", file=sys.stderr)

    ours = {}
    if args.with_flashplan:
        sub = Path(tempfile.mkdtemp(prefix="flashplan-ompl-")) / "queries-subset.json"
        sub.write_text(json.dumps({**data, "queries": queries}))
        subprocess.run([str(ROOT / "target/release/flashplan"), "bench", "planners", "--queries", str(sub), "--planners", "all",
                        "--time-limit", str(args.time_limit), "--out", str(out), "--end-effector", args.end_effector], check=True)
        with open(out / "summary.csv") as f:
            ours = {r["planner"]: r for r in csv.DictReader(f)}
    print(f"\n{len(queries)} queries, end effector {args.end_effector}, time limit {args.time_limit} s; times over solved queries (us)")
    print("| planner | FlashPlan solved | median | p99 | max | OMPL+Python solved | median | p99 | max | median ratio OMPL/FlashPlan |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for s in summary:
        o = ours.get(s["planner"])
        if o:
            ratio = s["median_us"] / max(float(o["median_us"]), 1e-9)
            print(f"| {s['planner']} | {o['solved']} | {float(o['median_us']):.0f} | {float(o['p99_us']):.0f} | {float(o['max_us']):.0f} "
                  f"| {s['solved']} | {s['median_us']:.0f} | {s['p99_us']:.0f} | {s['max_us']:.0f} | {ratio:.0f}x |")
        else:
            print(f"| {s['planner']} | - | - | - | - | {s['solved']} | {s['median_us']:.0f} | {s['p99_us']:.0f} | {s['max_us']:.0f} | - |")
    vamp = ROOT / "data/vamp_rrtc_dev.csv"
    if vamp.exists():
        with open(vamp) as f:
            v = {int(r["id"]): r for r in csv.DictReader(f)}
        ids = [q["id"] for q in queries]
        t = [float(v[i]["plan_us"]) for i in ids if i in v and v[i]["solved"] == "True"]
        print(f"| vamp rrtconnect (recorded) | {len(t)} | {percentile(t, 0.5):.0f} | {percentile(t, 0.99):.0f} | {percentile(t, 1.0):.0f} | | | | | |")


if __name__ == "__main__":
    main()
