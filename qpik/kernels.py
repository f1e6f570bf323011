"""Compiled per-step kernels: the vector arithmetic of one control step, fused.

On 6-vectors, a numpy call costs 0.3 to 0.5 us of call overhead around a few
nanoseconds of arithmetic, so a step's time is set by how many calls it makes, not by
what they compute. Each kernel here replaces a run of numpy calls by one call into
machine code compiled by numba (about 0.2 us of dispatch plus the arithmetic). They
write into caller-owned buffers (the linear-algebra ones use LAPACK through numba, with
small temporaries inside the compiled code; :func:`least_squares_qp` returns fresh
arrays on purpose). MuJoCo's kinematics and the QP solver stay outside, called directly.

Each kernel is compiled for the argument types of its first call and cached on disk
(``cache=True``: next to this file, or in the user's cache folder where that is not
writable); the classes that use them call them once at construction, so no control step
pays for compilation. ``tests/test_kernels.py`` checks each against the formulas or the
numpy expression it replaces.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "acceleration_box",
    "angle_axis_task",
    "clip_finite",
    "dls_velocity",
    "euler_task",
    "euler_zyx_of_matrix",
    "jacobian_derivative_inner",
    "least_squares_qp",
    "manipulability_gradient",
    "pinv_velocity",
    "quaternion_task",
    "velocity_box",
    "wrap_angle",
]

_jit = numba.njit(cache=True, nogil=True)


@_jit
def _position_task(p_d, p, k, twist, e, v) -> None:
    """The position part of every law: ``e_p = p_d - p``, ``v_p = p_d' + K_p e_p``."""
    for i in range(3):
        e[i] = p_d[i] - p[i]
        v[i] = k[i] * e[i] + twist[i]


@_jit
def quaternion_task(
    p_d: np.ndarray,
    p: np.ndarray,
    E: np.ndarray,
    quat: np.ndarray,
    k: np.ndarray,
    twist: np.ndarray,
    e: np.ndarray,
    v: np.ndarray,
) -> None:
    """The quaternion law's error and task velocity (Eq. 24-26), into ``e`` and ``v``.

    ``e[:3] = p_d - p``; ``[e[3:6]; e[6]] = E @ quat = [Delta eps; -Delta eta]``
    (:func:`qpik.rotations.quat_error_matrix`), negated when ``Delta eta < 0`` so that
    the error is the shorter rotation's; ``v = K e[:6] + [p_d'; omega_d]``.

    Args:
        p_d: Reference position (3,) [m]. p: End-effector position (3,) [m].
        E: The reference's quaternion error matrix (4, 4). quat: End-effector
            orientation ``[w, x, y, z]`` (4,).
        k: Diagonal of K (6,) [1/s]. twist: Reference twist ``[p_d'; omega_d]`` (6,).
        e: Output (7,): ``[e_p; e_o; -Delta eta]``. v: Output (6,).
    """
    _position_task(p_d, p, k, twist, e, v)
    for i in range(4):
        s = 0.0
        for j in range(4):
            s += E[i, j] * quat[j]
        e[3 + i] = s
    if e[6] > 0.0:  # Delta eta < 0: -Delta Q is the same rotation, the shorter way
        for i in range(3, 7):
            e[i] = -e[i]
    for i in range(3, 6):
        v[i] = k[i] * e[i] + twist[i]


@_jit
def velocity_box(
    q: np.ndarray,
    q_limits: np.ndarray,
    floor: np.ndarray,
    ceil: np.ndarray,
    inv_dt: float,
    box: np.ndarray,
) -> bool:
    """Joint-velocity bounds over one step: ``box = clip(q_limits - q, floor, ceil) / dt``.

    Row 0 of ``q_limits`` holds ``q_min + margin``, row 1 ``q_max - margin`` [rad];
    ``floor`` and ``ceil`` hold ``-v_max dt`` and ``+v_max dt`` in both rows [rad], so
    that row 0 of ``box`` is ``clip((q_min - q) / dt, -v_max, v_max)`` and row 1
    ``clip((q_max - q) / dt, -v_max, v_max)`` [rad/s] (clip as numpy's: maximum, then
    minimum). Both ends lie inside the velocity limits, and the box is never empty while
    ``q_min + margin <= q_max - margin``.

    Returns:
        Whether a position bound had to give way to the velocity limits: a joint so far
        outside its range (start outside, noise at a limit) that it cannot get back in one
        step at its velocity limit. It then moves back at no more than that limit.
    """
    n = q.shape[0]
    overridden = False
    for r in range(2):
        for i in range(n):
            d = q_limits[r, i] - q[i]
            if d < floor[r, i]:
                d = floor[r, i]
                if r == 1:  # q above q_max by more than v_max dt
                    overridden = True
            if d > ceil[r, i]:
                d = ceil[r, i]
                if r == 0:  # q below q_min by more than v_max dt
                    overridden = True
            box[r, i] = d * inv_dt
    return overridden


@_jit
def acceleration_box(
    q: np.ndarray,
    q_lo: np.ndarray,
    q_hi: np.ndarray,
    a_dt: np.ndarray,
    dt: float,
    prev: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
) -> None:
    """Narrow the velocity box ``[lb, ub]`` in place by acceleration limits.

    Braking distance first: no faster toward a limit than what decelerating at
    ``a_max = a_dt / dt`` can stop in time in whole steps,
    ``v <= a dt (sqrt(1/4 + 2 d' / (a dt^2)) - 1/2)`` with ``d' = d - a dt^2 / 8`` (the
    worst case of the last, partial step) and ``d`` the distance to the limit. Then the
    change from the previous command, ``|qd - prev| <= a_dt``, clipped into that box:
    where the two conflict, the position and velocity limits win.
    """
    for i in range(q.shape[0]):
        a = a_dt[i]
        to_hi = max(q_hi[i] - q[i] - a * dt / 8.0, 0.0)
        to_lo = max(q[i] - q_lo[i] - a * dt / 8.0, 0.0)
        hi = min(ub[i], a * (math.sqrt(0.25 + 2.0 * to_hi / (a * dt)) - 0.5))
        lo = max(lb[i], -a * (math.sqrt(0.25 + 2.0 * to_lo / (a * dt)) - 0.5))
        # Both ends of the acceleration window, each clipped into [lo, hi] (as np.clip).
        ub[i] = min(max(prev[i] + a, lo), hi)
        lb[i] = min(max(prev[i] - a, lo), hi)


@_jit
def clip_finite(x: np.ndarray, lb: np.ndarray, ub: np.ndarray, out: np.ndarray) -> bool:
    """``out = clip(x, lb, ub)`` (numpy's order: maximum, then minimum); returns whether
    every entry is finite (NaN passes through the clip, and then returns False)."""
    finite = True
    for i in range(x.shape[0]):
        value = x[i]
        if value < lb[i]:
            value = lb[i]
        if value > ub[i]:
            value = ub[i]
        out[i] = value
        if not math.isfinite(value):
            finite = False
    return finite


@_jit
def _cholesky_solve(L: np.ndarray, b: np.ndarray) -> None:
    """``b <- (L L^T)^-1 b`` in place, for a lower-triangular Cholesky factor ``L``."""
    m = L.shape[0]
    for i in range(m):  # L y = b
        s = b[i]
        for j in range(i):
            s -= L[i, j] * b[j]
        b[i] = s / L[i, i]
    for i in range(m - 1, -1, -1):  # L^T x = y
        s = b[i]
        for j in range(i + 1, m):
            s -= L[j, i] * b[j]
        b[i] = s / L[i, i]


@_jit
def dls_velocity(J: np.ndarray, v: np.ndarray, lam2: float, qd: np.ndarray) -> None:
    """Damped least squares (Eq. 15): ``qd = J^T (J J^T + lambda^2 I)^-1 v``.

    The m x m system is solved by LAPACK's Cholesky factorisation (``np.linalg.cholesky``,
    which raises ``LinAlgError`` if the matrix is not positive definite: only for a
    non-finite J, since lambda > 0).
    """
    A = J @ J.T
    for i in range(A.shape[0]):
        A[i, i] += lam2
    y = v.copy()
    _cholesky_solve(np.linalg.cholesky(A), y)
    qd[:] = J.T @ y


@_jit
def pinv_velocity(
    J: np.ndarray, v: np.ndarray, q0: np.ndarray, min_ratio: float, qd: np.ndarray
) -> bool:
    """Eq. 6 for a well-conditioned, full-row-rank J: ``qd = J^+ v + (I - J^+ J) q0``,
    with ``J^+ = J^T (J J^T)^-1`` (one Cholesky factorisation for both right-hand sides).

    Returns False, leaving ``qd`` unspecified, when the smallest Cholesky pivot is below
    ``min_ratio`` times the largest (the pivots scale like J's singular values): then
    the caller takes the SVD pseudoinverse. Raises ``LinAlgError`` if ``J J^T`` is not
    positive definite (rank deficient). ``q0 = 0`` gives Eq. 7.
    """
    L = np.linalg.cholesky(J @ J.T)
    low, high = np.inf, 0.0
    for i in range(L.shape[0]):
        d = abs(L[i, i])
        low = min(low, d)
        high = max(high, d)
    if not low > min_ratio * high:
        return False
    y = v - J @ q0
    _cholesky_solve(L, y)
    qd[:] = J.T @ y + q0
    return True


@_jit
def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@_jit
def euler_zyx_of_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """ZYX angles ``(z, y, x)`` of a row-major 3x3 rotation (flat, 9 values).

    Same convention as :func:`qpik.rotations.quat2eul` (pitch in [-pi/2, pi/2], ``x = 0``
    at the lock).
    """
    cy = math.hypot(R[0], R[3])
    y = math.atan2(-R[6], cy)
    if cy < 1e-9:
        return math.atan2(-R[1], R[4]), y, 0.0
    return math.atan2(R[3], R[0]), y, math.atan2(R[7], R[8])


@_jit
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


@_jit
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


@_jit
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
    (Eq. 18); ``v_o = L^-1 (L^T omega_d + K_o e_o)`` (Eq. 23), by LAPACK's LU solve.
    Returns False (``v_o`` unset) when ``|det L| < min_det``: the error is 90 degrees or
    more. See :class:`qpik.laws.AngleAxisLaw`.

    Args as :func:`euler_task`, with ``min_det`` the smallest accepted ``|det L|``.
    """
    _position_task(p_d, p, k, twist, e, v)
    R_d = np.empty(9)
    _quat_to_matrix(quat_d, R_d)
    Rd = R_d.reshape(3, 3)
    Re = R.reshape(3, 3)
    M = Rd @ Re.T  # R(theta, r)
    e[3] = 0.5 * (M[2, 1] - M[1, 2])
    e[4] = 0.5 * (M[0, 2] - M[2, 0])
    e[5] = 0.5 * (M[1, 0] - M[0, 1])
    L = -0.5 * (Re @ Rd.T)
    half_trace = 0.5 * (M[0, 0] + M[1, 1] + M[2, 2])
    for i in range(3):
        L[i, i] += half_trace
    if not abs(np.linalg.det(L)) >= min_det:
        return False
    rhs = L.T @ twist[3:6]
    for i in range(3):
        rhs[i] += k[3 + i] * e[3 + i]
    x = np.linalg.solve(L, rhs)
    for i in range(3):
        v[3 + i] = x[i]
    return True


@_jit
def least_squares_qp(
    J: np.ndarray, v: np.ndarray, q0: np.ndarray, diagonal: float, reg: float
) -> tuple[np.ndarray, np.ndarray]:
    """Cost ``(H, c)`` of ``1/2 ||J x - v||^2 + 1/2 lambda^2 ||x||^2 + 1/2 w ||x - q0||^2``
    (Eq. 12 with a secondary objective): ``H = J^T J + (lambda^2 + w) I`` (``diagonal``),
    ``c = -J^T v - w q0`` (``reg = w``). Fresh arrays (a QP backend takes a new H object
    as a new Hessian)."""
    H = J.T @ J
    for i in range(H.shape[0]):
        H[i, i] += diagonal
    c = -(J.T @ v) - reg * q0
    return H, c


@_jit
def jacobian_derivative_inner(J: np.ndarray, A: np.ndarray, g: np.ndarray) -> None:
    """``g_i = <A, dJ/dq_i>`` (sum of elementwise products) for a serial hinge chain.

    With ``J_j = [J_v,j; z_j]``, ``dJ_j/dq_i = [z_i x J_v,j; z_i x z_j]`` for ``i <= j``
    and ``[z_j x J_v,i; 0]`` for ``i > j``; contracted with ``A`` through scalar triple
    products, ``g_i = z_i . sum_{j >= i} (J_v,j x A_v,j + z_j x A_w,j)
    + J_v,i . sum_{j < i} (A_v,j x z_j)``, in O(n). See
    :meth:`qpik.robot.Robot.jacobian_derivative`.
    """
    n = J.shape[1]
    P = np.zeros(3)  # running sum over j >= i, from the last joint down
    for i in range(n - 1, -1, -1):
        jx, jy, jz = J[0, i], J[1, i], J[2, i]
        zx, zy, zz = J[3, i], J[4, i], J[5, i]
        ax, ay, az = A[0, i], A[1, i], A[2, i]
        bx, by, bz = A[3, i], A[4, i], A[5, i]
        P[0] += (jy * az - jz * ay) + (zy * bz - zz * by)
        P[1] += (jz * ax - jx * az) + (zz * bx - zx * bz)
        P[2] += (jx * ay - jy * ax) + (zx * by - zy * bx)
        g[i] = zx * P[0] + zy * P[1] + zz * P[2]
    Q = np.zeros(3)  # running sum over j < i
    for i in range(n):
        g[i] += J[0, i] * Q[0] + J[1, i] * Q[1] + J[2, i] * Q[2]
        ax, ay, az = A[0, i], A[1, i], A[2, i]
        zx, zy, zz = J[3, i], J[4, i], J[5, i]
        Q[0] += ay * zz - az * zy
        Q[1] += az * zx - ax * zz
        Q[2] += ax * zy - ay * zx


@_jit
def manipulability_gradient(J: np.ndarray, g: np.ndarray) -> None:
    """``dw/dq_i = w tr((J J^T)^-1 J H_i^T)``, ``w = sqrt(det(J J^T))`` (Eq. 9-10), into
    ``g``, for a serial hinge chain (``H_i = dJ/dq_i``, see
    :func:`jacobian_derivative_inner`). ``np.linalg.solve`` raises ``LinAlgError`` where
    ``J J^T`` is singular (w = 0)."""
    JJt = J @ J.T
    A = np.linalg.solve(JJt, J)  # (J J^T)^-1 J
    w = math.sqrt(max(np.linalg.det(JJt), 0.0))
    jacobian_derivative_inner(J, A, g)
    for i in range(g.shape[0]):
        g[i] *= w
