"""Jacobian inverse with the analytical Jacobian and ZYX Euler-angle error (Eq. 3-5)."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..reference import Sample
from .base import Law, Problem

__all__ = ["EulerLaw", "euler_zyx_of_matrix", "wrap_angle"]

_TWO_PI = 2.0 * math.pi


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % _TWO_PI - math.pi


def euler_zyx_of_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """ZYX angles ``(z, y, x)`` of a row-major 3x3 rotation (flat, 9 values).

    Same convention as :func:`qpik.rotations.quat2eul` (pitch in [-pi/2, pi/2], ``x = 0``
    at the lock), in scalar arithmetic for the per-step path.
    """
    r00, r01, _, r10, r11, _, r20, r21, r22 = R
    cy = math.hypot(r00, r10)
    y = math.atan2(-r20, cy)
    if cy < 1e-9:
        return math.atan2(-r01, r11), y, 0.0
    return math.atan2(r10, r00), y, math.atan2(r21, r22)


class EulerLaw(Law):
    """Eq. 4: ``q_dot = J_A(q)^-1 (x_d' + K e)`` with ``x = [p; phi]``, ``phi`` ZYX Euler.

    ``e = [p_d - p; phi_d - phi_e]`` (angle differences wrapped to [-pi, pi)) and
    ``x_d' = [p_d'; phi_d']`` with ``phi_d' = T(phi_d)^-1 omega_d``. Since
    ``J_A = blkdiag(I, T(phi_e)^-1) J`` (``omega = T(phi) phi'``), Eq. 4 is evaluated as

        ``q_dot = J^-1 [p_d' + K_p e_p; T(phi_e) (phi_d' + K_o e_o)]``,

    which is the same velocity wherever ``J_A`` exists (and, for a redundant arm, the
    same minimum-norm velocity) but needs no inverse of ``T(phi_e)``. The closed loop
    obeys Eq. 5, ``e' + K e = 0``, in Euler angles.

    ``phi_e`` is whichever of the two ZYX triples of ``R_e`` (``(z, y, x)`` and
    ``(z + pi, pi - y, x + pi)``) lies nearer ``phi_d``: both are the Euler angles of the
    end-effector frame, and the nearer one keeps the error continuous.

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

    def __init__(self, robot, gains) -> None:
        super().__init__(robot, gains)
        self._Rd = np.zeros(9)
        self._ko = [float(k) for k in gains.orientation]

    def problem(self, sample: Sample) -> Problem:
        self._position_part(sample)
        mujoco.mju_quat2Mat(self._Rd, sample.quat)
        zd, yd, xd = euler_zyx_of_matrix(self._Rd)
        ze, ye, xe = euler_zyx_of_matrix(self.robot._site_xmat)
        ez, ey, ex = wrap_angle(zd - ze), wrap_angle(yd - ye), wrap_angle(xd - xe)
        # The same rotation has a second ZYX triple (z + pi, pi - y, x + pi): use the one
        # nearer phi_d, or the error jumps by 2 pi where the arm passes pitch +-pi/2.
        az, ay, ax = (
            wrap_angle(ez - math.pi),
            wrap_angle(ey - math.pi + 2.0 * ye),
            wrap_angle(ex - math.pi),
        )
        if az * az + ay * ay + ax * ax < ez * ez + ey * ey + ex * ex:
            ze, ye, xe = ze + math.pi, math.pi - ye, xe + math.pi
            ez, ey, ex = az, ay, ax
        # phi_d' = T(phi_d)^-1 omega_d, with a damped 1/cos(pitch).
        wx, wy, wz = sample.angular_velocity
        cz, sz, cy, sy = math.cos(zd), math.sin(zd), math.cos(yd), math.sin(yd)
        x_rate = (cz * wx + sz * wy) * cy / (cy * cy + self.euler_damping**2)
        rz = wz + sy * x_rate + self._ko[0] * ez
        ry = -sz * wx + cz * wy + self._ko[1] * ey
        rx = x_rate + self._ko[2] * ex
        # omega = T(phi_e) (phi_d' + K_o e_o), T = [e_z, Rz e_y, Rz Ry e_x].
        cz, sz, cy, sy = math.cos(ze), math.sin(ze), math.cos(ye), math.sin(ye)
        v = self._v
        v[3] = -sz * ry + cz * cy * rx
        v[4] = cz * ry + sz * cy * rx
        v[5] = rz - sy * rx
        e = self._e
        e[3], e[4], e[5] = ez, ey, ex
        return Problem(self.robot.jacobian(), v, e)
