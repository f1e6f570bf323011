"""The closed-form resolvers' arithmetic, compiled: DLS (Eq. 15) and the pseudoinverse
(Eq. 6-8) through LAPACK's Cholesky."""

from __future__ import annotations

import numpy as np

from qpik._jit import kernel

__all__ = ["dls_velocity", "pinv_velocity"]


@kernel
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


@kernel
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


@kernel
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
