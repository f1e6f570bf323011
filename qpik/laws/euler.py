"""Jacobian inverse with the analytical Jacobian and ZYX Euler-angle error (Eq. 3-5)."""

from __future__ import annotations

import numpy as np

from ..reference import Sample
from ..rotations import euler_rate_matrix, quat2eul
from .base import Law, Problem

__all__ = ["EulerLaw"]


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


class EulerLaw(Law):
    """Eq. 4: ``q_dot = J_A(q)^-1 (x_d' + K e)`` with ``x = [p; phi]``, ``phi`` ZYX Euler.

    ``e = [p_d - p; phi_d - phi_e]`` (angle differences wrapped to (-pi, pi]) and
    ``x_d' = [p_d'; phi_d']`` with ``phi_d' = T(phi_d)^-1 omega_d``. Since
    ``J_A = blkdiag(I, T(phi_e)^-1) J`` (``omega = T(phi) phi'``), Eq. 4 is evaluated as

        ``q_dot = J^-1 [p_d' + K_p e_p; T(phi_e) (phi_d' + K_o e_o)]``,

    which is the same velocity wherever ``J_A`` exists (and, for a redundant arm, the
    same minimum-norm velocity) but needs no inverse of ``T(phi_e)``. The closed loop
    obeys Eq. 5, ``e' + K e = 0``, in Euler angles.

    Representation singularity: ``T`` is singular at pitch ``+-pi/2``, where yaw and roll
    are not separately defined; the seed's corners c2 and c4 lie exactly there. The
    feedforward ``T(phi_d)^-1 omega_d`` is then taken with a damped ``1 / cos(pitch)``
    (``cos / (cos^2 + delta^2)``, ``delta`` = :attr:`euler_damping`), which changes it only
    within about ``delta`` rad of the singularity.
    """

    name = "euler"
    equations = "Eq. 3-5"
    summary = "analytical Jacobian, ZYX Euler-angle error"

    #: Damping of ``1 / cos(pitch)`` in the feedforward near the representation singularity.
    euler_damping = 1e-4

    def problem(self, sample: Sample) -> Problem:
        self._position_part(sample)
        phi_e = quat2eul(self.robot.quat())
        phi_d = quat2eul(sample.quat)
        e_o = wrap_angle(phi_d - phi_e)
        z, y, _ = phi_d
        wx, wy, wz = sample.angular_velocity
        cz, sz, cy, sy = np.cos(z), np.sin(z), np.cos(y), np.sin(y)
        inv_cy = cy / (cy * cy + self.euler_damping**2)
        x_rate = (cz * wx + sz * wy) * inv_cy
        phi_rate_d = np.array([wz + sy * x_rate, -sz * wx + cz * wy, x_rate])
        self._e[3:] = e_o
        self._v[3:] = euler_rate_matrix(phi_e) @ (phi_rate_d + self.gains.orientation * e_o)
        return Problem(self.robot.jacobian(), self._v, self._e)
