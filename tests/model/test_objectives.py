"""Nullspace objectives (Eq. 9-11, joint centering): values, gradients, directions, and
their effect on a run."""

from __future__ import annotations

import numpy as np
import pytest
from robotkit import random_q

from qpik import ConditionNumber, ConfigError, JointCentering, Manipulability, load_task
from qpik.model.robot import condition_number, manipulability


def test_manipulability_is_yoshikawa(sawyer, rng):
    """w = sqrt(det(J J^T)) (Eq. 9 as corrected) and cond = sigma_max / sigma_min."""
    q = random_q(sawyer, rng)
    J = sawyer.jacobian_at(q)
    assert Manipulability(sawyer).value(q) == pytest.approx(
        np.sqrt(np.linalg.det(J @ J.T)), rel=1e-10
    )
    s = np.linalg.svd(J, compute_uv=False)
    assert ConditionNumber(sawyer).value(q) == pytest.approx(s[0] / s[-1], rel=1e-10)
    assert manipulability(J[None])[0] == pytest.approx(np.prod(s))
    assert condition_number(J[None])[0] == pytest.approx(s[0] / s[-1])


@pytest.mark.parametrize("cls", [Manipulability, ConditionNumber, JointCentering])
def test_gradient_predicts_the_change_of_the_objective(sawyer, rng, cls):
    """f(q + h d) - f(q) = h grad f . d + O(h^2) along random directions."""
    obj = cls(sawyer)
    for _ in range(5):
        q = random_q(sawyer, rng)
        g = obj.gradient(q).copy()
        d = rng.normal(size=7)
        h = 1e-5
        assert (obj.value(q + h * d) - obj.value(q - h * d)) / (2 * h) == pytest.approx(
            g @ d, rel=1e-4, abs=1e-9
        )


def test_velocities_ascend_manipulability_and_descend_the_others(sawyer, rng):
    """q0_dot = +eta grad w (Eq. 10), -eta grad cond (Eq. 11), -eta grad D."""
    q = random_q(sawyer, rng)
    for obj, sign in (
        (Manipulability(sawyer, 2.0), 1),
        (ConditionNumber(sawyer, 2.0), -1),
        (JointCentering(sawyer, 2.0), -1),
    ):
        f0 = obj.value(q)
        f1 = obj.value(q + 1e-4 * obj.velocity(q))
        assert sign * (f1 - f0) > 0


def test_joint_centering_is_zero_at_the_centres(sawyer):
    """D(q) = 0 at the joint-range centres and its gradient vanishes there."""
    centre = 0.5 * (sawyer.q_min + sawyer.q_max)
    obj = JointCentering(sawyer)
    assert obj.value(centre) == 0
    np.testing.assert_allclose(obj.gradient(centre), 0)


def test_nonpositive_gain_is_refused(sawyer):
    """eta must be positive."""
    with pytest.raises(ConfigError, match="resolver.nullspace.gain"):
        Manipulability(sawyer, gain=0.0)


def test_manipulability_objective_raises_minimum_manipulability_on_the_seed_path():
    """Sawyer seed task: the Eq. 10 nullspace term raises the path's minimum
    manipulability, while the task error stays the same and the joints move differently."""
    with_ns = load_task("sawyer_seed").run()
    without = load_task("sawyer_seed", {"resolver.nullspace": None}).run()
    assert with_ns.manipulability.min() > 1.3 * without.manipulability.min()
    assert np.abs(with_ns.q - without.q).max() > 0.3  # [rad]
    assert abs(with_ns.e_pos.max() - without.e_pos.max()) < 0.2 * without.e_pos.max()


@pytest.mark.parametrize("cls", [Manipulability, ConditionNumber])
def test_gradient_from_the_control_steps_jacobian_is_the_same(robot, rng, cls):
    """Given the robot's own J at q (as the resolvers pass the problem's), the gradient
    equals the one computed from the kinematics at q on scratch data."""
    obj = cls(robot)
    for _ in range(5):
        q = random_q(robot, rng)
        robot.update(q)
        from_step = obj.gradient(q, robot.jacobian()).copy()
        np.testing.assert_allclose(from_step, obj.gradient(q), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("cls", [Manipulability, ConditionNumber])
def test_analytic_gradient_equals_finite_differences(robot, rng, cls):
    """The analytic gradients (from dJ/dq) equal central differences of the value."""
    obj = cls(robot)
    for _ in range(5):
        q = random_q(robot, rng)
        analytic = obj.gradient(q).copy()
        fd = obj.finite_difference_gradient(q).copy()
        np.testing.assert_allclose(analytic, fd, rtol=1e-5, atol=1e-7 * max(1.0, np.abs(fd).max()))


def test_manipulability_gradient_near_and_at_a_singularity(sawyer, ur10):
    """Below w = 1e-3 the gradient comes from the SVD form: it equals central differences
    near a singularity, points out of a simple one (the UR10's wrist aligned) and stays
    finite at a double one (the Sawyer's home pose, cond(J) about 1e17; second order
    there, so about zero)."""
    obj = Manipulability(ur10)
    q = np.array([0.3, -1.2, 1.5, -0.4, 1.3, 0.2])
    q[4] = 1e-4  # wrist 5 near zero: w ~ 1e-5
    w = obj.value(q)
    assert 0 < w < 1e-3
    analytic = obj.gradient(q).copy()
    fd = obj.finite_difference_gradient(q).copy()
    np.testing.assert_allclose(analytic, fd, rtol=1e-4, atol=1e-8)
    q[4] = 0.0
    g = obj.gradient(q).copy()
    assert np.isfinite(g).all() and np.linalg.norm(g) > 1e-3
    assert obj.value(q + 1e-4 * g / np.linalg.norm(g)) > obj.value(q)  # leaves it
    assert np.isfinite(Manipulability(sawyer).gradient(sawyer.q_home())).all()
