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
