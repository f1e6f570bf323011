"""Rotations: unit quaternions ``[w, x, y, z]``, ZYX Euler angles, skew matrices.

Conventions (the whole package follows them):

* A unit quaternion is ``[w, x, y, z]`` = Siciliano's ``{eta, epsilon}``, as MuJoCo
  stores it. Rerun's ``[x, y, z, w]`` appears only at the Rerun boundary.
* ZYX Euler angles are given as ``[z, y, x]`` (yaw, pitch, roll) and mean
  ``R = Rz(z) Ry(y) Rx(x)``, as MATLAB's ``eul2quat`` reads them (the seed's corners).
* Angular velocities are world-frame vectors ``omega``.

The functions here serve set-up (reference building, tests, reporting); they work on
single values or on stacks (leading axes) where that is natural. The per-step hot path
uses MuJoCo's own orientation (``mju_mat2Quat``) and the compiled law kernels
(:mod:`qpik.laws._kernels`), which are tested against these functions.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "angle_axis_error",
    "eul2quat",
    "euler_rate_matrix",
    "l_matrix",
    "mat2quat",
    "quat2eul",
    "quat2mat",
    "quat_angle",
    "quat_conj",
    "quat_error",
    "quat_error_matrix",
    "quat_log",
    "quat_mul",
    "skew",
    "slerp",
]


class _Rotation:
    """scipy's ``Rotation``, imported at its first use (scipy.spatial takes 0.4 s to
    import, which every qpik process would pay at start-up)."""

    def __getattr__(self, name: str) -> Any:
        from scipy.spatial.transform import Rotation as ScipyRotation

        globals()["Rotation"] = ScipyRotation
        return getattr(ScipyRotation, name)


Rotation: Any = _Rotation()


def skew(w: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix S(w) of Eq. 19, so that ``S(w) @ v == cross(w, v)``."""
    wx, wy, wz = w
    return np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of unit quaternions ``[w, x, y, z]`` (stacks broadcast),
    as scipy's rotation composition."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    shape = a.shape
    ra = Rotation.from_quat(a.reshape(-1, 4), scalar_first=True)
    rb = Rotation.from_quat(b.reshape(-1, 4), scalar_first=True)
    return (ra * rb).as_quat(scalar_first=True).reshape(shape)


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def eul2quat(eul: np.ndarray) -> np.ndarray:
    """Quaternion of ZYX Euler angles ``[z, y, x]``: ``q = qz(z) * qy(y) * qx(x)``.

    This is MATLAB's ``eul2quat(eul)`` with its default sequence ``'ZYX'``, which the
    seed uses for its corner orientations: scipy's intrinsic ``"ZYX"`` sequence.
    """
    eul = np.asarray(eul, dtype=float)
    q = Rotation.from_euler("ZYX", eul.reshape(-1, 3)).as_quat(scalar_first=True)
    return q.reshape(eul.shape[:-1] + (4,))


def quat2mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``[w, x, y, z]`` (stacks: ``(..., 3, 3)``)."""
    q = np.asarray(q, dtype=float)
    R = Rotation.from_quat(q.reshape(-1, 4), scalar_first=True).as_matrix()
    return R.reshape(q.shape[:-1] + (3, 3))


def mat2quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` with ``w >= 0`` of a rotation matrix."""
    q = Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat(scalar_first=True)
    return np.where(q[..., :1] < 0.0, -q, q)


def quat2eul(q: np.ndarray) -> np.ndarray:
    """ZYX Euler angles ``[z, y, x]`` of a unit quaternion, pitch ``y`` in [-pi/2, pi/2]
    (scipy's intrinsic ``"ZYX"``).

    Inverse of :func:`eul2quat` away from the representation singularity
    ``y = +-pi/2``, where only ``z -+ x`` is defined and ``x = 0`` is returned.
    """
    import warnings

    q = np.asarray(q, dtype=float)
    with warnings.catch_warnings():  # scipy warns at the gimbal lock, which is handled
        warnings.simplefilter("ignore", UserWarning)
        e = Rotation.from_quat(q.reshape(-1, 4), scalar_first=True).as_euler("ZYX")
    return e.reshape(q.shape[:-1] + (3,))


def euler_rate_matrix(eul: np.ndarray) -> np.ndarray:
    """T(phi) with ``omega = T(phi) @ phi_dot`` for ZYX angles ``phi = [z, y, x]``.

    ``T = [e_z, Rz(z) e_y, Rz(z) Ry(y) e_x]``; ``det T = -cos(y)``, so T is singular at
    pitch ``y = +-pi/2``. The analytical Jacobian of Eq. 3 is
    ``J_A = blkdiag(I, T^-1) J``.
    """
    z, y, _ = eul
    cz, sz, cy, sy = np.cos(z), np.sin(z), np.cos(y), np.sin(y)
    return np.array([[0.0, -sz, cz * cy], [0.0, cz, sz * cy], [1.0, 0.0, -sy]])


def quat_error(q_d: np.ndarray, q_e: np.ndarray) -> np.ndarray:
    """Quaternion orientation error of Eq. 24-25: the vector part of ``Q_d * Q_e^-1``.

    ``e_o = eta_e eps_d - eta_d eps_e - S(eps_d) eps_e``. The sign of ``q_e`` is chosen
    so that the scalar part of ``Q_d * Q_e^-1`` is non-negative: the error then points
    along the shorter rotation (quaternions double-cover the rotations).
    """
    dq = quat_mul(q_d, quat_conj(q_e))
    sign = np.where(dq[..., :1] < 0.0, -1.0, 1.0)
    return (sign * dq)[..., 1:]


def quat_error_matrix(q_d: np.ndarray) -> np.ndarray:
    """The 4 x 4 matrix E of ``q_d`` with ``E @ q_e = [Delta eps; -Delta eta]`` for
    ``Delta Q = Q_d * Q_e^-1`` (Eq. 24-25): the quaternion error as one product.

    ``Q_e * Q_d^-1 = R(Q_d^-1) Q_e`` is ``Delta Q^-1 = [Delta eta; -Delta eps]``, with
    ``R(p)`` the matrix of right multiplication by ``p``; E reorders and negates it,
    ``E = -P R(Q_d^-1)`` with ``P`` moving the scalar part last. Stacks ``(..., 4)`` give
    ``(..., 4, 4)``. The sign convention (``Delta eta >= 0``) is left to the caller.
    """
    p = quat_conj(q_d)
    p0, p1, p2, p3 = np.moveaxis(p, -1, 0)
    R = np.stack(
        [
            np.stack([p0, -p1, -p2, -p3], axis=-1),
            np.stack([p1, p0, p3, -p2], axis=-1),
            np.stack([p2, -p3, p0, p1], axis=-1),
            np.stack([p3, p2, -p1, p0], axis=-1),
        ],
        axis=-2,
    )  # q * p = R @ q
    return -np.concatenate([R[..., 1:, :], R[..., :1, :]], axis=-2)


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vector ``theta * r`` of a unit quaternion (shorter rotation)."""
    q = np.asarray(q, dtype=float)
    rv = Rotation.from_quat(q.reshape(-1, 4), scalar_first=True).as_rotvec()
    return rv.reshape(q.shape[:-1] + (3,))


def quat_angle(q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """Rotation angle [rad] in [0, pi] between two orientations (any sign of q), row by row:
    ``2 atan2(|v|, |w|)`` of ``q_a^-1 q_b = (w, v)``. Accurate near 0, where ``2 acos |<q_a,
    q_b>|`` loses half the digits (its smallest angle above 0 is 3e-8 rad, and every
    smaller one rounds to a multiple of it)."""
    a, b = np.asarray(q_a, dtype=float), np.asarray(q_b, dtype=float)
    w = np.sum(a * b, axis=-1)
    v = a[..., :1] * b[..., 1:] - b[..., :1] * a[..., 1:] - np.cross(a[..., 1:], b[..., 1:])
    return 2.0 * np.arctan2(np.sqrt(np.sum(v * v, axis=-1)), np.abs(w))


def slerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation along the shorter arc, ``s`` in [0, 1].

    ``q(s) = exp(s * log(q1 q0^-1)) q0``: the rotation turns about one fixed world axis
    at a rate proportional to ``ds/dt`` (scipy's ``Slerp``).
    """
    from scipy.spatial.transform import Slerp

    s = np.asarray(s, dtype=float)
    key = Rotation.from_quat(np.stack([q0, q1]), scalar_first=True)
    q = Slerp([0.0, 1.0], key)(s.reshape(-1)).as_quat(scalar_first=True)
    return q.reshape(s.shape + (4,))


def angle_axis_error(R_d: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Angle-axis orientation error ``e_o = r sin(theta)`` of Eq. 17.

    ``R(theta, r) = R_d R^T``; computed as ``1/2 (n x n_d + s x s_d + a x a_d)``
    (Siciliano Eq. 3.85), which equals ``r sin(theta)``.
    """
    return 0.5 * (
        np.cross(R[:, 0], R_d[:, 0]) + np.cross(R[:, 1], R_d[:, 1]) + np.cross(R[:, 2], R_d[:, 2])
    )


def l_matrix(R_d: np.ndarray, R: np.ndarray) -> np.ndarray:
    """L of Eq. 18: ``L = -1/2 (S(n_d) S(n) + S(s_d) S(s) + S(a_d) S(a))``.

    With it the angle-axis error evolves as ``e_o' = L^T omega_d - L omega_e`` (Eq. 22).
    """
    return -0.5 * sum(skew(R_d[:, i]) @ skew(R[:, i]) for i in range(3))
