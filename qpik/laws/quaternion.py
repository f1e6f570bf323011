"""Geometric Jacobian with unit-quaternion orientation error (Eq. 24-27)."""

from __future__ import annotations

import numpy as np

from ..reference import Sample
from .base import Law, Problem

__all__ = ["QuaternionLaw"]


class QuaternionLaw(Law):
    """Eq. 26: ``q_dot = J^-1 [p_d' + K_p e_p; omega_d + K_o e_o]``.

    ``e_o = Delta eps``, the vector part of ``Delta Q = Q_d * Q_e^-1`` (Eq. 24-25),
    computed as one 4 x 4 product with the sample's precomputed
    :func:`~qpik.rotations.quat_error_matrix`. ``Delta Q`` is taken with ``Delta eta >= 0``
    (the shorter rotation; ``Q`` and ``-Q`` are the same orientation), so the law never
    turns the long way round. The orientation error then obeys Eq. 27,
    ``omega_d - omega_e + K_o e_o = 0``, and ``e_o -> 0``.
    """

    name = "quaternion"
    equations = "Eq. 24-27"
    summary = "geometric Jacobian, unit-quaternion error"

    def __init__(self, robot, gains) -> None:
        super().__init__(robot, gains)
        # [e_p; e_o; -Delta eta]: the quaternion product writes e_o and -Delta eta at once.
        self._buffer = np.zeros(7)
        self._e = self._buffer[:6]
        self._e_p, self._e_o = self._e[:3], self._e[3:]
        self._error_quat = self._buffer[3:]  # [Delta eps; -Delta eta]
        self._quat = np.zeros(4)
        self._k = np.concatenate([gains.position, gains.orientation])  # K, diagonal
        self._problem: Problem | None = None  # reused while J is the robot's own buffer

    def problem(self, sample: Sample) -> Problem:
        robot = self.robot
        np.subtract(sample.position, robot.position, out=self._e_p)
        # [Delta eps; -Delta eta] = E(Q_d) Q_e, one 4 x 4 product (E precomputed per
        # sample, see qpik.rotations.quat_error_matrix).
        np.dot(sample.quat_error_matrix, robot.quat(), out=self._error_quat)
        if self._buffer[6] > 0.0:  # Delta eta < 0: the same rotation is -Delta Q
            np.negative(self._e_o, out=self._e_o)
        v = self._v
        np.multiply(self._k, self._e, out=v)  # v = x_d' + K e, in two vector operations
        v += sample.twist
        J = robot.jacobian()
        problem = self._problem
        if problem is None or problem.J is not J:
            problem = self._problem = Problem(J, v, self._e)
        return problem
