#!/usr/bin/env python3
"""Per-call overhead of the Python API against the Rust calls on the same inputs, in one process.

The Rust side is timed inside the extension (`flashplan._flashplan._time_is_valid`,
`_time_plan`: the same checker and planner calls in a Rust loop, no Python in between), so both
sides run the same code on the same machine in the same run. Measured:

- the validity check of one configuration (`Checker.is_valid(q)`, q of shape (7,));
- a batch of 1,000 configurations (`Checker.is_valid(Q)`, Q of shape (1000, 7)), per configuration;
- a planning call on each query of the dev set (`flashplan.plan`), the Python call's wall time
  minus the Rust call's wall time, for RRT-Connect and flashplan-verified.

Each figure is the median over rounds that alternate Python and Rust. Beside them, VAMP's Python
figures recorded on this machine kind: its planning calls' wall time minus its own timer, from
../shared/reference/mbm/vamp_rrtc_mbm.csv (vamp-planner 0.6.4), and its `validate` call (~8 us,
as the Python API issue records it).

    pip install ./python
    python3 bench/peers/python_api.py [--queries data/queries-dev.json] [--out bench/results/python_api.json]
"""
import argparse
import csv
import json
import statistics
import time
from pathlib import Path

import numpy as np

import flashplan
from flashplan import _flashplan as native

ROOT = Path(__file__).resolve().parents[2]
VAMP_CSV = ROOT.parent / "shared" / "reference" / "mbm" / "vamp_rrtc_mbm.csv"


def per_call_ns(fn, calls):
    t0 = time.perf_counter_ns()
    for _ in range(calls):
        fn()
    return (time.perf_counter_ns() - t0) / calls


def single_check(checker, q, rounds):
    py, rust = [], []
    for _ in range(rounds):
        py.append(per_call_ns(lambda: checker.is_valid(q), 20_000))
        rust.append(native._time_is_valid(checker, q, 20_000))
    return statistics.median(py), statistics.median(rust)


def batch_check(checker, qs, rounds):
    py, rust = [], []
    for _ in range(rounds):
        py.append(per_call_ns(lambda: checker.is_valid(qs), 50) / len(qs))
        rust.append(native._time_is_valid(checker, qs, 50))
    return statistics.median(py), statistics.median(rust)


def planning_overhead(queries, planner, repeats):
    overheads, own = [], []
    for q in queries:
        args = (q.q_init, q.q_goal, q.scene)
        flashplan.plan(*args, planner=planner)  # the planner is made once per thread
        t0 = time.perf_counter_ns()
        for _ in range(repeats):
            p = flashplan.plan(*args, planner=planner)
        py_us = (time.perf_counter_ns() - t0) / repeats / 1e3
        rust_us = native._time_plan(*args, planner=planner, repeats=repeats)
        overheads.append(py_us - rust_us)
        own.append(p.planning_time_us)
    return statistics.median(overheads), statistics.median(own)


def vamp_python_overhead():
    if not VAMP_CSV.exists():
        return None
    by_setting = {}
    with open(VAMP_CSV) as f:
        for row in csv.DictReader(f):
            if row["solved"] == "True":
                by_setting.setdefault(row["setting"], []).append((int(row["wall_ns"]) - int(row["nanoseconds"])) / 1e3)
    return {s: statistics.median(v) for s, v in by_setting.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--queries", default=str(ROOT / "data" / "queries-dev.json"))
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--repeats", type=int, default=5, help="planning calls per query and side")
    ap.add_argument("--limit", type=int, default=300, help="queries of the file to plan")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()

    robot = flashplan.Robot()
    queries = flashplan.load_queries(args.queries)[: args.limit]
    checker = flashplan.Checker(robot, queries[0].scene)
    rng = np.random.default_rng(0)
    qs = rng.uniform(robot.lower, robot.upper, size=(1000, 7))
    single_py, single_rust = single_check(checker, qs[0].copy(), args.rounds)
    batch_py, batch_rust = batch_check(checker, qs, args.rounds)
    report = {
        "single_check_ns": {"python": single_py, "rust": single_rust, "overhead": single_py - single_rust},
        "batch_check_ns_per_configuration": {"python": batch_py, "rust": batch_rust, "ratio": batch_py / batch_rust},
        "planning_call_overhead_us": {},
        "vamp_python_planning_overhead_us": vamp_python_overhead(),
        "vamp_python_validate_us": 8.0,
        "queries": len(queries),
    }
    for planner in ["rrtconnect", "flashplan-verified"]:
        overhead, own = planning_overhead(queries, planner, args.repeats)
        report["planning_call_overhead_us"][planner] = {"median_overhead": overhead, "median_planning_time": own}
    print(json.dumps(report, indent=2))
    print(
        f"one check: {single_py:.0f} ns from Python ({single_rust:.0f} ns in Rust); "
        f"batch of 1000: {batch_py:.0f} ns per configuration, {batch_py / batch_rust:.2f}x Rust; "
        + "; ".join(
            f"{k} planning call +{v['median_overhead']:.1f} us over Rust" for k, v in report["planning_call_overhead_us"].items()
        )
    )
    if args.out:
        Path(args.out).write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
