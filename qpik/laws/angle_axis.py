"""Geometric Jacobian with angle-axis orientation error and the L matrix (Eq. 16-23)."""

from __future__ import annotations

import numpy as np

from ..errors import SingularConfiguration
from ..reference import Sample
from ..rotations import quat2mat
from .base import Law, Problem

__all__ = ["AngleAxisLaw"]


class AngleAxisLaw(Law):
    """Eq. 23: ``q_dot = J^-1 [p_d' + K_p e_p; L^-1 (L^T omega_d + K_o e_o)]``.

    ``e_o = r sin(theta)`` of ``R(theta, r) = R_d R^T`` (Eq. 17), computed as
    ``1/2 (n x n_d + s x s_d + a x a_d)``; ``L`` as Eq. 18. Then Eq. 22 gives
    ``e_o' = -K_o e_o``. This is the continuous-time law: the seed's discrete Eq. 16 is
    it integrated with an Euler step (``K`` here is in 1/s, Eq. 16's is per step).

    ``L`` is invertible while the orientation error is below 90 degrees; beyond, the
    law has no solution and the step raises :class:`SingularConfiguration`.
    """

    name = "angle_axis"
    equations = "Eq. 16-23"
    summary = "geometric Jacobian, angle-axis error r sin(theta) and L matrix"

    #: ``|det L|`` below this means the orientation error is (nearly) 90 degrees.
    min_det_l = 1e-9

    def problem(self, sample: Sample) -> Problem:
        self._position_part(sample)
        R = self.robot.rotation
        R_d = quat2mat(sample.quat)
        e_o = 0.5 * (np.cross(R[:, 0], R_d[:, 0]) + np.cross(R[:, 1], R_d[:, 1]) + np.cross(R[:, 2], R_d[:, 2]))
        # L = -1/2 sum S(x_d) S(x) = -1/2 sum (x x_d^T - (x_d . x) I)  (S(a)S(b) = b a^T - (a.b) I)
        L = 0.5 * (np.trace(R_d.T @ R) * np.eye(3) - R @ R_d.T)
        if abs(np.linalg.det(L)) < self.min_det_l:
            raise SingularConfiguration(
                "law 'angle_axis': L matrix (Eq. 18) is singular, the orientation error is "
                "90 degrees or more; start closer to the reference or use law 'quaternion'"
            )
        self._e[3:] = e_o
        self._v[3:] = np.linalg.solve(L, L.T @ sample.angular_velocity + self.gains.orientation * e_o)
        return Problem(self.robot.jacobian(), self._v, self._e)
