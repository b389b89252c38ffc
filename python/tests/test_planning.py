"""Planning, time scaling and catching from Python against the CLI on the same inputs (same plans
for the same seeds), batches against single calls, and the GIL released while planning."""
import json
import threading
import time

import numpy as np
import pytest

import flashplan

A = np.array([0.0, -0.8, 0.0, -2.4, 0.0, 1.6, 0.8])
B = np.array([1.2, 0.3, 0.0, -1.6, 0.0, 1.9, 0.8])


@pytest.fixture(scope="module")
def first_queries(tmp_path_factory, dev_queries):
    queries = flashplan.load_queries(dev_queries)[:12]
    path = tmp_path_factory.mktemp("q") / "queries.json"
    flashplan.save_queries(path, queries, name="dev-head")
    return path, flashplan.load_queries(path)


@pytest.mark.parametrize("planner,flags", [("rrtconnect", ["--time-limit", "2"]), ("flashplan-verified", ["--deadline", "1"])])
def test_plans_equal_the_cli_for_the_same_seeds(planner, flags, first_queries, cli, tmp):
    path, queries = first_queries
    out = tmp / "results.json"
    cli("plan", "--planner", planner, "--queries", path, "--out", out, *flags)
    ref = json.loads(out.read_text())["results"]
    deadline = float(flags[1])
    for k, (q, r) in enumerate(zip(queries, ref)):
        p = flashplan.plan(q.q_init, q.q_goal, q.scene, planner=planner, deadline=deadline, seed=k)
        assert p.success == r["success"] and p.status == r["status"], q.id
        np.testing.assert_array_equal(p.path, np.array(r["path"]).reshape(-1, 7), err_msg=f"query {q.id}")
        assert p.stage == r.get("stage")
    many = flashplan.plan_many(
        np.stack([q.q_init for q in queries]),
        np.stack([q.q_goal for q in queries]),
        [q.scene for q in queries],
        planner=planner,
        deadline=deadline,
    )
    for p, r in zip(many, ref):
        np.testing.assert_array_equal(p.path, np.array(r["path"]).reshape(-1, 7))


def test_every_planner_plans_and_its_plan_validates():
    robot = flashplan.Robot()
    scene = flashplan.Scene(boxes=[([0.5, 0.0, 0.4], [0.1, 0.6, 0.1])])
    checker = flashplan.Checker(robot, scene)
    names = flashplan.planner_names()
    assert {"rrtconnect", "prm", "flashplan", "flashplan-verified"} <= set(names)
    for name in names:
        p = flashplan.plan(A, B, checker, planner=name, deadline=1.0, seed=3)
        assert p.planner == name
        if name == "flashplan":
            continue  # the raw network is not verified
        assert p.success, name
        v = checker.validate(p, A, B)
        assert v == {"path_valid": True, "executed_curve_valid": True, "starts_and_ends_right": True}, name
        assert checker.validate(p, A, B, certified=True)["executed_curve_certified"] == p.curve.is_certified(checker)
        assert p.planning_time_us > 0 and p.path.shape[1] == 7
        q, qd, qdd = p.curve(np.linspace(0, 1, 11))
        assert q.shape == (11, 7)
        np.testing.assert_allclose(q[0], A, atol=1e-9)
        np.testing.assert_allclose(q[-1], B, atol=1e-9)
        assert p.curve.is_valid(checker)


def test_an_invalid_start_is_a_status_not_an_error():
    robot = flashplan.Robot()
    inside = flashplan.Scene(boxes=[(robot.fk(A)[:3, 3], [0.3, 0.3, 0.3])])
    p = flashplan.plan(A, B, inside)
    assert not p.success and p.status == "invalid_start" and p.path.shape == (0, 7) and p.curve is None


def test_time_scaling_matches_the_cli(first_queries, cli, tmp):
    path, queries = first_queries
    out = tmp / "results.json"
    cli("plan", "--planner", "rrtconnect", "--queries", path, "--out", out, "--time-limit", "2")
    uniform = json.loads(cli("timing", "--results", out).stdout)["paths"]
    optimal = json.loads(cli("timing", "--results", out, "--method", "topp").stdout)["paths"]
    entries = {r.id: r for r in flashplan.load_results(out)}
    for u, o in zip(uniform, optimal):
        curve = entries[u["id"]].curve
        s = flashplan.time_scale(curve)
        assert s.t_star == pytest.approx(u["t_star"], rel=1e-12)
        assert (s.binding, s.binding_joint) == (u["binding"], u["binding_joint"])
        t = flashplan.time_optimal(curve)
        assert t.duration == pytest.approx(o["duration_s"], rel=1e-9)
        # Sampling in seconds: the ends at rest, velocities within the limits at the grid
        # points (where TOPP-RA imposes them).
        q, qd, _ = t(t.grid_times)
        np.testing.assert_allclose(q[0], curve(0.0)[0])
        np.testing.assert_allclose(qd[[0, -1]], 0, atol=1e-9)
        assert np.all(np.abs(qd) <= flashplan.Robot().velocity_limits * (1 + 1e-6))
        q_u, qd_u, _ = s(np.array([0.0, s.t_star]))
        np.testing.assert_allclose(qd_u, 0, atol=1e-9)


def test_catching_episodes_match_the_cli_and_are_deterministic(cli, tmp):
    cli("catch", "--planners", "rrtconnect", "--episodes", "2", "--sweep-throws", "0", "--seed", "0", "--out", tmp)
    rows = [line.split(",") for line in (tmp / "episodes.csv").read_text().splitlines()]
    head, rows = rows[0], rows[1:]
    for index, row in enumerate(rows[:2]):
        ref = dict(zip(head, row))
        e = flashplan.catch_episode(planner="rrtconnect", seed=0, index=index)
        assert e.outcome.replace("_", "") == ref["outcome"].lower()
        assert e.t_star == pytest.approx(float(ref["t_star_s"]), abs=1e-6)
        assert e.speed_x == pytest.approx(float(ref["speed_x"]), abs=1e-3)
        again = flashplan.catch_episode(planner="rrtconnect", seed=0, index=index)
        assert again.outcome == e.outcome and again.t_star == e.t_star
        # The same motion step by step; t_plan is measured live, so the number of steps before
        # the ball arrives (and the last sample) can differ by one.
        n = min(len(again.q), len(e.q)) - 1
        np.testing.assert_array_equal(again.q[:n], e.q[:n])
        assert e.q.shape == e.tau.shape and e.ball.shape == (e.q.shape[0], 3) and e.t.shape == (e.q.shape[0],)


def count_while_alive(thread):
    count = 0
    t0 = time.perf_counter()
    thread.start()
    while thread.is_alive():
        count += 1
    thread.join()
    return count, time.perf_counter() - t0


def test_planning_releases_the_gil(dev_queries):
    # While one thread is inside a long planning call, this thread keeps counting: with the GIL
    # held it would count only in the planner's Python prologue and epilogue. The rate of the
    # same loop beside a thread that sleeps (which releases the GIL) is the reference.
    robot = flashplan.Robot()
    q = next(q for q in flashplan.load_queries(dev_queries) if q.id == 24)
    # 100x the motion checks: RRT-Connect runs to its deadline on this query.
    fine = flashplan.Checker(robot, q.scene, resolution=2e-4)
    results = {}
    worker = threading.Thread(target=lambda: results.update(p=flashplan.plan_many(
        np.stack([q.q_init] * 2), np.stack([q.q_goal] * 2), fine, planner="rrtconnect", deadline=0.3)))
    count, elapsed = count_while_alive(worker)
    reference, ref_elapsed = count_while_alive(threading.Thread(target=lambda: time.sleep(0.2)))
    rate = reference / ref_elapsed
    assert elapsed > 0.25, elapsed
    assert count > 0.3 * rate * elapsed, (count, rate, elapsed)
    assert all(p.planner == "rrtconnect" for p in results["p"])


def test_catching_with_noisy_perception_replans_from_the_moving_arm():
    # 5 mm of noise moves the estimate: a re-planning episode re-plans; one-shot never does.
    replanned = [flashplan.catch_episode(planner="rrtconnect", index=k, perception_noise=0.005, replan=True) for k in range(3)]
    assert all(e.perception_noise == 0.005 for e in replanned)
    assert sum(e.replans for e in replanned) > 0
    one_shot = flashplan.catch_episode(planner="rrtconnect", index=0, perception_noise=0.005)
    assert one_shot.replans == 0 and one_shot.replans_dropped == 0
    # Noise 0 is the exact state: re-planning has nothing to re-plan.
    exact = flashplan.catch_episode(planner="rrtconnect", index=0, replan=True)
    assert exact.replans == 0 and exact.perception_noise == 0.0
    with pytest.raises(ValueError, match="perception noise"):
        flashplan.catch_episode(perception_noise=-0.001)
