"""The DAQP workspaces of the stack's levels, packed for the compiled level loop.

A level's QP has ``n`` variables and as many equality rows as the levels above locked
(``r``, from 0 to ``n``): one DAQP workspace per ``r``, each problem pointed at its row
of one array (``spaces[r]``: ``H`` (n x n), ``f`` (n), the locked rows ``A`` (r of n x n),
the bounds ``[lower; upper]`` (2 x 2n: the n simple bounds, then the r rows' zeros), the
step ``x`` (n), the multipliers (2n)), and the addresses of each workspace's C objects in
another (``addresses[r]``), so that :func:`~qpik.stack._levels.solve_levels` solves every
level in one call.
"""

from __future__ import annotations

import numpy as np

from qpik._jit import kernel
from qpik._views import mat
from qpik.resolvers.qp.backends.daqp_api import (
    UPDATE_BOUNDS,
    UPDATE_COST_LINEAR,
    UPDATE_HESSIAN,
    UPDATE_M,
    Workspace,
)
from qpik.resolvers.qp.backends.daqp_c import DaqpCBackend

__all__ = ["LevelSpaces"]


def space_size(n: int) -> int:
    """Floats of one workspace's row (the module docstring's layout)."""
    return 2 * n * n + 8 * n


@kernel
def space_parts(
    row: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The views of one workspace's ``row`` (the module docstring's layout): ``H``
    (n x n), ``f``, the locked rows' ``A`` (n x n, the first r used), the bounds (2 x 2n),
    the step ``x`` and the multipliers (2n). The one place that layout is written: the
    set-up here and :func:`~qpik.stack._levels.solve_levels` both read it."""
    nn = n * n
    return (
        mat(row, 0, n, n),
        row[nn : nn + n],
        mat(row, nn + n, n, n),
        mat(row, 2 * nn + n, 2, 2 * n),
        row[2 * nn + 5 * n : 2 * nn + 6 * n],
        row[2 * nn + 6 * n : 2 * nn + 8 * n],
    )


class LevelSpaces:
    """One DAQP workspace per count of locked rows ``r = 0..n``, set up at construction.

    Args:
        backend: The stack's DAQP C backend. n: Variables (the robot's joints).
    """

    def __init__(self, backend: DaqpCBackend, n: int) -> None:
        self.n = n
        self.spaces = np.zeros((n + 1, space_size(n)))
        self.addresses = np.zeros((n + 1, 6), dtype=np.int64)
        self._workspaces: list[Workspace] = []  # (kept alive: the addresses point into them)
        for r in range(n + 1):
            H, f, A, bounds, x, lam = space_parts(self.spaces[r], n)
            w = backend.workspace(n, r)
            # A first problem to set DAQP up on: identity Hessian, the locked rows unit
            # rows, a box of +-1 (each solve then brings all of its own data).
            H[:] = np.eye(n)
            A[:r] = np.eye(n)[:r]
            bounds[0, :n], bounds[1, :n] = -1.0, 1.0
            for name, array in (
                ("H", H),
                ("f", f),
                ("blower", bounds[0]),
                ("bupper", bounds[1]),
                ("x", x),
                ("lam", lam[: n + r]),
            ):
                w.use(name, array)
            if r:
                w.use("A", A[:r])
            if not w.solve(UPDATE_HESSIAN | UPDATE_M | UPDATE_COST_LINEAR | UPDATE_BOUNDS):
                raise RuntimeError(f"DAQP: the workspace of {r} locked rows did not set up")
            self.addresses[r] = w.addresses()
            self._workspaces.append(w)
