#!/usr/bin/env python3
"""What would make flashplan-verified faster than RRT-Connect? Replays one `bench verified` run.

Reads the answers.csv of `flashplan bench verified` (both planners answered every query in the
same run) and prints, per verified stage, both planners' latency on the same queries; then two
what-ifs, replayed from the recorded per-query times (standard library only):

- the network stage costing a fraction f of what it took (a cheaper forward, probe or check);
  a query the stage did not solve keeps RRT-Connect's own time after it;
- RRT-Connect first for a budget B on every query whose straight line is blocked, the network
  stage after it (its recorded time) where RRT-Connect did not finish within B.

A replay is an estimate (RRT-Connect restarted after the network stage would draw other samples),
good for ranking the options. Run from the repository root:

    python3 tools/verified_what_if.py bench/results/verified-session14/deadline_2ms/answers.csv
"""
import csv
import sys
from collections import defaultdict

PERCENTILES = [50, 90, 95, 99]


def percentile(values, p):
    v = sorted(values)
    return v[round((len(v) - 1) * p / 100)]


def line(name, times, solved):
    cells = " ".join(f"p{p} {percentile(times, p):6.0f}" for p in PERCENTILES)
    return f"{name:34s} {cells} | solved {solved}"


def main(path):
    rows = list(csv.DictReader(open(path)))
    verified = {r["id"]: r for r in rows if r["planner"] == "flashplan-verified"}
    rrtc = {r["id"]: r for r in rows if r["planner"] == "rrtconnect"}
    ids = [i for i in verified if i in rrtc]
    deadline = max(float(r["answer_us"]) for r in rows)
    t = lambda r: float(r["answer_us"])  # noqa: E731
    ok = lambda r: r["success"] == "true"  # noqa: E731

    print(f"{len(ids)} queries, deadline ~{deadline:.0f} us (answer latency in us)\n")
    print("per verified stage: verified | RRT-Connect on the same queries (median / p90 / p99)")
    by_stage = defaultdict(list)
    for i in ids:
        by_stage[verified[i]["stage"] or "none"].append(i)
    for stage, members in sorted(by_stage.items(), key=lambda kv: -len(kv[1])):
        v = [t(verified[i]) for i in members]
        c = [t(rrtc[i]) for i in members]
        spread = lambda x: " / ".join(f"{percentile(x, p):5.0f}" for p in (50, 90, 99))  # noqa: E731
        print(f"  {stage:20s} {len(members):6d}  {spread(v)}  |  {spread(c)}")
    print()
    print(line("RRT-Connect alone", [t(rrtc[i]) for i in ids], sum(ok(rrtc[i]) for i in ids)))
    print(line("flashplan-verified as run", [t(verified[i]) for i in ids], sum(ok(verified[i]) for i in ids)))

    # The network stage's recorded share of a query's time: everything after the straight line.
    # The straight line's own time is about RRT-Connect's on a straight-line query.
    print("\nthe network stage at a fraction f of its recorded time:")
    for f in [0.75, 0.5, 0.35, 0.25]:
        times, solved = [], 0
        for i in ids:
            v, c, stage = verified[i], rrtc[i], verified[i]["stage"]
            if stage == "straight_line":
                times.append(t(v))
                solved += 1
            elif stage.startswith("network"):
                times.append(t(v) * f)
                solved += 1
            elif stage == "fallback" and ok(c):
                # The stage ran (~200 us recorded at f = 1), then RRT-Connect.
                times.append(min(deadline, 200 * f + t(c)))
                solved += t(c) + 200 * f < deadline
            else:
                times.append(deadline)
        print(line(f"  f = {f}", times, solved))

    print("\nRRT-Connect first for B us on blocked lines, then the network stage:")
    for budget in [50, 100, 200, 300]:
        times, solved = [], 0
        for i in ids:
            v, c, stage = verified[i], rrtc[i], verified[i]["stage"]
            if stage == "straight_line":
                times.append(t(v))
                solved += 1
            elif ok(c) and t(c) <= budget:
                times.append(t(c))
                solved += 1
            elif stage.startswith("network"):
                times.append(budget + t(v))
                solved += 1
            elif stage == "fallback" and budget + t(v) <= deadline:
                times.append(budget + t(v))
                solved += 1
            else:
                times.append(deadline)
        print(line(f"  B = {budget}", times, solved))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
