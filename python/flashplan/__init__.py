"""FlashPlan from Python: the Franka Panda's kinematics and dynamics, sphere collision checking,
every planner (classical, learned, verified), time scaling, simulation and ball catching,
numpy in and numpy out.

    import flashplan, numpy as np
    scene = flashplan.Scene(boxes=[([0.5, 0.0, 0.4], [0.1, 0.6, 0.1])])
    plan = flashplan.plan([0, -0.8, 0, -2.4, 0, 1.6, 0.8], [1.2, 0.3, 0, -1.6, 0, 1.9, 0.8], scene)
    q, qd, qdd = plan.curve(np.linspace(0, 1, 50))
    timed = flashplan.time_optimal(plan.curve)

Every call checks its inputs (shape, dtype, NaN, joint count, limits where they matter) and
raises ValueError / FileNotFoundError with the message the command line gives; every call
releases the GIL while it computes.
"""
from ._flashplan import (
    Checker,
    Curve,
    Dataset,
    Episode,
    Plan,
    Query,
    Result,
    Robot,
    Scene,
    Simulator,
    TimeOptimal,
    TimeScaling,
    catch_episode,
    load_dataset,
    load_queries,
    load_results,
    plan,
    plan_many,
    planner_names,
    save_queries,
    save_results,
    time_optimal,
    time_scale,
)

__all__ = [
    "Checker",
    "Curve",
    "Dataset",
    "Episode",
    "Plan",
    "Query",
    "Result",
    "Robot",
    "Scene",
    "Simulator",
    "TimeOptimal",
    "TimeScaling",
    "catch_episode",
    "load_dataset",
    "load_queries",
    "load_results",
    "plan",
    "plan_many",
    "planner_names",
    "save_queries",
    "save_results",
    "time_optimal",
    "time_scale",
]
