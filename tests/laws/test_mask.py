"""Masked tasks: any law keeps a subset of its six task rows, for every resolver."""

from __future__ import annotations

import numpy as np
import pytest
from resolverkit import pinv
from robotkit import make_robot, random_q

from qpik import LAWS, ConfigError, Gains, load_task, one_task
from qpik.reference import Sample

POSITION = [1, 1, 1, 0, 0, 0]


@pytest.mark.parametrize("law", sorted(LAWS))
def test_masked_problem_is_the_full_problems_rows(law, rng):
    """J and v of a masked law are the full law's chosen rows; the error stays whole."""
    robot = make_robot("sawyer")
    full = LAWS[law](robot, Gains.of(5.0, 5.0))
    masked = LAWS[law](robot, Gains.of(5.0, 5.0), mask=[1, 0, 1, 0, 1, 1])
    rows = [0, 2, 4, 5]
    for _ in range(5):
        q = random_q(robot, rng)
        p, quat = robot.fk(random_q(robot, rng))
        sample = Sample.from_pose(p, quat, rng.normal(size=6) * 0.1)
        robot.update(q)
        a = full.problem(sample)
        J, v, e = a.J.copy(), a.v.copy(), a.error.copy()
        robot.update(q)
        b = masked.problem(sample)
        np.testing.assert_array_equal(b.J, J[rows])
        np.testing.assert_array_equal(b.v, v[rows])
        np.testing.assert_array_equal(b.error, e)
        assert masked.m == 4


@pytest.mark.parametrize("robot_name", ["ur10", "sawyer"])
def test_masked_qp_equals_its_closed_form(robot_name, rng):
    """Position only (3 rows): the QP twin equals J^+ v of the 3 x n task where no bound
    is active."""
    robot = make_robot(robot_name)
    law = LAWS["quaternion"](robot, Gains.of(5.0, 5.0), mask=POSITION)
    qp = one_task(robot, law, 0.01, "qp")
    checked = 0
    for _ in range(20):
        q = random_q(robot, rng)
        p, quat = robot.fk(q)
        qp.reset()
        x = qp.step(q, Sample.from_pose(p + rng.normal(size=3) * 0.02, quat)).copy()
        pb = qp.last_problem
        assert pb.J.shape == (3, robot.n)
        cf = pinv(pb.J, pb.v)  # Eq. 7 of the 3 x n task
        lb, ub = qp.resolver.last_bounds
        if np.any(cf < lb + 1e-6) or np.any(cf > ub - 1e-6):
            continue
        np.testing.assert_allclose(x, cf, rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(pb.J @ x, pb.v, atol=1e-10)
        checked += 1
    assert checked >= 10


@pytest.mark.slow  # a whole Sawyer run
def test_sawyer_position_task_uses_its_redundancy():
    """The Sawyer's seed path as a position-only task with the manipulability objective:
    the position tracks as well, the orientation is left free, and the freed joints raise
    the path's minimum manipulability over the full task's."""
    full = load_task("sawyer_seed_qp").run()
    pos = load_task("sawyer_seed_qp", {"law.mask": POSITION}).run()
    assert pos.e_pos.max() < 1.5 * full.e_pos.max()
    assert pos.manipulability.min() > full.manipulability.min()
    assert pos.e_ori.max() > 5 * full.e_ori.max()  # orientation no longer a task


def test_bad_masks_and_inverse_with_a_masked_task_are_refused():
    """A mask of the wrong length or with no row is a config error; J^-1 needs a square
    task."""
    for mask, message in (([1, 1, 1], "law.mask"), ([0] * 6, "law: mask keeps no task row")):
        with pytest.raises(ConfigError, match=message):
            load_task("ur10_seed", {"law.mask": mask})
    with pytest.raises(ConfigError, match="square|as many task rows as free joints"):
        load_task("ur10_seed", {"law.mask": POSITION})


def test_nullspace_objectives_read_the_whole_jacobian_under_a_mask(rng):
    """Given a masked task's 3-row Jacobian, an objective's velocity is the one of the
    whole geometric Jacobian (it computes it), and a masked run is deterministic."""
    from qpik import ConditionNumber, Manipulability

    robot = make_robot("sawyer")
    for cls in (Manipulability, ConditionNumber):
        obj = cls(robot, 1.0)
        q = random_q(robot, rng)
        J = robot.jacobian_at(q).copy()
        whole = obj.velocity(q, J).copy()
        np.testing.assert_allclose(obj.velocity(q, J[:3]), whole, rtol=1e-12, atol=1e-14)
    runs = [load_task("sawyer_seed_qp", {"law.mask": POSITION}).run() for _ in range(2)]
    np.testing.assert_array_equal(runs[0].q, runs[1].q)
