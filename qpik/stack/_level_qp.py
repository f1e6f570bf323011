"""One level's QP, compiled: its data in a solver's buffers (the least-squares form, the
equality form of a strict level, the Hessian of a second solve), DAQP's solve of it in
the level's workspace, the active-bound test of its step, and the step's advance into the
box (:mod:`qpik.stack._kernels` sets the levels up)."""

from __future__ import annotations

import numpy as np

from qpik._jit import kernel, not_literal
from qpik.resolvers.qp.backends._daqp_call import daqp_solve_at
from qpik.resolvers.qp.backends.daqp_api import (
    UPDATE_BOUNDS,
    UPDATE_COST_LINEAR,
    UPDATE_HESSIAN,
    UPDATE_M,
)
from qpik.stack.spaces import space_parts

__all__ = [
    "MASK",
    "MASK_LOCKED",
    "advance",
    "any_active",
    "daqp_solved",
    "equality_data",
    "level_data",
    "level_qp",
    "shifted_hessian",
]

#: ``daqp_update_ldp`` masks: everything, and everything with the locked rows' A.
MASK = not_literal(UPDATE_HESSIAN | UPDATE_COST_LINEAR | UPDATE_BOUNDS)
MASK_LOCKED = not_literal(MASK | UPDATE_M)


@kernel
def shifted_hessian(
    Hk: np.ndarray, PN: np.ndarray, P: np.ndarray, a: float, c: float, out: np.ndarray
) -> None:
    """``out = Hk - a P_N + c P``: a level's Hessian with its ``mu`` on the directions N
    lowered by ``a`` and ``c`` added on every free direction ``P``. The second solve where
    a bound is active (``a = mu - mu_active``, ``c = 0``), and a strict level's first stage
    where its equality is infeasible (``a = mu``, ``c = RELAX_MU``: ``RELAX_MU`` on every
    free direction); both forms of the loop call it."""
    n = Hk.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] = Hk[i, j] - PN[i, j] * a + c * P[i, j]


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
    ``len(x)`` columns), and the first ``rows`` rows of ``E`` into ``Aeq``, their
    right-hand side zero (the bounds' next ``rows`` columns, where the buffer has them)."""
    n = len(x)
    for i in range(n):
        t = -gk[i]
        for j in range(n):
            H[i, j] = Hk[i, j]
            t += Mk[i, j] * x[j]
        f[i] = t
    _box_and_locked(x, lb, ub, E, rows, bounds, Aeq)


@kernel
def _box_and_locked(
    x: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    E: np.ndarray,
    rows: int,
    bounds: np.ndarray,
    Aeq: np.ndarray,
) -> None:
    """A level's box on its step, ``[lb - x; ub - x]``, and its first ``rows`` equality
    rows, ``E``'s locked ones with right-hand side zero."""
    n = len(x)
    for i in range(n):
        bounds[0, i] = lb[i] - x[i]
        bounds[1, i] = ub[i] - x[i]
    for i in range(rows):
        for j in range(n):
            Aeq[i, j] = E[i, j]
        bounds[0, n + i] = 0.0
        bounds[1, n + i] = 0.0


@kernel
def equality_data(
    Ak: np.ndarray,
    bk: np.ndarray,
    x: np.ndarray,
    d1: np.ndarray,
    relaxed: bool,
    lb: np.ndarray,
    ub: np.ndarray,
    E: np.ndarray,
    locked: int,
    H: np.ndarray,
    f: np.ndarray,
    bounds: np.ndarray,
    Aeq: np.ndarray,
) -> None:
    """A strict level's equality form over the step ``d`` at the solution so far ``x``
    (:mod:`qpik.stack.resolver`: ``min 1/2 ||d||^2`` s.t. ``E d = 0``, ``A_k d = r``, the
    box), into a solver's buffers: ``H = I``, ``f = 0``, ``bounds = [lb - x; ub - x]``
    (its first ``len(x)`` columns), the rows ``[E[:locked]; A_k]`` into ``Aeq`` and their
    right-hand side into the bounds' next columns (both rows): zero for the locked rows,
    ``r = b_k - A_k x`` for the level's own, or ``r = A_k d1`` where ``relaxed`` (the
    second stage, after the least-squares step ``d1``)."""
    n = len(x)
    m = Ak.shape[0]
    for i in range(n):
        for j in range(n):
            H[i, j] = 0.0
        H[i, i] = 1.0
        f[i] = 0.0
    _box_and_locked(x, lb, ub, E, locked, bounds, Aeq)
    for i in range(m):
        t = 0.0
        if relaxed:
            for j in range(n):
                t += Ak[i, j] * d1[j]
        else:
            t = bk[i]
            for j in range(n):
                t -= Ak[i, j] * x[j]
        for j in range(n):
            Aeq[locked + i, j] = Ak[i, j]
        bounds[0, n + locked + i] = t
        bounds[1, n + locked + i] = t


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


@kernel
def level_qp(
    Hk: np.ndarray,
    Mk: np.ndarray,
    gk: np.ndarray,
    x: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    E: np.ndarray,
    locked: int,
    space: np.ndarray,
    address: np.ndarray,
    free: np.ndarray,
    tol: float,
) -> tuple[bool, bool]:
    """One level's QP with Hessian ``Hk`` in its workspace ``space`` (the layout of
    :func:`~qpik.stack.spaces.space_parts`); whether DAQP solved it, and whether the step
    (the workspace's ``x``) lies on a bound."""
    n = len(x)
    H, f, A, bounds, _, _ = space_parts(space, n)
    level_data(Hk, Mk, gk, x, lb, ub, E, locked, H, f, bounds, A)
    return daqp_solved(space, address, MASK_LOCKED if locked else MASK, n, free, tol)


@kernel
def daqp_solved(
    space: np.ndarray, address: np.ndarray, mask: int, n: int, free: np.ndarray, tol: float
) -> tuple[bool, bool]:
    """DAQP's solve of the problem written into workspace ``space`` (``mask``: what
    changed); whether it found the optimum, and whether its step lies on a bound."""
    _, _, _, bounds, step, _ = space_parts(space, n)
    a = address
    if not daqp_solve_at(a[0], a[1], mask, a[2], a[3], a[4], a[5]):
        return False, False
    return True, any_active(step, bounds[0, :n], bounds[1, :n], free, tol)
