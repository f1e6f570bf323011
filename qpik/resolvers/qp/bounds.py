"""The QP's hard joint bounds: which limits, and the per-step box they make.

Per joint, intersected: position limits over the step,
``(q_min + margin - q) / dt <= x <= (q_max - margin - q) / dt``; the model's velocity
limits ``|x| <= v_max``, which always win (each end of the box is clipped into
``[-v_max, v_max]``, so the box is never empty and never leaves the velocity limits);
optional acceleration limits ``|x - x_prev| <= a_max dt`` against the previous command,
which also cap the speed toward a position limit to what braking at ``a_max`` can stop in
time. Where acceleration bounds conflict with the position or velocity bounds, those win.
"""

from __future__ import annotations

import math

import numpy as np

from qpik._jit import warm_up
from qpik.config.control import LimitsConfig
from qpik.errors import ConfigError
from qpik.model.robot import Robot
from qpik.resolvers.qp._kernels import acceleration_box, velocity_box

__all__ = ["JointBox", "QPLimits"]


#: Which joint limits are hard QP bounds: the ``resolver.limits`` block's own class (one
#: definition for the task file and the Python API).
QPLimits = LimitsConfig


class JointBox:
    """The box ``lb <= q_dot <= ub`` [rad/s], recomputed each step by :meth:`update`.

    One buffer :attr:`data` of shape ``(2, n + rows)`` holds it: row 0 lower, row 1
    upper; columns ``:n`` the joints' bounds (:attr:`lb`, :attr:`ub`), columns ``n:`` the
    right-hand side of up to ``rows`` equality rows (:attr:`rhs`, written by the
    resolver), so that a solver that reads ``[lower; upper]`` of its bounds and equality
    rows (DAQP) reads this buffer in place.

    Args:
        robot: The robot (limits). limits: Which bounds, see :class:`QPLimits`.
        dt: Control step [s]. rows: Equality rows to leave room for.

    Raises:
        ConfigError: A margin that is negative or leaves no room in a joint's range.
    """

    def __init__(self, robot: Robot, limits: QPLimits, dt: float, rows: int) -> None:
        n = robot.n
        margin = limits.margin
        if margin < 0 or not math.isfinite(margin):
            raise ConfigError(f"resolver.limits.margin: must be >= 0 [rad], got {margin}")
        if limits.position:
            q_lo, q_hi = robot.q_min + margin, robot.q_max - margin
            for name, lo, hi, a, b in zip(
                robot.joint_names, q_lo, q_hi, robot.q_min, robot.q_max, strict=True
            ):
                if lo >= hi:
                    raise ConfigError(
                        f"resolver.limits.margin: {margin:g} rad leaves no room in the range "
                        f"of joint {name} [{a:.4g}, {b:.4g}] rad (at most {(b - a) / 2:.4g})"
                    )
        else:
            q_lo, q_hi = np.full(n, -np.inf), np.full(n, np.inf)
        v_max = robot.v_max * limits.velocity_scale if limits.velocity else np.full(n, np.inf)
        self.n, self.dt = n, float(dt)
        self.q_lo, self.q_hi, self.v_max = q_lo, q_hi, v_max  # [rad], [rad], [rad/s]
        self.a_step: np.ndarray | None = None  # a_max dt [rad/s]
        if limits.acceleration is not None:
            a = np.broadcast_to(np.asarray(limits.acceleration, dtype=float), (n,))
            self.a_step = np.ascontiguousarray(a * self.dt)
        self.data = np.zeros((2, n + rows))
        self.lb, self.ub = self.data[0, :n], self.data[1, :n]
        self.rhs = self.data[:, n:]
        # The box in joint displacement over the step [rad], before the scaling by 1/dt;
        # both ends inside the velocity limits: they win over the position limits.
        self._q_lohi = np.vstack([q_lo, q_hi])
        self._floor = np.vstack([-v_max, -v_max]) * self.dt
        self._ceil = np.vstack([v_max, v_max]) * self.dt
        self._box = self.data[:, :n]
        self._inv_dt = 1.0 / self.dt
        #: What :func:`~qpik.resolvers.qp._kernels.velocity_box` takes after ``q``:
        #: ``[q_lo; q_hi]`` [rad], the floor and ceiling ``-+v_max dt`` [rad], ``1/dt``, and
        #: the box it writes (rows ``[lb; ub]``); for a compiled caller of the same box.
        self.kernel_args = (self._q_lohi, self._floor, self._ceil, self._inv_dt, self._box)
        self._recovering = np.zeros(1, dtype=np.int64)  # (recovering's one cell)
        q = robot.q_home()
        warm_up(velocity_box, q, self._q_lohi, self._floor, self._ceil, 1.0, self._box)
        if self.a_step is not None:
            warm_up(
                acceleration_box,
                q,
                q_lo,
                q_hi,
                self.a_step,
                self.dt,
                q,
                self.lb.copy(),
                self.ub.copy(),
            )

    @property
    def recovering(self) -> bool:
        """Whether the last update let a position bound give way to the velocity limits
        (a joint too far outside its range to get back in one step at v_max)."""
        return bool(self._recovering[0])

    @recovering.setter
    def recovering(self, value: bool) -> None:
        self._recovering[0] = value

    def share_recovering(self, cell: np.ndarray) -> None:
        """Keep :attr:`recovering` in ``cell`` (one int64), where a compiled caller of the
        same box writes it each step (the stack's one-call step), so that nothing is
        copied after the call."""
        cell[0] = self._recovering[0]
        self._recovering = cell

    def update(self, q: np.ndarray, prev: np.ndarray | None) -> None:
        """The box at joint position ``q`` [rad], after command ``prev`` [rad/s] (None: no
        previous command, no acceleration bound)."""
        # Both rows at once, in one compiled call: [lb; ub] = clip([q_lo; q_hi] - q,
        # -v_max dt, v_max dt) / dt.
        self.recovering = velocity_box(
            q, self._q_lohi, self._floor, self._ceil, self._inv_dt, self._box
        )
        if self.a_step is not None and prev is not None:
            # Braking distance to the position limits, then |q_dot - prev| <= a_max dt
            # clipped into the box (qpik.resolvers.qp._kernels.acceleration_box).
            acceleration_box(q, self.q_lo, self.q_hi, self.a_step, self.dt, prev, self.lb, self.ub)
