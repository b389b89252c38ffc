#!/usr/bin/env python3
"""Run one ball-catching episode and plot the joint trajectory and torques (matplotlib).

    python3 examples/python/catch_and_plot.py [--planner flashplan-verified] [--index 0] [--out catch.png]
"""
import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import flashplan  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--planner", default="flashplan-verified")
    ap.add_argument("--index", type=int, default=0, help="baseline throw of the run seeded 0")
    ap.add_argument("--out", default="catch.png")
    args = ap.parse_args()

    episode = flashplan.catch_episode(planner=args.planner, seed=0, index=args.index, every=5)
    print(episode)
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    for j in range(7):
        top.plot(episode.t, episode.q[:, j], label=f"joint {j + 1}")
        bottom.plot(episode.t, episode.tau[:, j])
    for ax in (top, bottom):
        ax.axvline(episode.t_plan, color="k", lw=0.8, ls="--")
        ax.axvline(episode.t_arr, color="tab:red", lw=0.8, ls="--")
    top.set_ylabel("q (rad)")
    bottom.set_ylabel("commanded torque (Nm)")
    bottom.set_xlabel("time from perception (s); dashed: plan ready, ball arrives")
    top.set_title(f"{episode.planner}: {episode.outcome} (t_plan {episode.t_plan * 1e3:.2f} ms, motion {episode.t_star:.3f} s)")
    top.legend(ncol=4, fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
