"""The CLI's files from Python (query files, results files, datasets) both ways, and every
bad-input class as ValueError / FileNotFoundError with the CLI's message."""
import json

import numpy as np
import pytest

import flashplan

A = np.array([0.0, -0.8, 0.0, -2.4, 0.0, 1.6, 0.8])
B = np.array([1.2, 0.3, 0.0, -1.6, 0.0, 1.9, 0.8])


def test_query_files_round_trip_and_the_cli_reads_them(dev_queries, cli, tmp):
    queries = flashplan.load_queries(dev_queries)[:5]
    scene = flashplan.Scene(floor_z=None)
    scene.add_rotated_box([0.5, 0.2, 0.4], [0.1, 0.5, 0.1], [0.0, 0.0, 0.3826834, 0.9238795])
    extra = flashplan.Query(99, A, B, scene)
    path = tmp / "q.json"
    flashplan.save_queries(path, queries, name="head")
    back = flashplan.load_queries(path)
    assert [q.id for q in back] == [q.id for q in queries]
    for a, b in zip(queries, back):
        np.testing.assert_array_equal(a.q_init, b.q_init)
        assert a.scene.boxes == b.scene.boxes and a.scene.floor_z == b.scene.floor_z
    assert len(cli("validate", "--queries", path).stdout.splitlines()) >= 5
    other = tmp / "other.json"
    flashplan.save_queries(other, [extra])
    assert flashplan.load_queries(other)[0].scene.obstacles == scene.obstacles
    with pytest.raises(ValueError, match="differs from the first query"):
        flashplan.save_queries(tmp / "mixed.json", [queries[0], extra])


def test_results_files_are_the_clis(cli, tmp):
    scene = flashplan.Scene(boxes=[([0.5, 0.0, 0.4], [0.1, 0.6, 0.1])])
    queries = tmp / "q.json"
    flashplan.save_queries(queries, [flashplan.Query(7, A, B, scene)])
    plans = [flashplan.plan(A, B, scene, planner="rrtconnect", deadline=1.0)]
    results = tmp / "r.json"
    flashplan.save_results(results, plans, ids=[7], queries=str(queries))
    last = json.loads(cli("validate", "--queries", queries, "--results", results).stdout.splitlines()[-1])
    assert last["summary"]["executed_curve_valid"] == 1
    back = flashplan.load_results(results)[0]
    assert back.id == 7 and back.success and back.status == "solved"
    np.testing.assert_array_equal(back.path, plans[0].path)


def test_datasets_read_and_write_as_the_cli_does(cli, tmp):
    cli("dataset", "generate", "--samples", "12", "--seed", "1", "--out", tmp / "ds")
    d = flashplan.load_dataset(tmp / "ds")
    assert len(d) == 12 and d.context.shape == (12, 8, 7) and d.grid.shape == (12, 64, 64)
    assert d.q.shape == (12, 8, 7) and d.q_init.shape == (12, 7) and set(d.split) <= {"train", "val", "test"}
    assert d.meta["seed"] == 1
    part = d.subset([3, 1])
    part.save(tmp / "part")
    again = flashplan.load_dataset(tmp / "part")
    np.testing.assert_array_equal(again.q_init, d.q_init[[3, 1]])
    np.testing.assert_array_equal(again.grid, d.grid[[3, 1]])
    robot = flashplan.Robot()
    # The stored label paths are valid in their scenes.
    for k in np.flatnonzero(d.feasible)[:3]:
        c = flashplan.Checker(robot, d.scenes[k])
        assert c.is_valid(d.q_init[k]) and c.is_valid(d.q_goal[k])


def test_bad_inputs_raise_the_clis_errors(cli, tmp):
    scene = flashplan.Scene()
    robot = flashplan.Robot()
    checker = flashplan.Checker(robot, scene)
    cases = [
        (lambda: flashplan.plan(A[:6], B, scene), "shape (7,) or (N, 7)"),
        (lambda: flashplan.plan(np.full(7, np.nan), B, scene), "q_init: entry 1 is NaN"),
        (lambda: flashplan.plan(A, B, scene, planner="nope"), "unknown planner `nope`"),
        (lambda: flashplan.plan(A, B, scene, deadline=0), "deadline must be finite and > 0"),
        (lambda: flashplan.plan(A, B, "not a scene"), "expected a flashplan.Scene"),
        (lambda: checker.is_valid(np.zeros((3, 6))), "got [3, 6]"),
        (lambda: checker.is_valid(["a"] * 7), "expected an array of numbers"),
        (lambda: checker.is_valid(np.array([[np.inf] * 7] * 2)), "q[0]: entry 1 is inf"),
        (lambda: robot.rnea(A, B, np.zeros((2, 7))), "must have the same shape"),
        (lambda: flashplan.Robot(end_effector="gripper"), "gripper"),
        (lambda: flashplan.Robot(limits="fast"), "fast"),
        (lambda: flashplan.Scene(boxes=[([0, 0, 0], [-1, 1, 1])]), "boxes[0]: size must be finite and > 0"),
        (lambda: scene.add_rotated_box([0, 0, 0], [1, 1, 1], [0, 0, 0, 0]), "unit quaternion"),
        (lambda: scene.add_sphere([0, 0, np.nan], 0.1), "non-finite"),
        (lambda: flashplan.Scene(obstacles=[{"type": "cone", "center": [0, 0, 0]}]), "obstacles[0]"),
        (lambda: robot.ik(np.eye(3)), "shape (4, 4)"),
        (lambda: flashplan.catch_episode(timing="slow"), "slow"),
        (lambda: flashplan.Simulator(robot, A, dt=0), "step"),
    ]
    for call, message in cases:
        with pytest.raises(ValueError) as e:
            call()
        assert message in str(e.value), (message, str(e.value))
    with pytest.raises(FileNotFoundError, match="cannot read"):
        flashplan.load_queries(tmp / "missing.json")
    with pytest.raises(FileNotFoundError):
        flashplan.load_results(tmp / "missing.json")
    with pytest.raises(FileNotFoundError):
        flashplan.load_dataset(tmp / "missing")
    # A malformed query file: the message the CLI prints.
    bad = tmp / "bad.json"
    bad.write_text('{"name": "x", "seed": 0, "robot": "panda", "floor_z": 0.0, "queries": [{"id": 1, "boxes": [], "q_init": [0,0,0,0,0,0], "q_goal": [0,0,0,0,0,0,0]}]}')
    with pytest.raises(ValueError) as e:
        flashplan.load_queries(bad)
    cli_err = cli("validate", "--queries", bad, check=False).stderr
    assert str(e.value) in cli_err, (str(e.value), cli_err)
