"""Laws: error dynamics e' = -K e (Eq. 5, 22), Eq. 27 for the quaternion law, tracking of
the seed path, open loop against closed loop."""

from __future__ import annotations

import numpy as np
import pytest
from robotkit import make_robot, random_q

from qpik import (
    LAWS,
    Gains,
    Reference,
    follow,
    one_task,
)
from qpik.model.rotations import quat_angle, quat_conj, quat_mul

K = 4.0  # [1/s]
DT = 1e-3  # [s]


def _offset_start(robot, rng):
    """A well-conditioned start q0 and a target pose a little away from k(q0)."""
    while True:
        q0 = random_q(robot, rng)
        robot.update(q0)
        J = robot.jacobian()
        s = np.linalg.svd(J, compute_uv=False)
        if s[-1] > 0.05:
            break
    p0, quat0 = robot.fk(q0)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = 0.3  # [rad]
    dq = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])
    return q0, p0 + rng.normal(scale=0.03, size=3), quat_mul(dq, quat0)


def _controller(robot, law):
    """The law as a stack of one: Eq. 4 (J^-1) on the UR10, Eq. 7 (J^+) on the Sawyer."""
    return one_task(robot, law, 0.01, "inverse" if robot.n == 6 else "pinv")


@pytest.mark.parametrize("law", ["euler", "angle_axis", "quaternion"])
def test_position_error_decays_at_rate_k(robot, rng, law):
    """With a constant reference, e_p(t) = e_p(0) exp(-K t) (Eq. 5) within a few percent."""
    q0, p_d, quat_d = _offset_start(robot, rng)
    ref = Reference.constant(p_d, quat_d, 1001, DT)
    out = follow(_controller(robot, LAWS[law](robot, Gains.of(K, K))), ref, q0)
    e = out.law_error[:, :3]
    t = out.t
    for k in (250, 500, 1000):
        expected = e[0] * np.exp(-K * t[k])
        assert (
            np.linalg.norm(e[k] - expected) < 0.03 * np.linalg.norm(e[0]) * np.exp(-K * t[k]) + 1e-9
        )


@pytest.mark.parametrize("law", ["euler", "angle_axis"])
def test_orientation_error_decays_at_rate_k(robot, rng, law):
    """Euler-angle error (Eq. 5) and angle-axis error r sin(theta) (Eq. 22) both obey
    e_o' = -K_o e_o: e_o(t) = e_o(0) exp(-K t)."""
    q0, p_d, quat_d = _offset_start(robot, rng)
    ref = Reference.constant(p_d, quat_d, 1001, DT)
    out = follow(_controller(robot, LAWS[law](robot, Gains.of(K, K))), ref, q0)
    e = out.law_error[:, 3:]
    for k in (250, 500, 1000):
        expected = e[0] * np.exp(-K * out.t[k])
        assert np.linalg.norm(e[k] - expected) < 0.03 * np.linalg.norm(e[0]) * np.exp(-K * out.t[k])


def test_quaternion_orientation_error_follows_eq27(robot, rng):
    """Quaternion law with omega_d = 0: omega_e = K_o e_o (Eq. 27), so the error angle
    obeys theta' = -K sin(theta/2), i.e. tan(theta/4) = tan(theta0/4) exp(-K t / 2)."""
    q0, p_d, quat_d = _offset_start(robot, rng)
    ref = Reference.constant(p_d, quat_d, 1001, DT)
    out = follow(_controller(robot, LAWS["quaternion"](robot, Gains.of(K, K))), ref, q0)
    theta = quat_angle(out.quat, ref.quat)
    expected = 4 * np.arctan(np.tan(theta[0] / 4) * np.exp(-K * out.t / 2))
    np.testing.assert_allclose(theta[::100], expected[::100], rtol=0.03)


def test_per_axis_gains(ur10, rng):
    """K_p per axis: each position axis decays at its own rate."""
    q0, p_d, quat_d = _offset_start(ur10, rng)
    kp = np.array([2.0, 4.0, 8.0])
    ref = Reference.constant(p_d, quat_d, 501, DT)
    out = follow(
        one_task(ur10, LAWS["angle_axis"](ur10, Gains.of(kp, K)), 0.01, "inverse"),
        ref,
        q0,
    )
    e = out.law_error[:, :3]
    np.testing.assert_allclose(e[500], e[0] * np.exp(-kp * 0.5), atol=0.03 * np.abs(e[0]).max())


def test_open_loop_has_no_feedback(ur10, rng):
    """Open-loop resolved rate (Eq. 2) with a constant reference commands zero velocity:
    the initial error stays (closed loop would remove it)."""
    q0, p_d, quat_d = _offset_start(ur10, rng)
    ref = Reference.constant(p_d, quat_d, 200, DT)
    out = follow(
        one_task(ur10, LAWS["open_loop"](ur10, Gains.of(K, K)), 0.01, "inverse"),
        ref,
        q0,
    )
    assert np.abs(out.qd).max() == 0.0
    assert out.e_pos[-1] == pytest.approx(out.e_pos[0])


def _seed_task(robot_name, law, resolver="default"):
    from qpik import load_task

    task = {"ur10": "ur10_seed", "sawyer": "sawyer_seed"}[robot_name]
    overrides = {"law.name": law}
    if resolver != "default":
        overrides["resolver.name"] = resolver
        overrides["resolver.nullspace"] = None
    return load_task(task, overrides)


@pytest.mark.parametrize("law", ["euler", "angle_axis", "quaternion"])
@pytest.mark.parametrize(
    ("robot_name", "resolver"),
    [("ur10", "inverse"), ("ur10", "dls"), ("sawyer", "pinv"), ("sawyer", "dls")],
)
def test_every_law_tracks_the_seed_path(robot_name, resolver, law):
    """Each closed-loop law follows the seed's path at the seed's 20 Hz with bounded error
    (the Euler law through the gimbal-lock corners c2 and c4 as well), ending on the path."""
    out = _seed_task(robot_name, law, resolver).run()
    assert out.e_pos.max() < 0.025  # [m]
    assert out.e_ori.max() < np.radians(6)
    assert out.e_pos[-1] < 0.003
    assert np.isfinite(out.qd).all()


def test_open_loop_drifts_where_closed_loop_does_not():
    """On the UR10 seed path open-loop resolved rate drifts far off (Euler-step error
    near the singular stretch); the quaternion law stays within a centimetre."""
    open_loop = _seed_task("ur10", "open_loop").run()
    closed = _seed_task("ur10", "quaternion").run()
    assert open_loop.e_pos.max() > 10 * closed.e_pos.max()
    assert open_loop.e_pos[-1] > 0.05
    assert closed.e_pos[-1] < 0.003


def test_euler_law_reaches_the_gimbal_lock_corner(ur10):
    """The reference passes pitch = pi/2 at c2; the Euler law arrives there on target."""
    out = _seed_task("ur10", "euler").run()
    assert out.e_ori[40] < np.radians(1)
    assert out.e_pos[40] < 0.005


def test_angle_axis_law_refuses_errors_of_90_degrees(ur10):
    """Beyond 90 degrees of orientation error L (Eq. 18) is singular: a clear error."""
    from qpik import SingularConfiguration

    q0 = np.array([-0.73, -2.17, -2.21, 2.81, -1.57, -2.30])
    p, quat = ur10.fk(q0)
    flipped = quat_mul(np.array([0.0, 1.0, 0.0, 0.0]), quat)  # 180 degrees away
    ref = Reference.constant(p, flipped, 5, DT)
    ctrl = one_task(ur10, LAWS["angle_axis"](ur10, Gains.of(K, K)), 0.01, "inverse")
    with pytest.raises(SingularConfiguration, match="step 0.*L matrix"):
        follow(ctrl, ref, q0)


def test_dls_survives_an_exact_singularity_where_inverse_refuses(ur10):
    """At q = 0 the UR10 is singular (arm stretched, wrist aligned): J^-1 fails with a
    clear error, DLS gives a finite, bounded command."""
    from qpik import SingularConfiguration

    q0 = np.zeros(6)
    p, quat = ur10.fk(q0)
    ref = Reference.constant(p + [0.0, 0.0, 0.05], quat, 3, DT)
    with pytest.raises(SingularConfiguration, match="singular"):
        follow(
            one_task(ur10, LAWS["quaternion"](ur10, Gains.of(K, K)), 0.01, "inverse"),
            ref,
            q0,
        )
    out = follow(
        one_task(ur10, LAWS["quaternion"](ur10, Gains.of(K, K)), 0.01, "dls", damping=0.05),
        ref,
        q0,
    )
    assert np.isfinite(out.qd).all() and np.abs(out.qd).max() < 10


def test_nan_reference_never_becomes_a_command(sawyer, rng):
    """A NaN target raises NonFiniteCommand naming the step; no NaN is returned."""
    from qpik import NonFiniteCommand

    q0 = random_q(sawyer, rng)
    p, quat = sawyer.fk(q0)
    ref = Reference.constant(p, quat, 5, DT)
    ref.position[3] = np.nan
    ctrl = one_task(sawyer, LAWS["quaternion"](sawyer, Gains.of(K, K)), 0.01, "pinv")
    with pytest.raises(NonFiniteCommand, match="step 3"):
        follow(ctrl, ref, q0)


def test_laws_see_the_state_they_are_given(rng):
    """Controller.step updates the kinematics to the measured q before the law runs."""
    robot = make_robot("ur10")
    q_a, q_b = random_q(robot, rng), random_q(robot, rng)
    p, quat = robot.fk(q_a)
    ref = Reference.constant(p, quat, 1, DT)
    ctrl = one_task(robot, LAWS["quaternion"](robot, Gains.of(K, K)), 0.01, "dls")
    robot.update(q_b)
    qd = ctrl.step(q_a, ref.sample(0))
    np.testing.assert_allclose(qd, 0, atol=1e-12)


@pytest.mark.parametrize("flip", [False, True])
def test_quaternion_law_error_is_eq25_on_the_shorter_rotation(robot, rng, flip):
    """The law's e_o (one 4 x 4 product per step) equals Eq. 25's Delta eps computed by
    Hamilton products, with Delta eta >= 0 whichever sign the reference quaternion has."""
    law = LAWS["quaternion"](robot, Gains.of(K, K))
    for _ in range(20):
        q = random_q(robot, rng)
        robot.update(q)
        quat_d = rng.normal(size=4)
        quat_d /= np.linalg.norm(quat_d)
        ref = Reference.constant(rng.normal(size=3), -quat_d if flip else quat_d, 1, DT)
        e = law.problem(ref.sample(0)).error
        delta = quat_mul(quat_d, quat_conj(robot.quat()))
        expected = delta[1:] if delta[0] >= 0.0 else -delta[1:]
        np.testing.assert_allclose(e[3:], expected, atol=1e-14)
        np.testing.assert_allclose(e[:3], ref.position[0] - robot.position, atol=1e-14)
