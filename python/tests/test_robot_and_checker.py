"""The robot and the checker from Python against the CLI on the same inputs; batch vs single."""
import json

import numpy as np
import pytest

import flashplan
from conftest import json_lines

RNG = np.random.default_rng(7)


@pytest.fixture(scope="module")
def robot():
    return flashplan.Robot(end_effector="catcher", limits="paper")


def random_states(robot, n):
    q = RNG.uniform(robot.lower, robot.upper, size=(n, 7))
    return q, RNG.normal(0, 1, (n, 7)), RNG.normal(0, 2, (n, 7)), RNG.normal(0, 5, (n, 7))


def test_dynamics_and_kinematics_match_robot_eval(robot, cli, tmp):
    q, qd, qdd, tau = random_states(robot, 5)
    states = [{"q": a.tolist(), "qd": b.tolist(), "qdd": c.tolist(), "tau": d.tolist()} for a, b, c, d in zip(q, qd, qdd, tau)]
    path = tmp / "states.json"
    path.write_text(json.dumps(states))
    ref = json.loads(cli("robot", "eval", "--states", path).stdout)
    for k, r in enumerate(ref):
        np.testing.assert_allclose(robot.rnea(q[k], qd[k], qdd[k]), r["tau_rnea"], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(robot.gravity(q[k]), r["gravity"], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(robot.crba(q[k]), r["mass_matrix"], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(robot.aba(q[k], qd[k], tau[k]), r["qdd_aba"], rtol=1e-9, atol=1e-9)
        pose = robot.fk(q[k])
        np.testing.assert_allclose(pose[:3, 3], r["ee_position"], atol=1e-12)
        np.testing.assert_allclose(pose[:3, :3], r["ee_rotation"], atol=1e-12)
        np.testing.assert_allclose(robot.jacobian(q[k]), r["ee_jacobian"], atol=1e-12)
        # panda_link1 .. panda_link7 are the frames after each joint.
        np.testing.assert_allclose(robot.frames(q[k])[1:, :3, 3], r["link_origins"][:7], atol=1e-12)


def test_batches_equal_single_calls(robot):
    q, qd, qdd, tau = random_states(robot, 6)
    np.testing.assert_array_equal(robot.rnea(q, qd, qdd), np.stack([robot.rnea(*s) for s in zip(q, qd, qdd)]))
    np.testing.assert_array_equal(robot.aba(q, qd, tau), np.stack([robot.aba(*s) for s in zip(q, qd, tau)]))
    np.testing.assert_array_equal(robot.fk(q), np.stack([robot.fk(x) for x in q]))
    np.testing.assert_array_equal(robot.jacobian(q), np.stack([robot.jacobian(x) for x in q]))
    np.testing.assert_array_equal(robot.crba(q), np.stack([robot.crba(x) for x in q]))
    assert robot.rnea(q, qd, qdd).shape == (6, 7) and robot.fk(q).shape == (6, 4, 4)
    # Lists and integer arrays convert; the results are the same.
    np.testing.assert_array_equal(robot.gravity(q[0].tolist()), robot.gravity(q[0]))
    # ABA inverts RNEA.
    np.testing.assert_allclose(robot.aba(q, qd, robot.rnea(q, qd, qdd)), qdd, atol=1e-8)


def test_jacobian_matches_finite_differences_of_fk(robot):
    q = robot.ready
    J = robot.jacobian(q)
    h = 1e-6
    for j in range(7):
        dq = np.zeros(7)
        dq[j] = h
        dp = (robot.fk(q + dq)[:3, 3] - robot.fk(q - dq)[:3, 3]) / (2 * h)
        np.testing.assert_allclose(J[:3, j], dp, atol=1e-7)


def test_ik_matches_the_cli_and_reaches_the_pose(robot, cli):
    pose = np.array([[1.0, 0, 0, 0.5], [0, -1.0, 0, 0.0], [0, 0, -1.0, 0.5], [0, 0, 0, 1]])
    q = robot.ik(pose)
    assert q.shape == (1, 7)
    np.testing.assert_allclose(robot.fk(q[0]), pose, atol=1e-6)
    ref = json.loads(cli("ik", "--pose", 0.5, 0, 0.5, np.pi, 0, 0, "--ignore-collisions").stdout)
    np.testing.assert_allclose(robot.fk(np.array(ref["q"])), pose, atol=1e-6)
    several = robot.ik(pose, solutions=3)
    assert several.shape[0] >= 2
    with pytest.raises(ValueError, match="unreachable"):
        robot.ik(np.array([[1.0, 0, 0, 3.0], [0, 1.0, 0, 0], [0, 0, 1.0, 0.5], [0, 0, 0, 1]]))


def test_validity_matches_validate_on_the_dev_queries(robot, cli, dev_queries):
    queries = flashplan.load_queries(dev_queries)[:60]
    ref = {r["id"]: r for r in json_lines(cli("validate", "--queries", dev_queries).stdout) if "id" in r}
    invalid = 0
    for q in queries:
        c = flashplan.Checker(robot, q.scene)
        both = c.is_valid(np.stack([q.q_init, q.q_goal]))
        assert both.dtype == np.bool_ and both.shape == (2,)
        assert [c.is_valid(q.q_init), c.is_valid(q.q_goal)] == list(both)
        assert bool(both[0]) == ref[q.id]["q_init_valid"] and bool(both[1]) == ref[q.id]["q_goal_valid"]
        assert c.is_motion_valid(q.q_init, q.q_goal) == ref[q.id]["straight_line_valid"]
        assert (c.contacts(q.q_goal) == []) == bool(both[1])
        invalid += not both[1]
    assert invalid > 0, "some dev goals collide"


def test_batch_checks_equal_single_checks(robot):
    scene = flashplan.Scene(boxes=[([0.5, 0.0, 0.4], [0.2, 0.6, 0.2])])
    scene.add_cylinder([0.3, 0.4, 0.3], 0.05, 0.4, [0.0, 0.0, 0.0, 1.0])
    scene.add_sphere([0.0, -0.5, 0.5], 0.1)
    c = flashplan.Checker(robot, scene)
    qs = RNG.uniform(robot.lower, robot.upper, size=(500, 7))
    batch = c.is_valid(qs)
    assert list(batch) == [c.is_valid(q) for q in qs]
    assert 0 < batch.sum() < 500
    motions = c.is_motion_valid(qs[:50], qs[50:100])
    assert list(motions) == [c.is_motion_valid(a, b) for a, b in zip(qs[:50], qs[50:100])]
    # Certified motions are valid ones.
    near = np.clip(qs[:50] + RNG.normal(0, 0.05, (50, 7)), robot.lower, robot.upper)
    certified = c.is_motion_certified(qs[:50], near)
    assert not np.any(certified & ~c.is_motion_valid(qs[:50], near)) and certified.sum() > 0
    # Contacts name what each colliding configuration touches.
    kinds = {d["kind"] for q in qs[~batch][:100] for d in c.contacts(q)}
    assert kinds & {"box", "obstacle", "floor", "self"}


def test_scenes_build_step_by_step_like_from_lists(robot):
    a = flashplan.Scene(
        boxes=[{"center": [0.5, 0, 0.4], "size": [0.1, 0.6, 0.1]}],
        obstacles=[{"type": "capsule", "center": [0.3, 0.3, 0.3], "radius": 0.05, "length": 0.2}],
        floor_z=None,
    )
    b = flashplan.Scene(floor_z=None)
    b.add_box([0.5, 0, 0.4], [0.1, 0.6, 0.1])
    b.add_capsule([0.3, 0.3, 0.3], 0.05, 0.2)
    assert a.boxes == b.boxes and a.obstacles == b.obstacles and a.floor_z is None and len(a) == 2
    qs = RNG.uniform(robot.lower, robot.upper, size=(200, 7))
    assert list(flashplan.Checker(robot, a).is_valid(qs)) == list(flashplan.Checker(robot, b).is_valid(qs))


def test_the_simulator_holds_under_gravity_compensation_and_falls_without(robot):
    q0 = robot.ready
    held = flashplan.Simulator(robot, q0)
    free = flashplan.Simulator(robot, q0)
    for _ in range(100):
        assert held.step(robot.gravity(held.q)) in ("ok", "joint_limit")
        free.step(np.zeros(7))
    assert abs(held.t - 100 * held.dt) < 1e-12
    assert np.abs(held.q - q0).max() < 1e-6
    assert np.abs(free.q - q0).max() > 1e-3
