"""The jerk-limited output stage (qpik.run.rate_limit): no command leaves the velocity,
acceleration or jerk limits, whatever is asked; a command inside them passes unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from qpik.run.rate_limit import RateLimiter

V = np.array([2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26])  # [rad/s] (the FR3's)
A = np.full(7, 10.0)  # [rad/s^2]
J = np.full(7, 5000.0)  # [rad/s^3]
DT = 0.001  # [s]
EPS = 1e-9  # rounding, in each limit's own unit


def _run(limiter: RateLimiter, asks: np.ndarray) -> np.ndarray:
    """The commands sent for each row of ``asks``, after a command of zero at rest."""
    return np.array([limiter(u).copy() for u in asks])


def _check_inside(sent: np.ndarray, limiter: RateLimiter) -> None:
    v = np.vstack([np.zeros(sent.shape[1]), sent])
    a = np.diff(v, axis=0) / DT
    j = np.diff(np.vstack([np.zeros(sent.shape[1]), a]), axis=0) / DT
    assert np.all(np.abs(v) <= limiter.v_max + EPS)
    assert np.all(np.abs(a) <= limiter.a_max + 1e-6)
    assert np.all(np.abs(j) <= limiter.j_max + 1e-3)


@pytest.mark.parametrize("seed", range(4))
def test_random_asks_stay_inside_every_limit(seed):
    """Random steps, spikes and reversals up to 3x the velocity limit: every sent command,
    its finite-difference acceleration and jerk are inside the limits (with the margin)."""
    rng = np.random.default_rng(seed)
    asks = np.repeat(rng.uniform(-3, 3, (60, 7)) * V, 50, axis=0)  # a new step every 50 ms
    asks[rng.integers(0, len(asks), 40)] *= -1  # one-step reversals
    limiter = RateLimiter(V, A, J, DT)
    _check_inside(_run(limiter, asks), limiter)


def test_smooth_command_passes_unchanged():
    """A command whose velocity, acceleration and jerk are well inside the limits (a slow
    sine started at rest) is sent exactly as asked."""
    t = np.arange(3000) * DT
    asks = np.outer(0.3 * np.sin(np.pi * t / 3.0) ** 2, np.ones(7))
    limiter = RateLimiter(V, A, J, DT)
    np.testing.assert_allclose(_run(limiter, asks), asks, rtol=0, atol=1e-12)


def test_stop_comes_to_rest():
    """Asked for zero after full speed, the command brakes within the limits and comes to
    rest (zero velocity and acceleration) within the time the limits allow."""
    limiter = RateLimiter(V, A, J, DT)
    sent = _run(limiter, np.vstack([np.tile(V * 2, (800, 1)), np.zeros((800, 7))]))
    _check_inside(sent, limiter)
    assert np.all(np.abs(sent[799]) > 0.9 * limiter.v_max)  # it did reach speed
    assert limiter.at_rest()


def test_limits_checked():
    """A limiter that could not keep the velocity limit (jerk x dt above the acceleration
    limit), or with a missing limit, is refused."""
    with pytest.raises(ValueError, match="jerk"):
        RateLimiter(V, A, J * 10, DT)
    with pytest.raises(ValueError, match="acceleration"):
        RateLimiter(V, np.full(7, np.inf), J, DT)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_position_dependent_bounds_brake_before_the_end_of_the_range(sign):
    """qpik's bounds from the FR3's position-dependent velocity limits (robots/fr3.xml)
    fed to the limiter each step at the joints reached, an arm integrating the commands
    and asked for 3x the velocity limit toward the upper, then the lower, ends: every command stays inside
    the robot's own bound (libfranka's curve) at the joints it is sent at, no joint passes
    the end of the range, the acceleration stays inside its limit, and the arm comes to
    rest near the end."""
    from robotkit import make_robot

    from qpik.run.franka import FrankaPlant, velocity_bounds

    robot = make_robot("fr3")
    plant = FrankaPlant(robot, "127.0.0.1", DT, "ignore")  # not connected: its limit()
    limiter = plant.limiter
    q = (robot.q_min + robot.q_max) / 2
    r_lo, r_hi = np.zeros(7), np.zeros(7)
    sent, bound, qs = [], [], []
    for _ in range(4000):
        velocity_bounds(robot, q, r_lo, r_hi, own=False)  # what the robot checks
        cmd = plant.limit(sign * 3.0 * robot.v_max, q).copy()
        sent.append(cmd)
        bound.append(r_hi.copy() if sign > 0 else -r_lo)
        q = q + cmd * DT
        qs.append(q.copy())
    sent, bound, qs = np.array(sent), np.array(bound), np.array(qs)
    end = robot.braking[:, 3] if sign > 0 else robot.braking[:, 2]
    assert np.all(sign * (qs - end) <= 1e-6)  # [rad] never past the range's end
    assert np.all(sign * sent <= bound + 1e-9)
    a = np.diff(np.vstack([np.zeros(7), sent]), axis=0) / DT
    assert np.all(np.abs(a) <= limiter.a_max + 1e-6)
    assert np.all(sign * (qs[-1] - end) > -0.1)  # it did go there, and stopped
    assert np.all(np.abs(sent[-1]) < 1e-3)
    assert all(0.0 < p <= 1.0 for p in plant.peak.values())  # the plant's own account
