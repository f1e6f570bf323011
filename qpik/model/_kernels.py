"""The model's compiled derivatives: <A, dJ/dq> and the manipulability gradient
(Eq. 9-10)."""

from __future__ import annotations

import numpy as np

from qpik._jit import kernel
from qpik._linalg import cholesky, gram_into, solve
from qpik._views import mat

__all__ = ["jacobian_derivative_inner", "manipulability_gradient"]


@kernel
def jacobian_derivative_inner(J: np.ndarray, A: np.ndarray, g: np.ndarray) -> None:
    """``g_i = <A, dJ/dq_i>`` (sum of elementwise products) for a serial hinge chain.

    With ``J_j = [J_v,j; z_j]``, ``dJ_j/dq_i = [z_i x J_v,j; z_i x z_j]`` for ``i <= j``
    and ``[z_j x J_v,i; 0]`` for ``i > j``; contracted with ``A`` through scalar triple
    products, ``g_i = z_i . sum_{j >= i} (J_v,j x A_v,j + z_j x A_w,j)
    + J_v,i . sum_{j < i} (A_v,j x z_j)``, in O(n). See
    :func:`qpik.model.jacobian_derivative.jacobian_derivative`. ``J`` and ``A`` must be the
    whole 6 x n geometric Jacobian's shape (the rows are read unchecked otherwise).
    """
    if J.shape[0] != 6 or A.shape[0] != 6 or A.shape[1] != J.shape[1]:
        raise ValueError("jacobian_derivative_inner: J and A must be 6 x n")
    n = J.shape[1]
    p0 = p1 = p2 = 0.0  # running sum over j >= i, from the last joint down
    for i in range(n - 1, -1, -1):
        jx, jy, jz = J[0, i], J[1, i], J[2, i]
        zx, zy, zz = J[3, i], J[4, i], J[5, i]
        ax, ay, az = A[0, i], A[1, i], A[2, i]
        bx, by, bz = A[3, i], A[4, i], A[5, i]
        p0 += (jy * az - jz * ay) + (zy * bz - zz * by)
        p1 += (jz * ax - jx * az) + (zz * bx - zx * bz)
        p2 += (jx * ay - jy * ax) + (zx * by - zy * bx)
        g[i] = zx * p0 + zy * p1 + zz * p2
    q0 = q1 = q2 = 0.0  # running sum over j < i
    for i in range(n):
        g[i] += J[0, i] * q0 + J[1, i] * q1 + J[2, i] * q2
        ax, ay, az = A[0, i], A[1, i], A[2, i]
        zx, zy, zz = J[3, i], J[4, i], J[5, i]
        q0 += ay * zz - az * zy
        q1 += az * zx - ax * zz
        q2 += ax * zy - ay * zx


@kernel
def manipulability_gradient(J: np.ndarray, g: np.ndarray) -> None:
    """``dw/dq_i`` of ``w = sqrt(det(J J^T))`` (Eq. 9-10) into ``g``, for a serial hinge
    chain (``H_i = dJ/dq_i``, see :func:`jacobian_derivative_inner`).

    With ``J = U S V^T``, ``dw/dq_i = sum_k (prod_{j != k} sigma_j) u_k^T H_i v_k``
    ``= w tr((J J^T)^-1 J H_i^T)``. Away from singularities (``w >= 1e-3``) it is
    computed in the second form (a Cholesky solve); near and at them in the first (an SVD),
    which stays finite at ``w = 0``: there it is the gradient of the vanishing singular
    value times the others, the direction that leaves the singularity."""
    rows, n = J.shape
    work = np.empty(2 * rows * rows + rows * n + rows)  # (the one allocation: J J^T, L, A, y)
    JJt, L = mat(work, 0, rows, rows), mat(work, rows * rows, rows, rows)
    w = 0.0
    gram_into(J, JJt)
    if cholesky(JJt, L):  # det(J J^T) = prod(diag L)^2
        w = 1.0
        for i in range(rows):
            w *= L[i, i]
    if w >= 1e-3:
        A = mat(work, 2 * rows * rows, rows, n)  # (J J^T)^-1 J, column by column
        y = work[2 * rows * rows + rows * n :]
        for j in range(n):
            for i in range(rows):
                y[i] = J[i, j]
            solve(L, y)
            for i in range(rows):
                A[i, j] = y[i]
        jacobian_derivative_inner(J, A, g)
        for i in range(g.shape[0]):
            g[i] *= w
        return
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    m = sv.shape[0]
    c = np.ones(m)
    for k in range(m):
        for j in range(m):
            if j != k:
                c[k] *= sv[j]
    A = (U * c) @ Vt
    jacobian_derivative_inner(J, A, g)
