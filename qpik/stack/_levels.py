"""The stack's whole solve in one compiled call: the set-up of every level and each
level's QP by DAQP, with no Python between them (see :class:`~qpik.stack.spaces.LevelSpaces`).

The arithmetic is the Python loop's own, kernel for kernel: :func:`stack_setup`, then for
each level :func:`level_data` into the level's DAQP workspace, DAQP's two calls
(:func:`~qpik.resolvers.qp.backends._daqp_call.daqp_solve_at`), :func:`any_active`, the
second solve with the small ``mu`` where a bound is active, and :func:`advance`.
"""

from __future__ import annotations

import numpy as np

from qpik._jit import kernel
from qpik.resolvers.qp.backends._daqp_call import daqp_solve_at
from qpik.resolvers.qp.backends.daqp_api import (
    UPDATE_BOUNDS,
    UPDATE_COST_LINEAR,
    UPDATE_HESSIAN,
    UPDATE_M,
)
from qpik.stack._kernels import advance, any_active, level_data, stack_setup
from qpik.stack.spaces import space_parts

__all__ = ["LEVEL_FAILED", "LEVEL_IDLE", "LEVEL_LIMITED", "LEVEL_OK", "NON_FINITE", "solve_levels"]

#: Level statuses (the indices of :data:`qpik.stack.level.LEVEL_STATUS`).
LEVEL_OK, LEVEL_LIMITED, LEVEL_IDLE, LEVEL_FAILED = 0, 1, 2, 3
#: :func:`solve_levels`' return when a row is not finite (nothing solved).
NON_FINITE = -2
#: ``daqp_update_ldp`` masks: everything, and everything with the locked rows' A.
_MASK = UPDATE_HESSIAN | UPDATE_COST_LINEAR | UPDATE_BOUNDS
_MASK_LOCKED = _MASK | UPDATE_M


@kernel
def _level(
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
    H, f, A, bounds, step, _ = space_parts(space, n)
    level_data(Hk, Mk, gk, x, lb, ub, E, locked, H, f, bounds, A)
    mask = _MASK_LOCKED if locked else _MASK
    a = address
    if not daqp_solve_at(a[0], a[1], mask, a[2], a[3], a[4], a[5]):
        return False, False
    return True, any_active(step, bounds[0, :n], bounds[1, :n], free, tol)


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
    (its arguments first, ``work`` its scratch), then level by level the QP over the step from ``x`` (zeroed
    here), into ``x``, with each level's status. ``spaces[r]``, ``addresses[r]``: the
    workspace of the levels with ``r`` locked rows.

    Returns -1 when every level set up was solved, ``k`` when level ``k``'s solver found
    no solution (it and the levels below are ``failed``, ``x`` the levels above), or
    :data:`NON_FINITE` when a row is not finite.
    """
    count = stack_setup(
        A, b, starts, lam2, mu, rcond, P0, free0, E, locked0, cf, mats, g, counts, work
    )
    status[:] = LEVEL_IDLE
    if count < 0:
        return NON_FINITE
    x[:] = 0.0
    Hs, PN, M = mats[0], mats[1], mats[2]
    n = len(x)
    H2 = work[len(work) - n * n :].reshape(n, n)  # (the scratch's last n x n: not the setup's)
    for k in range(count):
        if counts[0, k] == 0:
            continue
        locked = counts[2, k]
        space, address = spaces[locked], addresses[locked]
        ok, active = _level(Hs[k], M[k], g[k], x, lb, ub, E, locked, space, address, free, tol)
        if ok and counts[1, k] and active:
            for i in range(n):
                for j in range(n):
                    H2[i, j] = Hs[k, i, j] - PN[k, i, j] * (mu - mu_active)
            ok, active = _level(H2, M[k], g[k], x, lb, ub, E, locked, space, address, free, tol)
        if not ok or not advance(x, space_parts(space, len(x))[4], lb, ub):
            status[k:count] = LEVEL_FAILED
            return k
        status[k] = LEVEL_LIMITED if active else LEVEL_OK
    return -1
