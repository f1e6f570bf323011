"""A jerk-limited output stage: every joint velocity command inside the arm's velocity,
acceleration and jerk limits against the commands before it.

A real arm's controller checks more than velocity: a Franka stops with a reflex when the
commanded acceleration or jerk leaves its limits (``joint_motion_generator_*_discontinuity``
errors). libfranka's own rate limiter is off in qpik's loop (it runs the robot through
``ActiveControl``), so this stage does that work, after the controller and before the
command is written, with a small margin under the limits.
"""

from __future__ import annotations

import numpy as np

from qpik._jit import warm_up
from qpik.run._kernels import rate_limit

__all__ = ["RateLimiter"]


class RateLimiter:
    """Limits velocity commands of ``n`` joints, one control period ``dt`` [s] apart.

    Args:
        v_max: [rad/s] velocity limits. a_max: [rad/s^2] acceleration limits.
        j_max: [rad/s^3] jerk limits. dt: [s] control period. margin: the fraction of
        each limit used (0.98: 2 % under it, against rounding on the robot's side).

    Raises:
        ValueError: A limit is not positive and finite, or ``j_max dt > a_max`` (the
            velocity limit could not be kept).
    """

    def __init__(
        self,
        v_max: np.ndarray,
        a_max: np.ndarray,
        j_max: np.ndarray,
        dt: float,
        margin: float = 0.98,
    ) -> None:
        limits = [np.asarray(x, dtype=float) * margin for x in (v_max, a_max, j_max)]
        for name, x in zip(("velocity", "acceleration", "jerk"), limits, strict=True):
            if not np.all(np.isfinite(x)) or np.any(x <= 0.0):
                raise ValueError(f"the rate limiter needs finite positive {name} limits")
        self.v_max, self.a_max, self.j_max = limits  # [rad/s], [rad/s^2], [rad/s^3]
        self.dt = float(dt)  # [s]
        if np.any(self.j_max * self.dt > self.a_max):
            raise ValueError("jerk limit x dt exceeds the acceleration limit")
        n = len(self.v_max)
        self.margin = float(margin)
        self.v = np.zeros(n)  # [rad/s] the last command
        self.a = np.zeros(n)  # [rad/s^2] its acceleration
        self.out = np.zeros(n)
        self._lo, self._hi = -self.v_max, self.v_max.copy()  # [rad/s] this step's bounds
        warm_up(rate_limit, self.out.copy(), self.v.copy(), self.a.copy(), self._lo, self._hi,
                self.a_max, self.j_max, self.dt, self.out.copy())  # fmt: skip

    def reset(self, v: np.ndarray | None = None) -> None:
        """Start from rest (or from velocity ``v`` [rad/s], at zero acceleration)."""
        self.v[:] = 0.0 if v is None else v
        self.a[:] = 0.0

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """The command to send for the wanted ``u`` [rad/s] within ``-+v_max`` (a buffer,
        overwritten next call)."""
        rate_limit(u, self.v, self.a, self._lo, self._hi, self.a_max, self.j_max, self.dt,
                   self.out)  # fmt: skip
        return self.out

    def bounded(self, u: np.ndarray, v_lo: np.ndarray, v_hi: np.ndarray) -> np.ndarray:
        """As a call, within this step's velocity bounds ``v_lo``, ``v_hi`` [rad/s]
        (narrower than ``-+v_max``, the margin already applied: a position-dependent
        limit from :func:`~qpik.run._kernels.braking_bounds`)."""
        rate_limit(u, self.v, self.a, v_lo, v_hi, self.a_max, self.j_max, self.dt, self.out)
        return self.out

    def at_rest(self, tol: float = 1e-9) -> bool:
        """Whether the last command and its acceleration are zero (within ``tol``)."""
        return bool(np.all(np.abs(self.v) <= tol) and np.all(np.abs(self.a) <= tol * 1e3))
