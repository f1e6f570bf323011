"""The stack's levels solved one by one in Python, each level's QP through the backend:
the path of a step with row constraints (collision, ``linear``) or of a solver other than
DAQP's C path, which solves every level in one compiled call
(:mod:`qpik.stack._levels`); and what every path shares after its levels: their outcome
and the naming of a task whose rows are not finite. The arithmetic is the same kernels'
(:mod:`qpik.stack._kernels`); :class:`~qpik.stack.resolver.StackResolver` holds the
buffers and the module docstring there the mathematics."""

from __future__ import annotations

from typing import TYPE_CHECKING, NoReturn

import numpy as np

from qpik._jit import warm_up
from qpik.errors import NonFiniteCommand
from qpik.resolvers.qp.backends import QPBackend
from qpik.stack._kernels import advance, any_active, level_data, stack_setup
from qpik.stack.level import (
    STATUS_CLOSED_FORM,
    STATUS_FAILED,
    STATUS_IDLE,
    STATUS_LIMITED,
    STATUS_OK,
)

if TYPE_CHECKING:
    from qpik.stack.level import Level

__all__ = ["CLOSED_FORM_MESSAGE", "LevelLoop"]

#: What a step whose closed form is not finite raises (a QP's x is finite by construction).
CLOSED_FORM_MESSAGE = "the task stack's closed form is not finite: no command"


class LevelLoop:
    """The level-by-level solve of :class:`~qpik.stack.resolver.StackResolver` (a part of
    it: the attributes below are the resolver's buffers)."""

    n: int
    qp: bool
    rcond: float
    null_weight: float
    null_weight_active: float
    active_tol: float
    backend: QPBackend | None
    failed_levels: int
    levels: list[Level]
    level_status: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    _solved: bool
    _x: np.ndarray
    _A: np.ndarray
    _b: np.ndarray
    _starts: np.ndarray
    _lam2: np.ndarray
    _P0: np.ndarray
    _nfrozen: int
    _E: np.ndarray
    _cf: np.ndarray
    _mats: np.ndarray
    _g: np.ndarray
    _counts: np.ndarray
    #: stack_setup's arguments (this resolver's buffers), also the first of solve_levels'.
    _setup_args: tuple
    _ranks: np.ndarray
    _nulls: np.ndarray
    _locked: np.ndarray
    _Hs: np.ndarray
    _PN: np.ndarray
    _M: np.ndarray
    _H: np.ndarray
    _Hq: np.ndarray
    _c: np.ndarray
    _bounds: np.ndarray
    _lbd: np.ndarray
    _ubd: np.ndarray
    _zeros: np.ndarray
    _free: np.ndarray
    _p: int
    _G: np.ndarray
    _h: np.ndarray

    def _warm_loop(self) -> None:
        """Compile (or load) the loop's kernels now, not in the first step that needs it."""
        warm_up(any_active, self._x, self._lbd, self._ubd, self._free, 1e-6)
        warm_up(advance, self._x, self._zeros, self.lb, self.ub)
        n0 = self._E[:0]
        warm_up(
            level_data,
            self._H,
            self._H,
            self._c,
            self._x,
            self.lb,
            self.ub,
            self._E,
            0,
            self._Hq,
            self._c,
            self._bounds,
            n0,
        )

    def _levels_done(self, failed: int) -> None:
        """After :func:`~qpik.stack._levels.solve_levels` returned ``failed``."""
        self._solved = failed != 0
        if failed > 0:
            self.failed_levels = int(np.count_nonzero(self.level_status == STATUS_FAILED))

    def _non_finite(self) -> NoReturn:
        """A row is not finite: name the task."""
        bad = next(name for lv in self.levels if (name := lv.non_finite()) is not None)
        raise NonFiniteCommand(
            f"task {bad!r} has non-finite rows (a NaN or infinite target, "
            "or non-finite joints): no command"
        )

    def _loop(self, count: int) -> None:
        """The levels' QPs one by one through the backend (row constraints this step, or
        a solver other than DAQP's C path); none for a closed form."""
        x = self._x
        x[:] = 0.0
        self._solved = True
        status = self.level_status
        status[:] = STATUS_IDLE if self.qp else STATUS_CLOSED_FORM
        for k in range(count if self.qp else 0):
            if not self._ranks[k]:
                continue
            step, active = self._level_qp(k, self._Hs[k], int(self._locked[k]))
            if step is not None and self._nulls[k] and active:
                H = self._H
                np.multiply(self._PN[k], self.null_weight - self.null_weight_active, out=H)
                np.subtract(self._Hs[k], H, out=H)
                step, active = self._level_qp(k, H, int(self._locked[k]))
            if step is None or not advance(x, step, self.lb, self.ub):
                if k == 0:
                    self._solved = False
                else:
                    self.failed_levels = count - k
                status[k:count] = STATUS_FAILED
                break
            status[k] = STATUS_LIMITED if active else STATUS_OK

    def _setup(self) -> int:
        """:func:`~qpik.stack._kernels.stack_setup` on the step's rows; the levels set up."""
        return stack_setup(*self._setup_args)

    def _level_qp(self, k: int, H: np.ndarray, locked: int) -> tuple[np.ndarray | None, bool]:
        """The step d of level k's QP with Hessian ``H`` (module docstring; its data from
        the setup kernel), or None; and whether ``x + d`` lies on a bound or a row."""
        x = self._x
        level_data(
            H,
            self._M[k],
            self._g[k],
            x,
            self.lb,
            self.ub,
            self._E,
            0,
            self._Hq,
            self._c,
            self._bounds,
            self._E,
        )
        Aeq = beq = None
        if locked:
            Aeq, beq = self._E[:locked], self._zeros[:locked]
        G = h = None
        if self._p:
            G = self._G[: self._p]
            h = np.maximum(self._h[: self._p] - G @ x, 0.0)
        assert self.backend is not None
        sol = self.backend.solve(self._Hq, self._c, Aeq, beq, self._lbd, self._ubd, True, G, h)
        if sol is None:
            return None, False
        return sol, self._any_active(sol)

    def _any_active(self, step: np.ndarray) -> bool:
        """Whether ``x + step`` lies on a bound (not a frozen joint's) or a row."""
        if any_active(step, self._lbd, self._ubd, self._free, self.active_tol):
            return True
        G = self._G[: self._p]  # (no rows: an empty test)
        return bool(np.any(G @ (self._x + step) >= self._h[: self._p] - self.active_tol))
