"""The stack's arithmetic, compiled: every level's SVD, closed form and QP data in one call,
and the active-bound test of a level's step."""

from __future__ import annotations

import numpy as np

from qpik._jit import kernel

__all__ = ["any_active", "stack_setup"]


@kernel
def stack_setup(
    A: np.ndarray,
    b: np.ndarray,
    starts: np.ndarray,
    lam2: np.ndarray,
    mu: float,
    rcond: float,
    Z0: np.ndarray,
    E: np.ndarray,
    locked0: int,
    cf: np.ndarray,
    H: np.ndarray,
    PN: np.ndarray,
    M: np.ndarray,
    g: np.ndarray,
    ranks: np.ndarray,
    nulls: np.ndarray,
    locked: np.ndarray,
) -> int:
    """All levels of :mod:`qpik.stack.resolver` but their QP solves (see its docstring).

    Level k's rows are ``A[starts[k]:starts[k + 1]]``, ``b[...]``. With ``Z`` the free
    directions (``Z0`` first) and ``A_k Z = U S V^T`` (``r`` singular values above
    ``rcond ||A_k||_F``): ``R = Z V_r``, ``N = Z V_0``; the closed form
    ``cf += R diag(s / (s^2 + lambda_k^2)) U_r^T (b_k - A_k cf)`` (``cf`` zero on entry);
    ``H[k] = A_k^T A_k + lambda_k^2 R R^T + mu N N^T + E^T E`` over the rows of ``E``
    locked before level k (``locked[k]`` of them, ``locked0`` frozen joints first);
    ``PN[k] = N N^T`` (``nulls[k]`` columns of N); ``M[k] = A_k^T A_k`` and ``g[k] = A_k^T b_k``, so that the QP's
    linear term at ``x`` is ``M[k] x - g[k]``; then ``R^T`` joins ``E``. Returns the
    number of levels set up (fewer than all when no free direction is left), or -1 when
    a row is not finite (then nothing is set up).
    """
    n = A.shape[1]
    for i in range(A.shape[0]):
        if not np.isfinite(b[i]):
            return -1
        for j in range(n):
            if not np.isfinite(A[i, j]):
                return -1
    levels = len(starts) - 1
    Z = Z0.copy()
    nl = locked0
    for k in range(levels):
        locked[k] = nl
        if Z.shape[1] == 0:
            return k
        Ak = A[starts[k] : starts[k + 1]]
        bk = b[starts[k] : starts[k + 1]]
        AZ = Ak @ Z
        U, S, Vt = np.linalg.svd(AZ, full_matrices=True)
        tol = rcond * np.sqrt(np.sum(Ak * Ak))
        r = 0
        for s in S:
            if s > tol:
                r += 1
        ranks[k] = r
        nulls[k] = Z.shape[1] - r
        V = np.ascontiguousarray(Vt.T)
        R = Z @ np.ascontiguousarray(V[:, :r])
        N = Z @ np.ascontiguousarray(V[:, r:])
        if r > 0:
            res = bk - Ak @ cf
            y = np.ascontiguousarray(U[:, :r]).T @ res
            for i in range(r):
                y[i] *= S[i] / (S[i] * S[i] + lam2[k])
            cf += R @ y
        Mk = Ak.T @ Ak
        M[k] = Mk
        g[k] = Ak.T @ bk
        Pn = N @ N.T
        PN[k] = Pn
        Hk = Mk + lam2[k] * (R @ R.T) + mu * Pn
        if nl > 0:
            El = E[:nl]
            Hk += El.T @ El
        H[k] = Hk
        for i in range(r):
            for j in range(n):
                E[nl + i, j] = R[j, i]
        nl += r
        Z = N
    return levels


@kernel
def any_active(
    step: np.ndarray, lbd: np.ndarray, ubd: np.ndarray, free: np.ndarray, tol: float
) -> bool:
    """Whether a free joint's ``step`` lies within ``tol`` of its bound ``[lbd, ubd]``."""
    for i in range(len(step)):
        if free[i] and (step[i] <= lbd[i] + tol or step[i] >= ubd[i] - tol):
            return True
    return False
