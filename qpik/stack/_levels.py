"""The stack's whole solve in one compiled call: the set-up of every level and each
level's QP by DAQP, with no Python between them (see :class:`~qpik.stack.spaces.LevelSpaces`).

The arithmetic is the Python loop's own, kernel for kernel: :func:`stack_setup`, then for
each level either its equality form (a strict level, :func:`strict_form`) or its
least-squares form (:func:`~qpik.stack._level_qp.level_qp`: its data into the level's DAQP
workspace, DAQP's two calls
(:func:`~qpik.resolvers.qp.backends._daqp_call.daqp_solve_at`), :func:`any_active`, the
second solve with the small ``mu`` where a bound is active), and :func:`advance`.
"""

from __future__ import annotations

import numpy as np

from qpik._jit import NO, YES, kernel, not_literal
from qpik._linalg import cholesky, gram_into, lu_solve, solve, well_conditioned
from qpik._views import mat
from qpik.resolvers.qp.backends.daqp_api import UPDATE_BOUNDS, UPDATE_COST_LINEAR, UPDATE_M
from qpik.stack._kernels import FAST_SIGMA, rows_finite, stack_setup
from qpik.stack._level_qp import (
    MASK_LOCKED,
    advance,
    any_active,
    daqp_solved,
    equality_data,
    level_qp,
    shifted_hessian,
)
from qpik.stack.spaces import space_parts

__all__ = [
    "LEVEL_FAILED",
    "LEVEL_IDLE",
    "LEVEL_LIMITED",
    "LEVEL_OK",
    "NON_FINITE",
    "RELAX_MU",
    "SOLVED_ALONE",
    "solve_levels",
    "strict_form",
]

#: Level statuses (the indices of :data:`qpik.stack.level.LEVEL_STATUS`).
LEVEL_OK, LEVEL_LIMITED, LEVEL_IDLE, LEVEL_FAILED = 0, 1, 2, 3
#: :func:`solve_levels`' return when a row is not finite (nothing solved).
NON_FINITE = -2
#: ... and when its one level, strict with every joint free, was solved by its equality
#: form alone, without :func:`stack_setup` (the closed form, the twin, not computed: the
#: resolver computes it when asked, from the same rows). The one-call step of a closed
#: form returns it too, where every level has the rank of its rows (nothing left to check).
SOLVED_ALONE = -5
#: A ``daqp_update_ldp`` mask (as :data:`~qpik.stack._level_qp.MASK`): all but the Hessian,
#: where the workspace's ``H`` is the one of its last update (the lone strict level's
#: ``I``, step after step: DAQP's Cholesky of it is kept); no rows.
_MASK_KEPT = not_literal(UPDATE_COST_LINEAR | UPDATE_BOUNDS | UPDATE_M)
_NO_ROWS = not_literal(0)
#: The regularisation ``mu ||d||^2`` of a strict level's first stage, where its equality
#: form is infeasible in the box (the nearest task velocity the box allows).
RELAX_MU = 1e-9


@kernel
def strict_form(lam2: float, rank: int, rows: int) -> bool:
    """Whether a level takes the equality form: undamped and of full row rank (its rows
    independent in the directions the levels above leave free), so that ``A_k d = r``
    has solutions and the strict level is exactly that equality, as the one task's
    strict QP (Eq. 6, 7) has it."""
    return lam2 == 0.0 and rank == rows


@kernel
def _identity_and_zero(H: np.ndarray, f: np.ndarray) -> bool:
    """Whether ``H = I`` and ``f = 0`` exactly (every writer of a workspace updates DAQP
    with its Hessian, so then DAQP's last Hessian update was of this ``I``)."""
    n = len(f)
    for i in range(n):
        if f[i] != 0.0:
            return False
        for j in range(n):
            if H[i, j] != (1.0 if i == j else 0.0):
                return False
    return True


@kernel
def _equality(
    Ak: np.ndarray,
    bk: np.ndarray,
    x: np.ndarray,
    d1: np.ndarray,
    relaxed: bool,
    lb: np.ndarray,
    ub: np.ndarray,
    E: np.ndarray,
    locked: int,
    space: np.ndarray,
    address: np.ndarray,
    free: np.ndarray,
    tol: float,
    work: np.ndarray,
) -> tuple[bool, bool]:
    """A strict level's equality form (:func:`~qpik.stack._level_qp.equality_data`) in the
    workspace of ``locked + m`` equality rows, solved by :func:`_equality_solved`
    (``work``: its scratch); as :func:`~qpik.stack._level_qp.level_qp`."""
    n = len(x)
    H, f, A, bounds, _, _ = space_parts(space, n)
    equality_data(Ak, bk, x, d1, relaxed, lb, ub, E, locked, H, f, bounds, A)
    rows = locked + len(bk)
    return _equality_solved(space, address, MASK_LOCKED, n, rows, free, tol, work, NO)


@kernel
def _equality_solved(
    space: np.ndarray,
    address: np.ndarray,
    mask: int,
    n: int,
    rows: int,
    free: np.ndarray,
    tol: float,
    work: np.ndarray,
    factored: bool,
) -> tuple[bool, bool]:
    """The equality form written into workspace ``space`` (``min 1/2 ||d||^2`` s.t.
    ``C d = r`` over its ``rows`` equality rows, ``lo <= d <= hi``); as :func:`~qpik.stack._level_qp.daqp_solved`.
    ``factored``: ``work`` holds the Cholesky factor of ``C C^T`` already (as
    :func:`_min_norm_in_box` would write it).

    The equality alone has the one minimiser ``d* = C^T (C C^T)^-1 r`` (Eq. 7; ``C^-1
    r``, Eq. 4, for a square ``C``), where ``C`` has full row rank. Where ``d*`` lies in
    the box it is the QP's optimum: the KKT point with every bound's multiplier zero
    (feasible for the smaller set, optimal over the larger one). So it is taken as the
    step, and DAQP is called only where ``d*`` leaves the box (or ``C C^T`` has no
    Cholesky factor): where a bound's multiplier is not zero. ``work``: scratch of
    ``2 rows^2 + rows`` floats."""
    _, _, C, bounds, step, _ = space_parts(space, n)
    lo, hi = bounds[0, :n], bounds[1, :n]
    if _min_norm_in_box(C[:rows], bounds[0, n : n + rows], lo, hi, step, work, factored):
        return True, any_active(step, lo, hi, free, tol)
    return daqp_solved(space, address, mask, n, free, tol)


@kernel
def _min_norm_in_box(
    C: np.ndarray,
    r: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    d: np.ndarray,
    work: np.ndarray,
    factored: bool,
) -> bool:
    """:func:`_min_norm` (the Cholesky factor ``L`` of ``C C^T`` in ``work[m^2 : 2 m^2]``,
    computed here unless ``factored``), and whether ``d`` lies in the box ``[lo, hi]``;
    False, ``d`` unspecified, where the factor does not exist or a value is not finite.
    ``work``: scratch of ``2 rows^2 + rows`` floats."""
    m, n = C.shape
    L = mat(work, m * m, m, m)
    scratch = work  # (a square C: y and its LU, m + m^2)
    if m < n:
        if not factored:
            G = mat(work, 0, m, m)
            gram_into(C, G)
            if not cholesky(G, L):
                return False
        scratch = work[2 * m * m :]  # (y alone, m)
    if not _min_norm(C, r, L, d, scratch):
        return False
    for i in range(n):  # noqa: SIM110 (a loop numba compiles)
        if not (lo[i] <= d[i] <= hi[i]):  # (False for NaN)
            return False
    return True


@kernel
def _min_norm(C: np.ndarray, r: np.ndarray, L: np.ndarray, d: np.ndarray, work: np.ndarray) -> bool:
    """``d = C^T (C C^T)^-1 r`` (Eq. 7) for ``C`` of fewer rows than columns, ``L`` the
    Cholesky factor of ``C C^T``; ``C^-1 r`` (Eq. 4) by LU for a square ``C`` (``L`` not
    read: an error of ``cond(C)``, as the closed form's, not its square). False where the
    LU meets a zero pivot. ``work``: scratch of ``m + m^2`` floats."""
    m, n = C.shape
    y = work[:m]
    y[:] = r
    if m == n:
        if not lu_solve(C, mat(work, m, m, m), y):
            return False
        d[:] = y
        return True
    solve(L, y)
    for j in range(n):
        t = 0.0
        for i in range(m):
            t += C[i, j] * y[i]
        d[j] = t
    return True


@kernel
def solve_levels(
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
    x: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    free: np.ndarray,
    tol: float,
    mu_active: float,
    spaces: np.ndarray,
    addresses: np.ndarray,
    status: np.ndarray,
) -> int:
    """Every level of :mod:`qpik.stack.resolver`: :func:`stack_setup` on ``A``, ``b``
    (its arguments first, ``work`` its scratch), then level by level the QP over the step
    from ``x`` (zeroed here), into ``x``, with each level's status. ``spaces[r]``,
    ``addresses[r]``: the workspace of the QPs with ``r`` equality rows.

    A strict level (:func:`strict_form`) solves its equality form; where that is
    infeasible in the box, the least-squares form with :data:`RELAX_MU` (the nearest
    task velocity the box allows), and then, where directions are left to choose, the
    equality form once more on that velocity (status ``limited``). Any other level
    solves its least-squares form (an undamped one again with ``mu_active`` where a bound
    is active; a damped one's ``mu`` is its ``lambda^2``, set up so).

    One level, strict and with every joint free (a single task's stack of one), is tried
    first by its equality form alone (:func:`_lone_strict`): where its rows are provably
    of full rank and the box leaves the equality feasible, that is the figure the whole
    path gives, without the set-up it does not read (:data:`SOLVED_ALONE`).

    Returns -1 when every level set up was solved, ``k`` when level ``k``'s solver found
    no solution (it and the levels below are ``failed``, ``x`` the levels above),
    :data:`SOLVED_ALONE`, or :data:`NON_FINITE` when a row is not finite.
    """
    n = len(x)
    m = starts[1] - starts[0]
    if len(starts) == 2 and lam2[0] == 0.0 and free0 == n and locked0 == 0 and m <= n:
        eq_space, eq_address = spaces[m], addresses[m]
        if _lone_strict(A, b, x, lb, ub, E, eq_space, eq_address, free, tol, work, status):
            counts[0, 0], counts[1, 0], counts[2, 0] = m, n - m, 0
            return SOLVED_ALONE
    count = stack_setup(
        A, b, starts, lam2, mu, rcond, P0, free0, E, locked0, cf, mats, g, counts, work, NO
    )
    status[:] = LEVEL_IDLE
    if count < 0:
        return NON_FINITE
    x[:] = 0.0
    Hs, PN, M = mats[0], mats[1], mats[2]
    H2 = mat(work, len(work) - n * n, n, n)  # (the scratch's last n x n: not the setup's)
    for k in range(count):
        rank = counts[0, k]
        if rank == 0:
            continue
        locked = counts[2, k]
        space, address = spaces[locked], addresses[locked]
        Ak, bk = A[starts[k] : starts[k + 1]], b[starts[k] : starts[k + 1]]
        m = len(bk)
        relaxed = False
        if strict_form(lam2[k], rank, m):
            eq_space, eq_address = spaces[locked + m], addresses[locked + m]
            ok, active = _equality(
                Ak, bk, x, x, NO, lb, ub, E, locked, eq_space, eq_address, free, tol, work
            )
            if ok:
                space = eq_space
            else:  # infeasible in the box: the nearest task velocity first
                relaxed = True
                shifted_hessian(Hs[k], PN[k], P0 if k == 0 else PN[k - 1], mu, RELAX_MU, H2)
                ok, active = level_qp(
                    H2, M[k], g[k], x, lb, ub, E, locked, space, address, free, tol
                )
                if ok and counts[1, k]:  # then the equality on it, where choice is left
                    d1 = space_parts(space, n)[4]
                    ok2, active2 = _equality(
                        Ak,
                        bk,
                        x,
                        d1,
                        YES,
                        lb,
                        ub,
                        E,
                        locked,
                        eq_space,
                        eq_address,
                        free,
                        tol,
                        work,
                    )
                    if ok2:
                        space, active = eq_space, active2
        else:
            ok, active = level_qp(
                Hs[k], M[k], g[k], x, lb, ub, E, locked, space, address, free, tol
            )
            if ok and counts[1, k] and active and lam2[k] == 0.0:
                shifted_hessian(Hs[k], PN[k], PN[k], mu - mu_active, 0.0, H2)
                ok, active = level_qp(
                    H2, M[k], g[k], x, lb, ub, E, locked, space, address, free, tol
                )
        if not ok or not advance(x, space_parts(space, n)[4], lb, ub):
            status[k:count] = LEVEL_FAILED
            return k
        status[k] = LEVEL_LIMITED if active or relaxed else LEVEL_OK
    return -1


@kernel
def _lone_strict(
    A: np.ndarray,
    b: np.ndarray,
    x: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    E: np.ndarray,
    space: np.ndarray,
    address: np.ndarray,
    free: np.ndarray,
    tol: float,
    work: np.ndarray,
    status: np.ndarray,
) -> bool:
    """The one strict level ``A d = b`` (every joint free, no level above) by its equality
    form in the box, where that is the whole path's figure: the rows finite and
    provably of full row rank (``sigma_min(A) > FAST_SIGMA ||A||_F`` by the Cholesky of
    ``A A^T``, so :func:`stack_setup` would take the equality form too), the equality
    feasible in the box. Then ``x`` (from 0) and ``status[0]`` are written and True is
    returned; else False, and the caller takes the whole path (``work``: scratch).

    The QP is ``min 1/2 ||d||^2`` s.t. ``A d = b``, ``lb <= d <= ub``. Its equality
    alone has the one minimiser ``d* = A^T (A A^T)^-1 b`` (Eq. 7; ``A^-1 b`` for a
    square ``A``, Eq. 4). Where ``d*`` lies in the box it is the QP's optimum too: the
    KKT point with every bound's multiplier zero (a point feasible for the smaller set
    and optimal over the larger one). ``d*`` is computed from ``A`` and ``b`` themselves
    (the equality form's own figures at ``x = 0``, to the bit); only where it leaves the
    box is the equality form written into the workspace for DAQP."""
    m, n = A.shape
    if not rows_finite(A, b):
        return False
    G, L = mat(work, 0, m, m), mat(work, m * m, m, m)
    gram_into(A, G)
    norm2 = 0.0  # ||A||_F^2, the trace of A A^T
    for i in range(m):
        norm2 += G[i, i]
    if not well_conditioned(G, L, FAST_SIGMA * FAST_SIGMA * norm2, work[2 * m * m :]):
        return False
    x[:] = 0.0
    H, f, Aeq, bounds, step, _ = space_parts(space, n)
    if _min_norm_in_box(A, b, lb, ub, step, work, YES):  # (A A^T's factor in work)
        active = any_active(step, lb, ub, free, tol)
    else:
        kept = _identity_and_zero(H, f)  # (then DAQP's factors of H are this form's own)
        equality_data(A, b, x, x, NO, lb, ub, E, _NO_ROWS, H, f, bounds, Aeq)
        ok, active = daqp_solved(space, address, _MASK_KEPT if kept else MASK_LOCKED, n, free, tol)
        if not ok:
            return False
    if not advance(x, step, lb, ub):
        return False
    status[0] = LEVEL_LIMITED if active else LEVEL_OK
    return True
