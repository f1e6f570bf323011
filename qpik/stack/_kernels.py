"""The stack's arithmetic, compiled: every level's factorisation, closed form and QP data
in one call, and the active-bound test of a level's step."""

from __future__ import annotations

import numpy as np

from qpik._jit import JIT_ENABLED, kernel

__all__ = ["advance", "any_active", "level_data", "stack_setup"]

#: A level takes the Cholesky path where its smallest singular value is provably above
#: this fraction of ``||A_k||_F`` (far above ``rcond``: the SVD path decides every rank
#: near the threshold, and the Cholesky rows stay orthonormal to ~1e-10).
FAST_SIGMA = 1e-3


@kernel
def _cholesky(G: np.ndarray, L: np.ndarray) -> bool:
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
def _forward(L: np.ndarray, B: np.ndarray) -> None:
    """``B <- L^-1 B`` (``L`` lower triangular m x m, ``B`` m x p), in place."""
    m, p = B.shape
    for c in range(p):
        for i in range(m):
            t = B[i, c]
            for k in range(i):
                t -= L[i, k] * B[k, c]
            B[i, c] = t / L[i, i]


@kernel
def _backward(L: np.ndarray, y: np.ndarray) -> None:
    """``y <- L^-T y`` (``L`` lower triangular m x m), in place."""
    m = len(y)
    for i in range(m - 1, -1, -1):
        t = y[i]
        for k in range(i + 1, m):
            t -= L[k, i] * y[k]
        y[i] = t / L[i, i]


@kernel
def _well_conditioned(G: np.ndarray, L: np.ndarray, floor2: float) -> bool:
    """Cholesky of ``G`` into ``L``, and whether ``lambda_min(G) > floor2`` provably:
    ``lambda_min(G) = 1 / ||G^-1||_2 >= 1 / ||L^-1||_F^2``."""
    if not _cholesky(G, L):
        return False
    m = G.shape[0]
    Li = np.eye(m)
    _forward(L, Li)
    return bool(np.sum(Li * Li) * floor2 < 1.0)


@kernel
def _solve(L: np.ndarray, y: np.ndarray) -> None:
    """``y <- (L L^T)^-1 y``, in place."""
    _forward(L, y.reshape((len(y), 1)))
    _backward(L, y)


@kernel
def _abt(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A B^T`` (loops: on these sizes a BLAS call costs more than the arithmetic)."""
    p, n = A.shape
    q = B.shape[0]
    out = np.empty((p, q))
    for i in range(p):
        for j in range(q):
            t = 0.0
            for k in range(n):
                t += A[i, k] * B[j, k]
            out[i, j] = t
    return out


@kernel
def _atb(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A^T B``."""
    m, p = A.shape
    q = B.shape[1]
    out = np.zeros((p, q))
    for k in range(m):
        for i in range(p):
            a = A[k, i]
            if a != 0.0:
                for j in range(q):
                    out[i, j] += a * B[k, j]
    return out


@kernel
def _atb_into(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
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
def _atv(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``A^T v``."""
    m, p = A.shape
    out = np.zeros(p)
    for k in range(m):
        for i in range(p):
            out[i] += A[k, i] * v[k]
    return out


if not JIT_ENABLED:  # pure-Python mode: numpy's products (the loops are for numba)

    def _abt(A: np.ndarray, B: np.ndarray) -> np.ndarray:
        return A @ B.T

    def _atb(A: np.ndarray, B: np.ndarray) -> np.ndarray:
        return A.T @ B

    def _atv(A: np.ndarray, v: np.ndarray) -> np.ndarray:
        return A.T @ v

    def _atb_into(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
        out[:] = A.T @ B

    def _cholesky(G: np.ndarray, L: np.ndarray) -> bool:
        try:
            L[:] = np.linalg.cholesky(G)
        except np.linalg.LinAlgError:
            return False
        return True

    def _forward(L: np.ndarray, B: np.ndarray) -> None:
        B[:] = np.linalg.solve(L, B)

    def _backward(L: np.ndarray, y: np.ndarray) -> None:
        y[:] = np.linalg.solve(L.T, y)


@kernel
def stack_setup(
    A: np.ndarray,
    b: np.ndarray,
    starts: np.ndarray,
    lam2: np.ndarray,
    mu: float,
    rcond: float,
    P0: np.ndarray,
    free0: int,
    E: np.ndarray,
    locked0: int,
    cf: np.ndarray,
    mats: np.ndarray,
    g: np.ndarray,
    counts: np.ndarray,
) -> int:
    """All levels of :mod:`qpik.stack.resolver` but their QP solves (see its docstring).

    Level k's rows are ``A_k = A[starts[k]:starts[k + 1]]``, ``b_k = b[...]``. ``P`` is the
    projector on the directions the levels above leave free (``P0``: the joints not
    frozen, ``free0`` of them), ``f`` their count, ``E`` (``locked[k]`` rows, ``locked0``
    frozen joints first) an orthonormal basis of the rest. The level's own directions are
    the row space of ``A_k P``, of rank ``r``: ``P_R`` projects on it, ``P_N = P - P_R``.
    The closed form ``cf += (A_k P)^#lambda_k (b_k - A_k cf)`` (from ``cf = 0``);
    ``H[k] = A_k^T A_k + lambda_k^2 P_R + mu P_N + E^T E``, ``PN[k] = P_N``,
    ``M[k] = A_k^T A_k`` and ``g[k] = A_k^T b_k`` (the QP's linear term at ``x`` is
    ``M[k] x - g[k]``); then an orthonormal basis of the level's directions joins ``E``,
    and ``P <- P_N``.

    Three ways to the same figures (``B = A_k P``, ``m`` rows):

    * ``m < f`` and ``B`` of full row rank, well conditioned (``sigma_min >``
      :data:`FAST_SIGMA` ``||A_k||_F``, proved by the Cholesky factor ``B B^T = L L^T``):
      ``L^-1 B``, orthonormalised once more (CholeskyQR2, as exact as the SVD's ``V``:
      ``P_N``'s error is amplified by ``1 / sigma_min^2`` in the QP), is the basis,
      ``r = m``, and
      ``B^#lambda = B^T (B B^T + lambda^2 I)^-1``;
    * ``m >= f`` and ``B`` of rank ``f``, well conditioned (``B^T B + c E^T E = L L^T``,
      ``c = ||A_k||_F^2``): the level takes every free direction, ``r = f``,
      ``P_R = P``, and ``B^#lambda = (B^T B + lambda^2 P + c E^T E)^-1 B^T``;
    * else the SVD ``B = U S V^T``: ``r`` singular values above ``rcond ||A_k||_F``,
      ``P_R = V_r V_r^T``, ``B^#lambda = V_r diag(s / (s^2 + lambda^2)) U_r^T``.

    Outputs (few arguments: each costs its dispatch): ``mats = [H, PN, M]`` (3 x L x n x
    n), ``g`` (L x n), ``counts = [ranks, nulls, locked]`` (3 x L), ``cf`` (n,). Returns
    the number of levels set up (fewer than all when no free direction is left), or -1
    when a row is not finite (then nothing is set up).
    """
    H, PN, M = mats[0], mats[1], mats[2]
    ranks, nulls, locked = counts[0], counts[1], counts[2]
    cf[:] = 0.0
    n = A.shape[1]
    for i in range(A.shape[0]):
        if not np.isfinite(b[i]):
            return -1
        for j in range(n):
            if not np.isfinite(A[i, j]):
                return -1
    levels = len(starts) - 1
    P = P0.copy()
    EtE = np.empty((n, n))  # E^T E of the rows locked so far
    PRs = np.empty((n, n))  # a level's P_R, where it is not P
    f = free0
    nl = locked0
    for k in range(levels):
        locked[k] = nl
        if f == 0:
            return k
        Ak = A[starts[k] : starts[k + 1]]
        bk = b[starts[k] : starts[k + 1]]
        m = Ak.shape[0]
        B = Ak.copy() if f == n else _abt(Ak, P)  # A_k P (P symmetric; I when all free)
        norm2 = 0.0
        res = bk.copy()  # b_k - A_k cf
        for i in range(m):
            t = 0.0
            for j in range(n):
                a = Ak[i, j]
                norm2 += a * a
                t += a * cf[j]
            res[i] -= t
        floor2 = FAST_SIGMA * FAST_SIGMA * norm2
        _atb_into(E[:nl], E[:nl], EtE)
        Mk = M[k]
        _atb_into(Ak, Ak, Mk)
        r = -1
        PR = P  # (set below on every path)
        if m < f:
            G = _abt(B, B)
            L = np.zeros((m, m))
            if _well_conditioned(G, L, floor2):
                r = m
                Rt = B.copy()
                _forward(L, Rt)  # orthonormal rows spanning the level's directions ...
                L2 = np.zeros((m, m))
                _cholesky(_abt(Rt, Rt), L2)  # ... to the last bits: once more (CholeskyQR2)
                _forward(L2, Rt)
                PR = PRs
                _atb_into(Rt, Rt, PR)
                if lam2[k] > 0.0:
                    for i in range(m):
                        G[i, i] += lam2[k]
                    _cholesky(G, L)
                _solve(L, res)
                cf += _atv(B, res)
                E[nl : nl + m] = Rt
        else:
            K = Mk.copy() if f == n else _atb(B, B) + norm2 * EtE  # (E^T E scaled: its
            # locked directions pass the test)
            L = np.zeros((n, n))
            if _well_conditioned(K, L, floor2):
                r = f
                PR = P
                if lam2[k] > 0.0:  # (the E^T E block's scale leaves y in range(P) alone)
                    K += lam2[k] * P
                    _cholesky(K, L)
                y = _atv(B, res)
                _solve(L, y)
                cf += y
        if r < 0:  # near a rank loss: the SVD decides
            U, S, Vt = np.linalg.svd(B, full_matrices=True)
            tol = rcond * np.sqrt(norm2)
            r = 0
            for s in S:
                if s > tol and r < f:
                    r += 1
            Rt = np.ascontiguousarray(Vt[:r])
            PR = PRs
            _atb_into(Rt, Rt, PR)
            if r > 0:
                y = _atv(U[:, :r], res)
                for i in range(r):
                    y[i] *= S[i] / (S[i] * S[i] + lam2[k])
                cf += _atv(Rt, y)
            E[nl : nl + r] = Rt
        ranks[k] = r
        nulls[k] = f - r
        gk, Pn, Hk, lam = g[k], PN[k], H[k], lam2[k]
        gk[:] = 0.0
        for i in range(m):
            for j in range(n):
                gk[j] += Ak[i, j] * bk[i]
        for i in range(n):
            for j in range(n):
                pn = P[i, j] - PR[i, j]
                Pn[i, j] = pn
                Hk[i, j] = Mk[i, j] + lam * PR[i, j] + mu * pn + EtE[i, j]
        nl += r  # (the m > f path writes no rows: no free direction is left after it)
        f -= r
        P = Pn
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


@kernel
def level_data(
    Hk: np.ndarray,
    Mk: np.ndarray,
    gk: np.ndarray,
    x: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    E: np.ndarray,
    rows: int,
    H: np.ndarray,
    f: np.ndarray,
    bounds: np.ndarray,
    Aeq: np.ndarray,
) -> None:
    """One level's QP over the step ``d`` at the solution so far ``x``, into a solver's
    buffers: ``H = Hk``, ``f = Mk x - gk``, ``bounds = [lb - x; ub - x]`` (its first
    ``len(x)`` columns) and the first ``rows`` rows of ``E`` into ``Aeq``."""
    n = len(x)
    for i in range(n):
        t = -gk[i]
        for j in range(n):
            H[i, j] = Hk[i, j]
            t += Mk[i, j] * x[j]
        f[i] = t
        bounds[0, i] = lb[i] - x[i]
        bounds[1, i] = ub[i] - x[i]
    for i in range(rows):
        for j in range(n):
            Aeq[i, j] = E[i, j]


@kernel
def advance(x: np.ndarray, step: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> bool:
    """``x <- clip(x + step, lb, ub)`` (the solver's last ~1e-10 into the box); False, and
    ``x`` untouched, where ``x + step`` is not finite (so ``x`` stays finite)."""
    for i in range(len(x)):
        if not np.isfinite(x[i] + step[i]):
            return False
    for i in range(len(x)):
        value = x[i] + step[i]
        if value < lb[i]:
            value = lb[i]
        if value > ub[i]:
            value = ub[i]
        x[i] = value
    return True
