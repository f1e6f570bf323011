"""The stack's set-up, compiled: every level's factorisation, closed form and QP data in
one call (one level's QP from there: :mod:`qpik.stack._level_qp`)."""

from __future__ import annotations

import numpy as np

from qpik._jit import kernel
from qpik._linalg import (
    abt_into,
    atb_into,
    atv,
    cholesky,
    forward,
    gram_into,
    lu_solve,
    solve,
    well_conditioned,
)
from qpik._views import mat

__all__ = [
    "rows_finite",
    "stack_setup",
    "work_size",
]

#: A level takes the Cholesky path where its smallest singular value is provably above
#: this fraction of ``||A_k||_F`` (far above ``rcond``: the SVD path decides every rank
#: near the threshold, and the Cholesky rows stay orthonormal to ~1e-10).
FAST_SIGMA = 1e-3


def work_size(rows: int, n: int) -> int:
    """The floats of :func:`stack_setup`'s scratch ``work`` for ``rows`` stacked rows of
    ``n`` joints (and, after them, one n x n for :func:`~qpik.stack._levels.solve_levels`)."""
    return 8 * n * n + 2 * rows * n + rows + 2 * n


@kernel
def rows_finite(A: np.ndarray, b: np.ndarray) -> bool:
    """Whether every entry of the rows ``A`` and their right side ``b`` is finite."""
    for i in range(A.shape[0]):
        if not np.isfinite(b[i]):
            return False
        for j in range(A.shape[1]):
            if not np.isfinite(A[i, j]):
                return False
    return True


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
    work: np.ndarray,
    cf_only: bool,
) -> int:
    """All levels of :mod:`qpik.stack.resolver` but their QP solves (see its docstring);
    with ``cf_only``, the closed form's figures alone (those of the whole set-up, to the
    bit): the last level writes its rank and the closed form, no QP matrix and no basis.

    Level k's rows are ``A_k = A[starts[k]:starts[k + 1]]``, ``b_k = b[...]``. ``P`` is the
    projector on the directions the levels above leave free (``P0``: the joints not
    frozen, ``free0`` of them), ``f`` their count, ``E`` (``locked[k]`` rows, ``locked0``
    frozen joints first) an orthonormal basis of the rest. The level's own directions are
    the row space of ``A_k P``, of rank ``r``: ``P_R`` projects on it, ``P_N = P - P_R``.
    The closed form ``cf += (A_k P)^#lambda_k (b_k - A_k cf)`` (from ``cf = 0``);
    ``H[k] = A_k^T A_k + lambda_k^2 P_R + mu P_N + E^T E`` (``lambda_k^2 P_N`` for a damped
    level: its damping on every free direction, the one task's DLS QP), ``PN[k] = P_N``,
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
      ``P_R = P``, and ``B^#lambda = (B^T B + lambda^2 P + c E^T E)^-1 B^T`` (a square
      ``A_k``, undamped with every joint free, by LU on ``A_k`` itself: ``A_k^-1``, as
      the ``inverse`` resolver's ``dgesv``, to ``cond(A_k)`` of rounding, not its square);
    * else the SVD ``B = U S V^T``: ``r`` singular values above ``rcond ||A_k||_F``,
      ``P_R = V_r V_r^T``, ``B^#lambda = V_r diag(s / (s^2 + lambda^2)) U_r^T``.

    Outputs (few arguments: each costs its dispatch): ``mats = [H, PN, M]`` (3 x L x n x
    n), ``g`` (L x n), ``counts = [ranks, nulls, locked]`` (3 x L), ``cf`` (n,); ``work``
    the scratch (:func:`work_size` floats: nothing is allocated but on the SVD path). Returns
    the number of levels set up (fewer than all when no free direction is left), or -1
    when a row is not finite (then nothing is set up).
    """
    H, PN, M = mats[0], mats[1], mats[2]
    ranks, nulls, locked = counts[0], counts[1], counts[2]
    cf[:] = 0.0
    n = A.shape[1]
    if not rows_finite(A, b):
        return -1
    levels = len(starts) - 1
    # Scratch for every level (views of the first m x n, m x m or n x n entries of work).
    nn, rows = n * n, A.shape[0]
    P = mat(work, 0, n, n)
    P[:] = P0
    EtE = mat(work, nn, n, n)  # E^T E of the rows locked so far
    PRs = mat(work, 2 * nn, n, n)  # a level's P_R, where it is not P
    Gs, Ls = work[3 * nn : 4 * nn], work[4 * nn : 5 * nn]
    L2s, G2s = work[5 * nn : 6 * nn], work[6 * nn : 7 * nn]
    at = 7 * nn
    Bs, Rs = work[at : at + rows * n], work[at + rows * n : at + 2 * rows * n]
    at += 2 * rows * n
    ress, ys, xs = work[at : at + rows], work[at + rows : at + rows + n], work[at + rows + n :]
    xs = xs[:n]
    f = free0
    nl = locked0
    for k in range(levels):
        locked[k] = nl
        if f == 0:
            return k
        Ak = A[starts[k] : starts[k + 1]]
        bk = b[starts[k] : starts[k + 1]]
        m = Ak.shape[0]
        B = mat(Bs, 0, m, n)  # A_k P (P symmetric; I when all free)
        if f == n:
            B[:] = Ak
        else:
            abt_into(Ak, P, B)
        norm2 = 0.0
        res = ress[:m]  # b_k - A_k cf
        res[:] = bk
        for i in range(m):
            t = 0.0
            for j in range(n):
                a = Ak[i, j]
                norm2 += a * a
                t += a * cf[j]
            res[i] -= t
        floor2 = FAST_SIGMA * FAST_SIGMA * norm2
        last = cf_only and k == levels - 1  # (then nothing below reads its matrices)
        if not last or (m >= f and f < n):
            atb_into(E[:nl], E[:nl], EtE)
        Mk = M[k]
        if not last or m >= f:
            atb_into(Ak, Ak, Mk)
        r = -1
        PR = P  # (set below on every path)
        if m < f:
            G = mat(Gs, 0, m, m)
            gram_into(B, G)
            L = mat(Ls, 0, m, m)
            if well_conditioned(G, L, floor2, xs):
                r = m
                if not last:
                    Rt = mat(Rs, 0, m, n)
                    Rt[:] = B
                    forward(L, Rt)  # orthonormal rows spanning the level's directions ...
                    L2, G2 = mat(L2s, 0, m, m), mat(G2s, 0, m, m)
                    gram_into(Rt, G2)
                    cholesky(G2, L2)  # ... to the last bits: once more (CholeskyQR2)
                    forward(L2, Rt)
                    PR = PRs
                    atb_into(Rt, Rt, PR)
                    E[nl : nl + m] = Rt
                if lam2[k] > 0.0:
                    for i in range(m):
                        G[i, i] += lam2[k]
                    cholesky(G, L)
                solve(L, res)
                for i in range(m):  # cf += B^T res
                    for j in range(n):
                        cf[j] += B[i, j] * res[i]
        else:
            K = mat(Gs, 0, n, n)  # B^T B + c E^T E (E^T E scaled: its locked directions
            if f == n:  # pass the test)
                K[:] = Mk
            else:
                atb_into(B, B, K)
                for i in range(n):
                    for j in range(n):
                        K[i, j] += norm2 * EtE[i, j]
            L = mat(Ls, 0, n, n)
            if well_conditioned(K, L, floor2, xs):
                r = f
                PR = P
                if lam2[k] > 0.0:  # (the E^T E block's scale leaves y in range(P) alone)
                    for i in range(n):
                        for j in range(n):
                            K[i, j] += lam2[k] * P[i, j]
                    cholesky(K, L)
                y = ys
                square = f == n and m == n and lam2[k] == 0.0
                if square:  # A_k itself: an error of cond(A_k), not of cond(A_k)^2
                    y[:] = res
                    square = lu_solve(Ak, mat(L2s, 0, n, n), y)
                if not square:
                    y[:] = 0.0  # B^T res
                    for i in range(m):
                        for j in range(n):
                            y[j] += B[i, j] * res[i]
                    solve(L, y)
                for j in range(n):
                    cf[j] += y[j]
        if r < 0:  # near a rank loss: the SVD decides
            U, S, Vt = np.linalg.svd(B, full_matrices=True)
            tol = rcond * np.sqrt(norm2)
            r = 0
            for s in S:
                if s > tol and r < f:
                    r += 1
            Rt = np.ascontiguousarray(Vt[:r])
            PR = PRs
            atb_into(Rt, Rt, PR)
            if r > 0:
                y = atv(np.ascontiguousarray(U[:, :r]), res)  # (C order: one compiled atv)
                for i in range(r):
                    y[i] *= S[i] / (S[i] * S[i] + lam2[k])
                cf += atv(Rt, y)
            E[nl : nl + r] = Rt
        ranks[k] = r
        nulls[k] = f - r
        if last:
            return levels
        gk, Pn, Hk, lam = g[k], PN[k], H[k], lam2[k]
        gk[:] = 0.0
        for i in range(m):
            for j in range(n):
                gk[j] += Ak[i, j] * bk[i]
        for i in range(n):
            for j in range(n):
                pn = P[i, j] - PR[i, j]
                Pn[i, j] = pn
                Hk[i, j] = Mk[i, j] + lam * PR[i, j] + (lam if lam > 0.0 else mu) * pn + EtE[i, j]
        nl += r  # (the m > f path writes no rows: no free direction is left after it)
        f -= r
        P = Pn
    return levels
