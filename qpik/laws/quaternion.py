"""Geometric Jacobian with unit-quaternion orientation error (Eq. 24-27)."""

from __future__ import annotations

import numpy as np

from qpik.laws._kernels import quaternion_task_of
from qpik.laws.base import Law, Problem
from qpik.reference import Sample, Target

__all__ = ["QuaternionLaw"]


class QuaternionLaw(Law):
    """Eq. 26: ``q_dot = J^-1 [p_d' + K_p e_p; omega_d + K_o e_o]``.

    ``e_o = Delta eps``, the vector part of ``Delta Q = Q_d * Q_e^-1`` (Eq. 24-25),
    computed as one 4 x 4 product with :func:`~qpik.model.rotations.quat_error_matrix`
    of the reference orientation inside one compiled kernel
    (:func:`~qpik.laws._kernels.quaternion_task_of`, from the tool's rotation matrix). ``Delta Q``
    is taken with ``Delta eta >= 0``
    (the shorter rotation; ``Q`` and ``-Q`` are the same orientation), so the law never
    turns the long way round. The orientation error then obeys Eq. 27,
    ``omega_d - omega_e + K_o e_o = 0``, and ``e_o -> 0``.
    """

    name = "quaternion"
    equations = "Eq. 24-27"
    summary = "geometric Jacobian, unit-quaternion error"

    def __init__(self, robot, gains, mask=None) -> None:
        super().__init__(robot, gains, mask)
        # [e_p; e_o; -Delta eta]: the error quaternion's scalar part rides along in slot 6.
        self._buffer = np.zeros(7)
        self._e = self._buffer[:6]
        self._problem: Problem | None = None  # reused while J is the robot's own buffer
        self._quat = np.zeros(4)  # [w, x, y, z] the measured orientation of the step
        # Compile (or load) the kernel now, not in the first control step.
        quaternion_task_of(
            np.zeros(3),
            robot.position,
            np.array([1.0, 0, 0, 0]),
            robot.rotation_flat,
            self._quat,
            self._k,
            np.zeros(6),
            np.zeros(7),
            np.zeros(6),
        )

    def problem(self, sample: Sample | Target) -> Problem:
        robot = self.robot
        # e_p = p_d - p, [Delta eps; -Delta eta] = E(Q_d) Q_e
        # (qpik.model.rotations.quat_error_matrix), the sign for Delta eta >= 0, and
        # v = x_d' + K e, from the tool's rotation matrix (its quaternion as
        # mju_mat2Quat gives it): one compiled call (qpik.laws._kernels.quaternion_task_of).
        quaternion_task_of(
            sample.position,
            robot.position,
            sample.quat,
            robot.rotation_flat,
            self._quat,
            self._k,
            sample.twist,
            self._buffer,
            self._v,
        )
        J = robot.jacobian()
        problem = self._problem
        if problem is None or problem.J is not J:
            problem = self._problem = Problem(J, self._v, self._e)
        return problem
