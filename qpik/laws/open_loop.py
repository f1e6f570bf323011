"""Open-loop resolved-rate motion control (Eq. 1-2)."""

from __future__ import annotations

import mujoco
import numpy as np

from ..reference import Sample
from .base import Law, Problem

__all__ = ["OpenLoopLaw"]


class OpenLoopLaw(Law):
    """Resolved rate, Eq. 2: ``q_{k+1} = q_k + J(q_k)^-1 x_d'_k dt``.

    ``v = [p_d'; omega_d]``, no feedback: the gains are ignored. The error is still
    computed (quaternion representation, Eq. 25) so that the drift can be seen.
    """

    name = "open_loop"
    equations = "Eq. 1-2"
    summary = "open-loop resolved rate: J^-1 x_d' (no feedback)"

    def __init__(self, robot, gains) -> None:
        super().__init__(robot, gains)
        self._qinv = np.zeros(4)
        self._dq = np.zeros(4)

    def problem(self, sample: Sample) -> Problem:
        robot = self.robot
        np.subtract(sample.position, robot.position, out=self._e[:3])
        mujoco.mju_negQuat(self._qinv, robot.quat())
        mujoco.mju_mulQuat(self._dq, sample.quat, self._qinv)
        self._e[3:] = self._dq[1:] if self._dq[0] >= 0.0 else -self._dq[1:]
        self._v[:3] = sample.linear_velocity
        self._v[3:] = sample.angular_velocity
        return Problem(robot.jacobian(), self._v, self._e)
