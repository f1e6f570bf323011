"""The laws' per-step arithmetic, compiled: errors and v of the quaternion, Euler and
angle-axis laws in one call each (Eq. 3-5, 16-27)."""

from __future__ import annotations

import math

import numpy as np

from qpik._jit import kernel
from qpik._linalg import det3, solve3
from qpik._views import mat

__all__ = [
    "angle_axis_task",
    "euler_task",
    "euler_zyx_of_matrix",
    "mat_to_quat",
    "quaternion_task",
    "quaternion_task_of",
    "wrap_angle",
]


@kernel
def _position_task(p_d, p, k, twist, e, v) -> None:
    """The position part of every law: ``e_p = p_d - p``, ``v_p = p_d' + K_p e_p``."""
    for i in range(3):
        e[i] = p_d[i] - p[i]
        v[i] = k[i] * e[i] + twist[i]


@kernel
def quaternion_task(
    p_d: np.ndarray,
    p: np.ndarray,
    q_d: np.ndarray,
    quat: np.ndarray,
    k: np.ndarray,
    twist: np.ndarray,
    e: np.ndarray,
    v: np.ndarray,
) -> None:
    """The quaternion law's error and task velocity (Eq. 24-26), into ``e`` and ``v``.

    ``e[:3] = p_d - p``; ``[e[3:6]; e[6]] = E(Q_d) @ quat = [Delta eps; -Delta eta]`` for
    ``Delta Q = Q_d * Q_e^-1`` (Eq. 24-25), with E the matrix of
    :func:`qpik.model.rotations.quat_error_matrix` built here from ``q_d`` (its entries
    are the components of ``q_d`` with signs, so the product is that function's to the
    last bit), negated when ``Delta eta < 0`` so that the error is the shorter rotation's;
    ``v = K e[:6] + [p_d'; omega_d]``.

    Args:
        p_d: Reference position (3,) [m]. p: End-effector position (3,) [m].
        q_d: Reference orientation ``[w, x, y, z]`` (4,). quat: End-effector
            orientation ``[w, x, y, z]`` (4,).
        k: Diagonal of K (6,) [1/s]. twist: Reference twist ``[p_d'; omega_d]`` (6,).
        e: Output (7,): ``[e_p; e_o; -Delta eta]``. v: Output (6,).
    """
    _position_task(p_d, p, k, twist, e, v)
    # E = -P R(Q_d^-1): rows of the right-multiplication matrix of p = conj(q_d), the
    # scalar row moved last, negated.
    p0, p1, p2, p3 = q_d[0], -q_d[1], -q_d[2], -q_d[3]
    E = (
        (-p1, -p0, -p3, p2),
        (-p2, p3, -p0, -p1),
        (-p3, -p2, p1, -p0),
        (-p0, p1, p2, p3),
    )
    for i in range(4):
        s = 0.0
        row = E[i]
        for j in range(4):
            s += row[j] * quat[j]
        e[3 + i] = s
    if e[6] > 0.0:  # Delta eta < 0: -Delta Q is the same rotation, the shorter way
        for i in range(3, 7):
            e[i] = -e[i]
    for i in range(3, 6):
        v[i] = k[i] * e[i] + twist[i]


@kernel
def mat_to_quat(R: np.ndarray, quat: np.ndarray) -> None:
    """``quat = [w, x, y, z]`` of the row-major rotation ``R`` (9,): MuJoCo's
    ``mju_mat2Quat`` step for step (the largest component first, then normalised), so the
    laws see the quaternion the robot's ``quat()`` gives."""
    if R[0] + R[4] + R[8] > 0.0:
        quat[0] = 0.5 * math.sqrt(1.0 + R[0] + R[4] + R[8])
        quat[1] = 0.25 * (R[7] - R[5]) / quat[0]
        quat[2] = 0.25 * (R[2] - R[6]) / quat[0]
        quat[3] = 0.25 * (R[3] - R[1]) / quat[0]
    elif R[0] > R[4] and R[0] > R[8]:
        quat[1] = 0.5 * math.sqrt(1.0 + R[0] - R[4] - R[8])
        quat[0] = 0.25 * (R[7] - R[5]) / quat[1]
        quat[2] = 0.25 * (R[1] + R[3]) / quat[1]
        quat[3] = 0.25 * (R[2] + R[6]) / quat[1]
    elif R[4] > R[8]:
        quat[2] = 0.5 * math.sqrt(1.0 - R[0] + R[4] - R[8])
        quat[0] = 0.25 * (R[2] - R[6]) / quat[2]
        quat[1] = 0.25 * (R[1] + R[3]) / quat[2]
        quat[3] = 0.25 * (R[5] + R[7]) / quat[2]
    else:
        quat[3] = 0.5 * math.sqrt(1.0 - R[0] - R[4] + R[8])
        quat[0] = 0.25 * (R[3] - R[1]) / quat[3]
        quat[1] = 0.25 * (R[2] + R[6]) / quat[3]
        quat[2] = 0.25 * (R[5] + R[7]) / quat[3]
    # mju_normalize4: the identity below mjMINVAL, a scaling only off a unit norm.
    norm = math.sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3])
    if norm < 1e-15:
        quat[0], quat[1], quat[2], quat[3] = 1.0, 0.0, 0.0, 0.0
    elif abs(norm - 1.0) > 1e-15:
        inv = 1.0 / norm
        for i in range(4):
            quat[i] *= inv


@kernel
def quaternion_task_of(
    p_d: np.ndarray,
    p: np.ndarray,
    q_d: np.ndarray,
    R: np.ndarray,
    quat: np.ndarray,
    k: np.ndarray,
    twist: np.ndarray,
    e: np.ndarray,
    v: np.ndarray,
) -> None:
    """:func:`quaternion_task` on the frame's rotation matrix ``R`` (9,, row-major, as
    MuJoCo's ``site_xmat``): its quaternion into ``quat`` (:func:`mat_to_quat`, MuJoCo's
    ``mju_mat2Quat``), then the error and task velocity of Eq. 24-26, in one call (a
    quaternion law's step and a stack's compiled frame rows both take this path)."""
    mat_to_quat(R, quat)
    quaternion_task(p_d, p, q_d, quat, k, twist, e, v)


@kernel
def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@kernel
def euler_zyx_of_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """ZYX angles ``(z, y, x)`` of a row-major 3x3 rotation (flat, 9 values).

    Same convention as :func:`qpik.model.rotations.quat2eul` (pitch in [-pi/2, pi/2], ``x = 0``
    at the lock).
    """
    cy = math.hypot(R[0], R[3])
    y = math.atan2(-R[6], cy)
    if cy < 1e-9:
        return math.atan2(-R[1], R[4]), y, 0.0
    return math.atan2(R[3], R[0]), y, math.atan2(R[7], R[8])


@kernel
def _quat_to_matrix(q: np.ndarray, R: np.ndarray) -> None:
    """Row-major rotation matrix (flat, 9) of a unit quaternion ``[w, x, y, z]``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0] = w * w + x * x - y * y - z * z
    R[1] = 2.0 * (x * y - w * z)
    R[2] = 2.0 * (x * z + w * y)
    R[3] = 2.0 * (x * y + w * z)
    R[4] = w * w - x * x + y * y - z * z
    R[5] = 2.0 * (y * z - w * x)
    R[6] = 2.0 * (x * z - w * y)
    R[7] = 2.0 * (y * z + w * x)
    R[8] = w * w - x * x - y * y + z * z


@kernel
def euler_task(
    p_d: np.ndarray,
    p: np.ndarray,
    quat_d: np.ndarray,
    R: np.ndarray,
    k: np.ndarray,
    twist: np.ndarray,
    damping: float,
    e: np.ndarray,
    v: np.ndarray,
) -> None:
    """The Euler law's error and task velocity (Eq. 3-5), into ``e`` and ``v``.

    ``e = [p_d - p; phi_d - phi_e]`` (wrapped to [-pi, pi)), ``phi_e`` the one of the two
    ZYX triples of ``R`` nearer ``phi_d``; ``v = [p_d' + K_p e_p;
    T(phi_e)(T(phi_d)^-1 omega_d + K_o e_o)]`` with a damped ``1/cos(pitch)``
    (``cos / (cos^2 + damping^2)``) in ``T(phi_d)^-1``. See :class:`qpik.laws.EulerLaw`.

    Args:
        p_d, p: Reference and end-effector positions (3,) [m]. quat_d: Reference
            orientation ``[w, x, y, z]``. R: End-effector rotation, row-major flat (9,).
        k: Diagonal of K (6,) [1/s]. twist: ``[p_d'; omega_d]`` (6,). damping: [rad].
        e, v: Outputs (6,).
    """
    _position_task(p_d, p, k, twist, e, v)
    R_d = np.empty(9)
    _quat_to_matrix(quat_d, R_d)
    zd, yd, xd = euler_zyx_of_matrix(R_d)
    ze, ye, xe = euler_zyx_of_matrix(R)
    ez, ey, ex = wrap_angle(zd - ze), wrap_angle(yd - ye), wrap_angle(xd - xe)
    # The same rotation has a second ZYX triple (z + pi, pi - y, x + pi): use the one
    # nearer phi_d, or the error jumps by 2 pi where the arm passes pitch +-pi/2.
    az = wrap_angle(ez - math.pi)
    ay = wrap_angle(ey - math.pi + 2.0 * ye)
    ax = wrap_angle(ex - math.pi)
    if az * az + ay * ay + ax * ax < ez * ez + ey * ey + ex * ex:
        ze, ye, xe = ze + math.pi, math.pi - ye, xe + math.pi
        ez, ey, ex = az, ay, ax
    # phi_d' = T(phi_d)^-1 omega_d, with a damped 1/cos(pitch).
    wx, wy, wz = twist[3], twist[4], twist[5]
    cz, sz, cy, sy = math.cos(zd), math.sin(zd), math.cos(yd), math.sin(yd)
    x_rate = (cz * wx + sz * wy) * cy / (cy * cy + damping * damping)
    rz = wz + sy * x_rate + k[3] * ez
    ry = -sz * wx + cz * wy + k[4] * ey
    rx = x_rate + k[5] * ex
    # omega = T(phi_e) (phi_d' + K_o e_o), T = [e_z, Rz e_y, Rz Ry e_x].
    cz, sz, cy, sy = math.cos(ze), math.sin(ze), math.cos(ye), math.sin(ye)
    v[3] = -sz * ry + cz * cy * rx
    v[4] = cz * ry + sz * cy * rx
    v[5] = rz - sy * rx
    e[3], e[4], e[5] = ez, ey, ex


@kernel
def angle_axis_task(
    p_d: np.ndarray,
    p: np.ndarray,
    quat_d: np.ndarray,
    R: np.ndarray,
    k: np.ndarray,
    twist: np.ndarray,
    min_det: float,
    e: np.ndarray,
    v: np.ndarray,
) -> bool:
    """The angle-axis law's error and task velocity (Eq. 16-23), into ``e`` and ``v``.

    ``e_o = r sin(theta)``, the skew part of ``M = R_d R^T``; ``L = 1/2 (tr(M) I - R R_d^T)``
    (Eq. 18); ``v_o = L^-1 (L^T omega_d + K_o e_o)`` (Eq. 23), by its adjugate.
    Returns False (``v_o`` unset) when ``|det L| < min_det``: the error is 90 degrees or
    more. See :class:`qpik.laws.AngleAxisLaw`.

    Args as :func:`euler_task`, with ``min_det`` the smallest accepted ``|det L|``.
    """
    _position_task(p_d, p, k, twist, e, v)
    w = np.empty(30)  # (the one allocation: R_d, M, L and the right-hand side; no BLAS call)
    _quat_to_matrix(quat_d, w)
    Rd, M, L, rhs = mat(w, 0, 3, 3), mat(w, 9, 3, 3), mat(w, 18, 3, 3), w[27:30]
    Re = mat(R, 0, 3, 3)
    for i in range(3):
        for j in range(3):
            m = 0.0  # (R_d R^T)[i, j]: M = R(theta, r)
            r = 0.0  # (R R_d^T)[i, j]
            for c in range(3):
                m += Rd[i, c] * Re[j, c]
                r += Re[i, c] * Rd[j, c]
            M[i, j] = m
            L[i, j] = -0.5 * r
    e[3] = 0.5 * (M[2, 1] - M[1, 2])
    e[4] = 0.5 * (M[0, 2] - M[2, 0])
    e[5] = 0.5 * (M[1, 0] - M[0, 1])
    half_trace = 0.5 * (M[0, 0] + M[1, 1] + M[2, 2])
    for i in range(3):
        L[i, i] += half_trace
    if not abs(det3(L)) >= min_det:
        return False
    for i in range(3):  # L^T omega_d + K_o e_o
        t = 0.0
        for c in range(3):
            t += L[c, i] * twist[3 + c]
        rhs[i] = t + k[3 + i] * e[3 + i]
    solve3(L, rhs, v[3:6])
    return True
