"""The stack's per-level arithmetic, compiled: one call a level around the QP solve."""

from __future__ import annotations

import numpy as np

from qpik._jit import kernel

__all__ = ["level_setup"]


@kernel
def level_setup(
    A: np.ndarray,
    b: np.ndarray,
    Z: np.ndarray,
    x: np.ndarray,
    cf: np.ndarray,
    lam2: float,
    mu: float,
    rcond: float,
    E: np.ndarray,
    locked: int,
    H: np.ndarray,
    c: np.ndarray,
) -> tuple[int, np.ndarray, np.ndarray]:
    """One level of :mod:`qpik.stack.resolver` (see its docstring for the math).

    With ``A Z = U S V^T`` and ``r`` singular values above ``rcond ||A||_F``: the level's
    directions ``R = Z V_r`` and the ones left ``N = Z V_0``; the closed form's step
    ``cf += R diag(s / (s^2 + lambda^2)) U_r^T (b - A cf)`` (in place); the QP's
    ``H = A^T A + lambda^2 R R^T + mu N N^T + E^T E`` (E: the first ``locked`` rows) and
    ``c = -A^T (b - A x)`` (into the buffers). Returns ``(r, R, N)``.
    """
    n = A.shape[1]
    AZ = A @ Z
    U, S, Vt = np.linalg.svd(AZ, full_matrices=True)
    tol = rcond * np.sqrt(np.sum(A * A))
    r = 0
    for s in S:
        if s > tol:
            r += 1
    V = Vt.T.copy()
    R = Z @ np.ascontiguousarray(V[:, :r])
    N = Z @ np.ascontiguousarray(V[:, r:])
    if r > 0:
        res = b - A @ cf
        y = np.ascontiguousarray(U[:, :r]).T @ res
        for i in range(r):
            y[i] *= S[i] / (S[i] * S[i] + lam2)
        cf += R @ y
    H[:, :] = A.T @ A
    H += lam2 * (R @ R.T)
    H += mu * (N @ N.T)
    if locked > 0:
        Ek = E[:locked]
        H += Ek.T @ Ek
    res = b - A @ x
    g = A.T @ res
    for i in range(n):
        c[i] = -g[i]
    return r, R, N
