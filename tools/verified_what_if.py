#!/usr/bin/env python3
"""What would make flashplan-verified faster than RRT-Connect? Replays one `bench verified` run.

Reads the answers.csv of `flashplan bench verified` (both planners answered every query in the
same run) and prints, per verified stage, both planners' latency on the same queries; then two
what-ifs, replayed from the recorded per-query times (standard library only):

- the network stage costing a fraction f of what it took (a cheaper forward, probe or check);
  a query the stage did not solve keeps RRT-Connect's own time after it;
- RRT-Connect first for a budget B on every query whose straight line is blocked, the network
  stage after it (its recorded time) where RRT-Connect did not finish within B;
- a second thread running RRT-Connect beside the network stage from the start, the answer
  whichever valid plan comes first, plus a hand-over overhead O.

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


def line(name, times, solved, solved_times):
    cells = " ".join(f"p{p} {percentile(times, p):6.0f}" for p in PERCENTILES)
    return f"{name:34s} {cells} | solved {solved}, their p99 {percentile(solved_times, 99):5.0f}"


def main(path):
    # The first round only (answers.csv of `--rounds N` holds every round; older files none).
    rows = [r for r in csv.DictReader(open(path)) if r.get("round", "0") == "0"]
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
    for name, runs in [("RRT-Connect alone", rrtc), ("flashplan-verified as run", verified)]:
        solved = [t(runs[i]) for i in ids if ok(runs[i])]
        print(line(name, [t(runs[i]) for i in ids], len(solved), solved))

    def replay(name, answer):
        """One what-if: `answer(v, c)` gives a blocked-line query's (time, solved) from its two
        recorded answers; straight-line queries keep their recorded answer."""
        times, solved = [], []
        for i in ids:
            v, c = verified[i], rrtc[i]
            time, done = (t(v), True) if v["stage"] == "straight_line" else answer(v, c)
            times.append(min(time, deadline) if done else deadline)
            if done:
                solved.append(min(time, deadline))
        print(line(name, times, len(solved), solved))

    # The network stage's recorded time is everything after the straight line (the straight
    # line's own time is about RRT-Connect's on a straight-line query).
    print("\nthe network stage at a fraction f of its recorded time:")
    for f in [0.75, 0.5, 0.35, 0.25]:

        def cheaper(v, c, f=f):
            if v["stage"].startswith("network"):
                return t(v) * f, True
            if v["stage"] == "fallback" and ok(c):
                # The stage ran (~200 us recorded at f = 1), then RRT-Connect.
                return 200 * f + t(c), 200 * f + t(c) < deadline
            return deadline, False

        replay(f"  f = {f}", cheaper)

    print("\nRRT-Connect first for B us on blocked lines, then the network stage:")
    for budget in [50, 100, 200, 300]:

        def rrtc_first(v, c, budget=budget):
            if ok(c) and t(c) <= budget:
                return t(c), True
            if v["stage"].startswith("network"):
                return budget + t(v), True
            if v["stage"] == "fallback":
                return budget + t(v), budget + t(v) <= deadline
            return deadline, False

        replay(f"  B = {budget}", rrtc_first)

    # Not a peer on equal terms: two cores against RRT-Connect's one (RRT-Connect racing
    # itself on two would gain too). The replay takes the two threads as independent; on this
    # VM they are not: a prototype (docs/PERFORMANCE.md) ran RRT-Connect 1.3x slower beside the
    # forward and ended up slower than RRT-Connect alone.
    print("\na second thread running RRT-Connect from the start beside the network stage (+ O us):")
    for overhead in [1, 5, 20]:

        def race(v, c, overhead=overhead):
            wins = [t(c)] if ok(c) else []
            if v["stage"].startswith("network"):
                wins.append(t(v))
            return (min(wins) + overhead, True) if wins else (deadline, False)

        replay(f"  O = {overhead}", race)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
