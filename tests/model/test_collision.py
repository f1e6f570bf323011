"""Obstacles, geom pairs and their distance Jacobians (qpik.model.collision)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from robotkit import make_robot, random_q

from qpik.errors import ConfigError
from qpik.model.collision import RECOVERY_SPEED, DistanceRows, Obstacle, PairSet, robot_geoms

#: One obstacle of each shape, near both arms' workspaces (bases at the origin).
SCENE = (
    Obstacle("ball", "sphere", (0.08,), (0.45, 0.25, 0.55)),
    Obstacle("post", "capsule", (0.05, 0.3), (0.5, -0.3, 0.4), (0.92388, 0.38268, 0.0, 0.0)),
    Obstacle("block", "box", (0.1, 0.06, 0.08), (0.2, 0.5, 0.3)),
    Obstacle("drum", "cylinder", (0.07, 0.1), (-0.4, 0.2, 0.5)),
)


def scene_robot(name: str, obstacles=SCENE):
    return make_robot(name, obstacles=obstacles)


def robot_pairs(robot) -> PairSet:
    return PairSet(
        robot.model, robot.joint_ids, [o.name for o in robot.obstacles], [("robot", "obstacles")]
    )


def test_obstacles_are_keep_out_geoms_in_the_world(ur10):
    """Each obstacle is a world-body geom of its type, size, pose, with no contacts."""
    robot = scene_robot("ur10")
    m = robot.model
    for ob in SCENE:
        g = m.geom(ob.name)
        assert int(m.geom_bodyid[g.id]) == 0
        assert m.geom_contype[g.id] == 0 and m.geom_conaffinity[g.id] == 0
        np.testing.assert_allclose(m.geom_size[g.id][: len(ob.size)], ob.size)
        np.testing.assert_allclose(m.geom_pos[g.id], ob.position)
    assert robot.model.nv == ur10.model.nv  # no joint added


@pytest.mark.parametrize(
    ("obstacle", "message"),
    [
        (Obstacle("x", "cone", (0.1,), (0, 0, 0)), r"collision.obstacles\[0\].type"),
        (Obstacle("x", "box", (0.1, 0.1), (0, 0, 0)), r"size: a box takes 3"),
        (Obstacle("floor", "sphere", (0.1,), (0, 0, 0)), r"already has a geom 'floor'"),
    ],
)
def test_bad_obstacles_are_one_line_errors(obstacle, message):
    """A wrong type, size count or a taken name is a ConfigError naming the field."""
    with pytest.raises(ConfigError, match=message) as err:
        scene_robot("ur10", (obstacle,))
    assert "\n" not in str(err.value)


def test_robot_group_is_the_moving_geoms(robot):
    """'robot' holds the geoms below the chain's first joint, not the base or floor."""
    m = robot.model
    geoms = robot_geoms(m, robot.joint_ids)
    names = {m.geom(g).name for g in geoms}
    assert "floor" not in names and "base_geom" not in names
    first = int(m.jnt_bodyid[robot.joint_ids[0]])
    for g in geoms:
        b = int(m.geom_bodyid[g])
        while b not in (0, first):
            b = int(m.body_parentid[b])
        assert b == first


def test_self_pairs_drop_parent_and_child_links(ur10):
    """Robot-robot pairs skip a geom with itself and adjacent links; obstacle pairs keep
    the first link (it sits on the world's weld)."""
    robot = scene_robot("ur10")
    m = robot.model
    self_pairs = PairSet(m, robot.joint_ids, [], [("robot", "robot")])
    for g1, g2 in self_pairs.pairs:
        b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
        assert b1 != b2 and int(m.body_parentid[b1]) != b2 and int(m.body_parentid[b2]) != b1
    names = {robot_pairs(robot).name(i) for i in range(len(robot_pairs(robot)))}
    assert "ball/shoulder_geom" in names


def test_unknown_geom_in_pairs_names_the_field(ur10):
    """A geom name the model lacks is a one-line error naming the pair."""
    robot = scene_robot("ur10")
    with pytest.raises(ConfigError, match=r"collision.pairs\[0\]\[1\]: .*no geom 'nope'"):
        PairSet(robot.model, robot.joint_ids, [], [("robot", "nope")])


@pytest.mark.parametrize("name", ["ur10", "sawyer"])
def test_distance_jacobian_matches_finite_differences(name, rng):
    """j_d q_dot is d's rate: each row against central differences of MuJoCo's
    distances (step 1e-6 rad), for every pair in range, sphere, capsule and box."""
    robot = scene_robot(name, SCENE[:3])
    rows = DistanceRows(robot, robot_pairs(robot), 0.0, 2.0)
    checked = 0
    for _ in range(8):
        q = random_q(robot, rng)
        robot.update(q)
        count = rows.update(1e-3)
        jac, index = rows.jac[:count].copy(), rows.index[:count].copy()
        dist = rows.distance[:count].copy()
        fd = np.zeros_like(jac)
        eps = 1e-6
        for j in range(robot.n):
            dq = np.zeros(robot.n)
            dq[j] = eps
            robot.update(q + dq)
            plus = rows.distances()[index]
            robot.update(q - dq)
            minus = rows.distances()[index]
            fd[:, j] = (plus - minus) / (2 * eps)
        keep = dist > 1e-3  # away from touching, where d is not differentiable
        np.testing.assert_allclose(jac[keep], fd[keep], atol=2e-5)
        checked += int(keep.sum())
    assert checked > 20


def test_damper_rows_are_the_velocity_damper(ur10, rng):
    """G = -j_d and h = gain (d - d_min) / dt (at least -RECOVERY_SPEED) for every pair in
    range; pairs out of range give no row."""
    robot = scene_robot("ur10")
    pairs = robot_pairs(robot)
    rows = DistanceRows(robot, pairs, 0.02, 0.3, gain=0.5)
    seen = 0
    for _ in range(10):
        robot.update(random_q(robot, rng))
        count = rows.update(2e-3)
        every = rows.distances()
        in_range = set(np.flatnonzero(every < 0.3))
        assert set(rows.index[:count]) == in_range
        for r in range(count):
            d = rows.distance[r]
            assert d == pytest.approx(every[rows.index[r]], abs=1e-12)
            np.testing.assert_array_equal(rows.G[r], -rows.jac[r])
            assert rows.h[r] == pytest.approx(max(0.5 * (d - 0.02) / 2e-3, -RECOVERY_SPEED))
        seen += count
    assert seen > 0


def test_nearest_is_the_smallest_distance(ur10, rng):
    """nearest() is the argmin of every pair's distance, with its points."""
    robot = scene_robot("ur10")
    rows = DistanceRows(robot, robot_pairs(robot), 0.0, 0.1)
    robot.update(random_q(robot, rng))
    every = rows.distances()
    best = rows.nearest()
    assert best.pair == int(np.argmin(every)) and best.distance == pytest.approx(every.min())
    ft = np.zeros(6)
    g1, g2 = rows.pairs.pairs[best.pair]
    mujoco.mj_geomDistance(robot.model, robot.data, g1, g2, 1e3, ft)
    np.testing.assert_allclose(best.fromto, ft)


def test_distance_order_is_checked(ur10):
    """detection_distance must exceed minimum_distance; the gain lies in (0, 1]."""
    robot = scene_robot("ur10")
    with pytest.raises(ConfigError, match="detection_distance"):
        DistanceRows(robot, robot_pairs(robot), 0.1, 0.1)
    with pytest.raises(ConfigError, match="collision.gain"):
        DistanceRows(robot, robot_pairs(robot), 0.01, 0.1, gain=1.5)
