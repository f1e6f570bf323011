"""Open-loop resolved-rate motion control (Eq. 1-2)."""

from __future__ import annotations

import numpy as np

from ..kernels import quaternion_task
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
        self._buffer = np.zeros(7)  # [e_p; e_o; -Delta eta], as the quaternion law's
        self._e = self._buffer[:6]
        self._no_gain = np.zeros(6)
        quaternion_task(
            np.zeros(3), robot.position, np.eye(4), robot.quat(), self._no_gain, np.zeros(6),
            self._buffer, self._v,
        )  # fmt: skip

    def problem(self, sample: Sample) -> Problem:
        robot = self.robot
        # The quaternion law's kernel with K = 0: e as Eq. 25, v = x_d' (no feedback).
        quaternion_task(
            sample.position, robot.position, sample.quat_error_matrix, robot.quat(),
            self._no_gain, sample.twist, self._buffer, self._v,
        )  # fmt: skip
        return Problem(robot.jacobian(), self._v, self._e)
