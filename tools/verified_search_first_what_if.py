"""What if verified FlashPlan ran RRT-Connect for S us before the network, the search resumable
(going on after a failed network stage instead of restarting)?

Replays the first round of a `flashplan bench verified` answers.csv (it needs the stage_us
column): a query RRT-Connect solved within S us is answered then; otherwise the network stage's
recorded time is added. Its recorded answer is kept where it solved the query; else the answer
is the search's own time plus the network stage's, capped at the deadline (or at the network
stage + 0.3 ms below the infeasible cut-off). S = 0 is the shipped order. Standard library only.

    python3 tools/verified_search_first_what_if.py bench/results/verified-session19/fresh10k-seed4242/answers.csv
"""
import csv
import sys

DEADLINE_US = 2000.0
INFEASIBLE_SCORE = 0.1
INFEASIBLE_BUDGET_US = 300.0
UNSOLVED = float("inf")


def stage_times(row):
    return {k: float(v) for k, v in (x.split(":") for x in row["stage_us"].split("|"))} if row["stage_us"] else {}


def percentile(values, p):
    values = sorted(values)
    return values[round((len(values) - 1) * p)]


def replay(verified, rrtc, search_first_us):
    """(solved, answer times) of the search-first order over the answerable queries."""
    times, solved = [], 0
    for qid, v in verified.items():
        search_us = float(rrtc[qid]["answer_us"]) if rrtc[qid]["success"] == "true" else UNSOLVED
        stages = stage_times(v)
        if v["stage"] == "straight_line":
            answer = float(v["answer_us"])
        elif search_first_us > 0 and search_us <= search_first_us:
            answer = search_us
        else:
            network_us = stages.get("network", 0.0) + stages.get("network_check", 0.0)
            network_end = max(search_first_us, stages.get("straight_line", 0.0)) + network_us
            if v["stage"].startswith("network"):
                answer = network_end
            else:
                low_score = v["feasibility"] and float(v["feasibility"]) < INFEASIBLE_SCORE
                limit = network_end + INFEASIBLE_BUDGET_US if low_score else DEADLINE_US
                found = search_us + network_us
                answer = found if found <= limit else None
                if answer is None:
                    times.append(limit)
                    continue
        times.append(answer)
        solved += 1
    return solved, times


def main(path):
    rows = [r for r in csv.DictReader(open(path)) if r.get("round", "0") == "0"]
    answerable = lambda r: r["status"] not in ("InvalidStart", "InvalidGoal")
    verified = {r["id"]: r for r in rows if r["planner"] == "flashplan-verified" and answerable(r)}
    rrtc = {r["id"]: r for r in rows if r["planner"] == "rrtconnect"}
    for s in [0, 20, 40, 60, 100, 150]:
        solved, times = replay(verified, rrtc, s)
        print(f"search first {s:3d} us: solved {solved}, median {percentile(times, .5):.0f} us, "
              f"p90 {percentile(times, .9):.0f}, p99 {percentile(times, .99):.0f}")
    alone = [float(rrtc[q]["answer_us"]) for q in verified]
    solved = sum(rrtc[q]["success"] == "true" for q in verified)
    print(f"RRT-Connect alone: solved {solved}, median {percentile(alone, .5):.0f} us, "
          f"p90 {percentile(alone, .9):.0f}, p99 {percentile(alone, .99):.0f}")


if __name__ == "__main__":
    main(sys.argv[1])
