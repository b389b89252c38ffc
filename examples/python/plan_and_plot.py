#!/usr/bin/env python3
"""Plan one query with verified FlashPlan and plot the end-effector path (matplotlib).

    python3 examples/python/plan_and_plot.py [--out plan.png]
"""
import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import flashplan  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="plan.png")
    args = ap.parse_args()

    robot = flashplan.Robot(end_effector="catcher", limits="paper")
    scene = flashplan.Scene(boxes=[([0.5, 0.0, 0.4], [0.1, 0.6, 0.1])])
    scene.add_cylinder([0.3, -0.45, 0.3], radius=0.05, length=0.6)
    q_init = np.array([0.0, -0.8, 0.0, -2.4, 0.0, 1.6, 0.8])
    q_goal = np.array([1.2, 0.3, 0.0, -1.6, 0.0, 1.9, 0.8])
    # The default deadline is 2 ms; a loaded machine (a CI runner) gets 50 ms here.
    plan = flashplan.plan(q_init, q_goal, scene, planner="flashplan-verified", robot=robot, deadline=0.05)
    print(plan, "stage", plan.stage)
    if not plan.success:
        raise SystemExit(f"no plan: {plan.status}")

    q, _, _ = plan.curve(np.linspace(0.0, 1.0, 200))
    tip = robot.fk(q)[:, :3, 3]  # (200, 3): the end effector along the executed curve
    knots = robot.fk(plan.path)[:, :3, 3]
    timed = flashplan.time_optimal(plan.curve, robot)

    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*tip.T, label="end effector (executed curve)")
    ax.scatter(*knots.T, color="k", s=12, label="waypoints")
    for b in scene.boxes:
        c, s = np.array(b["center"]), np.array(b["size"])
        ax.bar3d(*(c - s / 2), *s, alpha=0.25, color="tab:red")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"{plan.planner}: {plan.planning_time_us:.0f} us to plan, {timed.duration:.2f} s to execute")
    ax.legend(loc="upper left")
    fig.savefig(args.out, dpi=100)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
