"""The seed's closed forms as the one controller's stack of one, against their textbook
formulas: J^-1 (Eq. 4), J^+ (Eq. 7) and Eq. 6, DLS (Eq. 13-15)."""

from __future__ import annotations

import numpy as np
import pytest
from resolverkit import OneResolver, dls, eq6, pinv
from robotkit import make_robot, random_q

from qpik import LAWS, ConfigError, Gains, Manipulability, Problem, one_task


def _problem(robot, rng):
    q = random_q(robot, rng)
    robot.update(q)
    J = robot.jacobian().copy()
    return q, Problem(J, rng.normal(size=6), np.zeros(6))


def test_inverse_solves_the_square_system(ur10, rng):
    """J q_dot = v exactly."""
    for _ in range(20):
        q, pb = _problem(ur10, rng)
        qd = OneResolver(ur10, 0.01, "inverse").solve(pb, q)
        np.testing.assert_allclose(pb.J @ qd, pb.v, atol=1e-9)


def test_inverse_refuses_a_redundant_arm():
    """A 7-joint arm has no square Jacobian: a config error that names the way out."""
    sawyer = make_robot("sawyer")
    with pytest.raises(ConfigError, match="resolver.name.*pinv"):
        one_task(sawyer, LAWS["quaternion"](sawyer, Gains.of(1.0, 1.0)), 0.01, "inverse")


def test_pinv_is_the_moore_penrose_solution(robot, rng):
    """q_dot = J^+ v (Eq. 7), the minimum-norm least-squares solution."""
    for _ in range(20):
        q, pb = _problem(robot, rng)
        qd = OneResolver(robot, 0.01, "pinv").solve(pb, q)
        np.testing.assert_allclose(qd, np.linalg.lstsq(pb.J, pb.v, rcond=None)[0], atol=1e-9)


def test_nullspace_term_is_eq6_and_invisible_to_the_task(sawyer, rng):
    """Eq. 6: q_dot = J^+ v + (I - J^+ J) q0_dot; the added term moves the joints but
    J q_dot is unchanged."""
    obj = Manipulability(sawyer, gain=50.0)
    for _ in range(10):
        q, pb = _problem(sawyer, rng)
        plain = OneResolver(sawyer, 0.01, "pinv").solve(pb, q).copy()
        with_ns = OneResolver(sawyer, 0.01, "pinv", objective=obj).solve(pb, q).copy()
        np.testing.assert_allclose(with_ns, eq6(pb.J, pb.v, obj.velocity(q)), atol=1e-9)
        np.testing.assert_allclose(pb.J @ with_ns, pb.J @ plain, atol=1e-9)
        assert np.linalg.norm(with_ns - plain) > 1e-6


def test_dls_is_eq14(robot, rng):
    """q_dot = (J^T J + lambda^2 I)^-1 J^T v, literally as Eq. 14, for several lambda."""
    for lam in (1e-3, 0.05, 0.5):
        q, pb = _problem(robot, rng)
        qd = OneResolver(robot, 0.01, "dls", damping=lam).solve(pb, q)
        expected = dls(pb.J, pb.v, lam)
        np.testing.assert_allclose(qd, expected, rtol=1e-8, atol=1e-10)


def test_dls_tends_to_pinv_and_stays_bounded_at_a_singularity(ur10, rng):
    """lambda -> 0 gives J^+ v away from singularities; at q = 0 (singular) DLS is finite
    with |q_dot| <= |v| / (2 lambda)."""
    q, pb = _problem(ur10, rng)
    np.testing.assert_allclose(
        OneResolver(ur10, 0.01, "dls", damping=1e-7).solve(pb, q),
        pinv(pb.J, pb.v),
        rtol=1e-5,
    )
    ur10.update(np.zeros(6))
    J = ur10.jacobian().copy()
    assert np.linalg.matrix_rank(J, tol=1e-9) < 6
    v = rng.normal(size=6)
    qd = OneResolver(ur10, 0.01, "dls", damping=0.05).solve(Problem(J, v, np.zeros(6)), np.zeros(6))
    assert np.linalg.norm(qd) <= np.linalg.norm(v) / (2 * 0.05) + 1e-9


@pytest.mark.parametrize("damping", [0.0, -1.0, float("nan")])
def test_dls_rejects_bad_damping(damping):
    """lambda must be positive and finite."""
    ur10 = make_robot("ur10")
    with pytest.raises(ConfigError, match="resolver.damping"):
        one_task(ur10, LAWS["quaternion"](ur10, Gains.of(1.0, 1.0)), 0.01, "dls", damping=damping)


def test_pinv_takes_the_svd_path_at_a_singularity(ur10):
    """At q = 0 (UR10 singular) the Cholesky path is refused and the SVD pseudoinverse
    gives the minimum-norm least-squares velocity, finite."""
    ur10.update(np.zeros(6))
    J = ur10.jacobian().copy()
    v = np.array([0.1, 0.0, 0.05, 0.0, 0.2, 0.0])
    qd = OneResolver(ur10, 0.01, "pinv").solve(Problem(J, v, np.zeros(6)), np.zeros(6))
    np.testing.assert_allclose(qd, np.linalg.pinv(J, rcond=1e-10) @ v, atol=1e-9)
