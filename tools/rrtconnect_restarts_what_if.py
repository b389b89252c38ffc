#!/usr/bin/env python3
"""Would restarting RRT-Connect shorten its tail? Replays runs of the same queries with other seeds.

RRT-Connect's time on one query is random (its samples). If the tail came from unlucky runs of
easy queries, restarting with a fresh seed after a cut-off would shorten it; if it came from
hard queries, restarts only throw work away. This replays restart policies from the per-query
times of several `flashplan bench planners --planners rrtconnect --seed S` runs of the same
query file (each run one draw per query; standard library only):

- none: one run, as the planner does;
- fixed B: restart every B us;
- luby B: restart after B times the Luby sequence (1, 1, 2, 1, 1, 2, 4, ...);
- geometric B, r: restart after B, B r, B r^2, ... us.

Each attempt draws one of the recorded times of that query at random; a query never solved in
any run is left out (it is infeasible for every policy). Times cap at the deadline.

    for k in $(seq 0 19); do
      flashplan bench planners --queries blocked.json --planners rrtconnect \\
          --time-limit 0.01 --seed $((k * 1000003)) --out runs/s$k
    done
    python3 tools/rrtconnect_restarts_what_if.py runs/s*/latency.csv
"""
import csv
import random
import sys

DEADLINE_US = 2000.0
TRIALS = 5


def luby(i):
    """The i-th term (1-based) of the Luby sequence."""
    k = 1
    while (1 << k) - 1 < i:
        k += 1
    if (1 << k) - 1 == i:
        return 1 << (k - 1)
    return luby(i - (1 << (k - 1)) + 1)


def replay(samples, cutoff, rng):
    """Latencies of every query under the restart policy `cutoff(attempt)`, TRIALS draws each."""
    out = []
    for times in samples.values():
        for _ in range(TRIALS):
            total, attempt = 0.0, 0
            while total < DEADLINE_US:
                draw = rng.choice(times)
                limit = cutoff(attempt)
                if draw <= limit:
                    total += draw
                    break
                total += limit
                attempt += 1
            out.append(min(total, DEADLINE_US))
    return sorted(out)


def main(paths):
    runs = []
    for path in paths:
        with open(path) as f:
            runs.append({r["id"]: float(r["planning_time_us"]) if r["success"] == "true" else float("inf")
                         for r in csv.DictReader(f)})
    samples = {q: [run[q] for run in runs] for q in runs[0]}
    samples = {q: t for q, t in samples.items() if min(t) < float("inf")}
    print(f"{len(samples)} queries solved in some of {len(runs)} runs; latency (us) at a {DEADLINE_US:.0f} us deadline")
    print(f"{'policy':<18} {'p50':>6} {'p90':>6} {'p95':>6} {'p99':>6}  at deadline")
    policies = [("none", lambda k: float("inf"))]
    for b in (100, 200, 300):
        policies += [(f"fixed {b}", lambda k, b=b: b), (f"luby {b}", lambda k, b=b: b * luby(k + 1)),
                     (f"geometric {b}, 2", lambda k, b=b: b * 2.0 ** k)]
    rng = random.Random(1)
    for name, cutoff in policies:
        t = replay(samples, cutoff, rng)
        q = [t[int(p * len(t))] for p in (0.5, 0.9, 0.95, 0.99)]
        late = sum(x >= DEADLINE_US for x in t) / len(t)
        print(f"{name:<18} " + " ".join(f"{x:6.0f}" for x in q) + f"  {100 * late:.2f} %")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit("usage: rrtconnect_restarts_what_if.py RUN1/latency.csv RUN2/latency.csv ...")
    main(sys.argv[1:])
