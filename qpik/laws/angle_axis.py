"""Geometric Jacobian with angle-axis orientation error and the L matrix (Eq. 16-23)."""

from __future__ import annotations

import mujoco
import numpy as np
import scipy.linalg

from ..errors import SingularConfiguration
from ..reference import Sample
from .base import Law, Problem

__all__ = ["AngleAxisLaw"]


class AngleAxisLaw(Law):
    """Eq. 23: ``q_dot = J^-1 [p_d' + K_p e_p; L^-1 (L^T omega_d + K_o e_o)]``.

    ``e_o = r sin(theta)`` of ``R(theta, r) = R_d R^T`` (Eq. 17), computed as
    ``1/2 (n x n_d + s x s_d + a x a_d)`` (its components are the skew part of
    ``R_d R^T``); ``L`` as Eq. 18, evaluated as ``1/2 (tr(R_d^T R) I - R R_d^T)`` (from
    ``S(a) S(b) = b a^T - (a . b) I``). Then Eq. 22 gives ``e_o' = -K_o e_o``. This is the
    continuous-time law: the seed's discrete Eq. 16 is it integrated with an Euler step
    (``K`` here is in 1/s, Eq. 16's is per step).

    ``L`` is invertible while the orientation error is below 90 degrees; beyond, the
    law has no solution and the step raises :class:`SingularConfiguration`.
    """

    name = "angle_axis"
    equations = "Eq. 16-23"
    summary = "geometric Jacobian, angle-axis error r sin(theta) and L matrix"

    #: ``|det L|`` below this means the orientation error is (nearly) 90 degrees.
    min_det_l = 1e-9

    def __init__(self, robot, gains) -> None:
        super().__init__(robot, gains)
        self._Rd = np.zeros(9)
        self._L = np.zeros((3, 3))
        self._eye3 = np.eye(3)

    def problem(self, sample: Sample) -> Problem:
        self._position_part(sample)
        mujoco.mju_quat2Mat(self._Rd, sample.quat)
        R_d = self._Rd.reshape(3, 3)
        R = self.robot.rotation
        M = R_d @ R.T  # R(theta, r)
        e_o = self._e[3:]
        e_o[0] = 0.5 * (M[2, 1] - M[1, 2])
        e_o[1] = 0.5 * (M[0, 2] - M[2, 0])
        e_o[2] = 0.5 * (M[1, 0] - M[0, 1])
        L = self._L
        np.multiply(self._eye3, 0.5 * np.trace(M), out=L)
        L -= 0.5 * (R @ R_d.T)
        rhs = L.T @ sample.angular_velocity + self.gains.orientation * e_o
        lu, _piv, x, info = scipy.linalg.lapack.dgesv(L, rhs)
        if info > 0 or abs(lu[0, 0] * lu[1, 1] * lu[2, 2]) < self.min_det_l:
            raise SingularConfiguration(
                "law 'angle_axis': L matrix (Eq. 18) is singular, the orientation error is "
                "90 degrees or more; start closer to the reference or use law 'quaternion'"
            )
        self._v[3:] = x
        return Problem(self.robot.jacobian(), self._v, self._e)
