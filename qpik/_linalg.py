"""Small dense linear algebra for the kernels (the stack's set-up, the laws, the
measures), compiled: Cholesky factors, triangular solves, a 3 x 3 solve and products
written as loops. On these sizes, a few to a few dozen rows, a BLAS or LAPACK call costs
more than the arithmetic, and numba's ``np.linalg`` costs far more to compile (its
``solve`` alone 4.7 s on the 2-core VM, against 0.3 s for these loops): a first run waits
for it. Under ``NUMBA_DISABLE_JIT`` the products and factors are numpy's."""

from __future__ import annotations

import numpy as np

from qpik._jit import JIT_ENABLED, kernel
from qpik._views import mat

__all__ = [
    "abt",
    "abt_into",
    "atb",
    "atb_into",
    "atv",
    "backward",
    "cholesky",
    "det3",
    "forward",
    "gram_into",
    "lu_solve",
    "solve",
    "solve3",
    "well_conditioned",
]


@kernel
def cholesky(G: np.ndarray, L: np.ndarray) -> bool:
    """``G = L L^T`` into the lower triangle of ``L`` (m x m); False where ``G`` is not
    positive definite (a pivot <= 0 or not finite)."""
    m = G.shape[0]
    for j in range(m):
        s = G[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, m):
            t = G[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@kernel
def forward(L: np.ndarray, B: np.ndarray) -> None:
    """``B <- L^-1 B`` (``L`` lower triangular m x m, ``B`` m x p), in place."""
    m, p = B.shape
    for c in range(p):
        for i in range(m):
            t = B[i, c]
            for k in range(i):
                t -= L[i, k] * B[k, c]
            B[i, c] = t / L[i, i]


@kernel
def backward(L: np.ndarray, y: np.ndarray) -> None:
    """``y <- L^-T y`` (``L`` lower triangular m x m), in place."""
    m = len(y)
    for i in range(m - 1, -1, -1):
        t = y[i]
        for k in range(i + 1, m):
            t -= L[k, i] * y[k]
        y[i] = t / L[i, i]


@kernel
def well_conditioned(G: np.ndarray, L: np.ndarray, floor2: float, x: np.ndarray) -> bool:
    """Cholesky of ``G`` into ``L``, and whether ``lambda_min(G) > floor2`` provably:
    ``lambda_min(G) = 1 / ||G^-1||_2 >= 1 / ||L^-1||_F^2`` (``x``: scratch of at least
    ``len(G)``)."""
    if not cholesky(G, L):
        return False
    m = G.shape[0]  # (x[j:m]: column j of L^-1 below its zeros, by forward substitution)
    total = 0.0
    for j in range(m):
        for i in range(j, m):
            t = 1.0 if i == j else 0.0
            for k in range(j, i):
                t -= L[i, k] * x[k]
            x[i] = t / L[i, i]
            total += x[i] * x[i]
    return bool(total * floor2 < 1.0)


@kernel
def lu_solve(A: np.ndarray, LU: np.ndarray, y: np.ndarray) -> bool:
    """``y <- A^-1 y`` for a square ``A`` (m x m) by Gaussian elimination with partial
    pivoting (LAPACK's ``dgesv``), ``LU`` its scratch; False, ``y`` unspecified, where a
    pivot is zero. Its error grows with ``cond(A)``, not with ``cond(A)^2`` as a solve
    through ``A^T A`` or ``A A^T`` does."""
    m = A.shape[0]
    LU[:] = A
    for k in range(m):
        p = k
        for i in range(k + 1, m):
            if abs(LU[i, k]) > abs(LU[p, k]):
                p = i
        if LU[p, k] == 0.0:
            return False
        if p != k:
            for j in range(m):
                t = LU[k, j]
                LU[k, j] = LU[p, j]
                LU[p, j] = t
            t = y[k]
            y[k] = y[p]
            y[p] = t
        for i in range(k + 1, m):
            f = LU[i, k] / LU[k, k]
            for j in range(k + 1, m):
                LU[i, j] -= f * LU[k, j]
            y[i] -= f * y[k]
    for i in range(m - 1, -1, -1):
        t = y[i]
        for j in range(i + 1, m):
            t -= LU[i, j] * y[j]
        y[i] = t / LU[i, i]
    return True


@kernel
def solve(L: np.ndarray, y: np.ndarray) -> None:
    """``y <- (L L^T)^-1 y``, in place (``y`` contiguous: :func:`forward` on it as one
    column, a view built in place)."""
    forward(L, mat(y, 0, len(y), 1))
    backward(L, y)


@kernel
def det3(A: np.ndarray) -> float:
    """The determinant of a 3 x 3 matrix."""
    return (
        A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
        - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
        + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0])
    )


@kernel
def solve3(A: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
    """``x = A^-1 b`` for a 3 x 3 ``A`` of nonzero determinant (its adjugate over the
    determinant)."""
    d = det3(A)
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2]
    c02 = A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]
    c10 = A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]
    c11 = A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]
    c12 = A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2]
    c20 = A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]
    c21 = A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1]
    c22 = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    b0, b1, b2 = b[0], b[1], b[2]
    x[0] = (c00 * b0 + c01 * b1 + c02 * b2) / d
    x[1] = (c10 * b0 + c11 * b1 + c12 * b2) / d
    x[2] = (c20 * b0 + c21 * b1 + c22 * b2) / d


@kernel
def abt_into(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """``out = A B^T`` (no allocation)."""
    p, n = A.shape
    q = B.shape[0]
    for i in range(p):
        for j in range(q):
            t = 0.0
            for k in range(n):
                t += A[i, k] * B[j, k]
            out[i, j] = t


@kernel
def gram_into(A: np.ndarray, out: np.ndarray) -> None:
    """``out = A A^T`` (no allocation): the lower triangle computed, mirrored (the same
    bits as :func:`abt_into` ``(A, A, out)``, in half its products)."""
    p, n = A.shape
    for i in range(p):
        for j in range(i + 1):
            t = 0.0
            for k in range(n):
                t += A[i, k] * A[j, k]
            out[i, j] = t
            out[j, i] = t


@kernel
def atb_into(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """``out = A^T B`` (no allocation)."""
    m, p = A.shape
    q = B.shape[1]
    out[:] = 0.0
    for k in range(m):
        for i in range(p):
            a = A[k, i]
            if a != 0.0:
                for j in range(q):
                    out[i, j] += a * B[k, j]


@kernel
def abt(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A B^T``, a new array (loops: on these sizes a BLAS call costs more than the
    arithmetic)."""
    out = np.empty((A.shape[0], B.shape[0]))
    abt_into(A, B, out)
    return out


@kernel
def atb(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A^T B``, a new array."""
    out = np.empty((A.shape[1], B.shape[1]))
    atb_into(A, B, out)
    return out


@kernel
def atv(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``A^T v``."""
    m, p = A.shape
    out = np.zeros(p)
    for k in range(m):
        for i in range(p):
            out[i] += A[k, i] * v[k]
    return out


if not JIT_ENABLED:  # pure-Python mode: numpy's products (the loops are for numba)

    def abt(A: np.ndarray, B: np.ndarray) -> np.ndarray:
        return A @ B.T

    def atb(A: np.ndarray, B: np.ndarray) -> np.ndarray:
        return A.T @ B

    def atv(A: np.ndarray, v: np.ndarray) -> np.ndarray:
        return A.T @ v

    def atb_into(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
        out[:] = A.T @ B

    def abt_into(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
        out[:] = A @ B.T

    def gram_into(A: np.ndarray, out: np.ndarray) -> None:
        out[:] = A @ A.T

    def cholesky(G: np.ndarray, L: np.ndarray) -> bool:
        try:
            L[:] = np.linalg.cholesky(G)
        except np.linalg.LinAlgError:
            return False
        return True

    def forward(L: np.ndarray, B: np.ndarray) -> None:
        B[:] = np.linalg.solve(L, B)

    def backward(L: np.ndarray, y: np.ndarray) -> None:
        y[:] = np.linalg.solve(L.T, y)
