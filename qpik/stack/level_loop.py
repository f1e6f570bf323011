"""The stack's levels solved one by one in Python, each level's QP through the backend:
the path of a step with row constraints (collision, ``linear``) or of a solver other than
DAQP's C path, which solves every level in one compiled call
(:mod:`qpik.stack._levels`); and what every path shares after its levels: their outcome,
the naming of a task whose rows are not finite, the failure policy and ``inverse``'s
refusal of a step that lost rank. The arithmetic is the same kernels'
(:mod:`qpik.stack._kernels`, :mod:`qpik.stack._level_qp`);
:class:`~qpik.stack.resolver.StackResolver` holds the buffers and the module docstring
there the mathematics."""

from __future__ import annotations

from typing import TYPE_CHECKING, NoReturn

import numpy as np

from qpik._jit import warm_up
from qpik.errors import ControlError, NonFiniteCommand, SingularConfiguration
from qpik.resolvers.qp.backends import QPBackend
from qpik.resolvers.qp.status import QPStatus
from qpik.stack._kernels import stack_setup
from qpik.stack._level_qp import advance, any_active, equality_data, level_data, shifted_hessian
from qpik.stack._levels import RELAX_MU, SOLVED_ALONE, strict_form
from qpik.stack.level import (
    STATUS_CLOSED_FORM,
    STATUS_FAILED,
    STATUS_IDLE,
    STATUS_LIMITED,
    STATUS_OK,
)

if TYPE_CHECKING:
    from qpik.stack.level import Level
    from qpik.stack.scaling import LevelScaling

__all__ = ["CLOSED_FORM_MESSAGE", "FALLBACK_DAMPING", "LevelLoop", "fallback_setup"]

#: lambda of the ``fallback`` policy's closed form at least (the QP resolver's
#: ``fallback_damping``: its DLS, Eq. 15).
FALLBACK_DAMPING = 0.05
#: What a step whose closed form is not finite raises (a QP's x is finite by construction).
CLOSED_FORM_MESSAGE = "the task stack's closed form is not finite: no command"


def fallback_setup(setup: tuple) -> tuple:
    """:func:`~qpik.stack._kernels.stack_setup`'s arguments ``setup`` (a resolver's) for the
    ``fallback`` closed form: each level's lambda at least :data:`FALLBACK_DAMPING`, and
    outputs and scratch of their own (made once, with the resolver)."""
    A, b, starts, lam2, mu, rcond, P0, free0, E, locked0, cf, mats, g, counts, work, _ = setup
    floor = np.maximum(lam2, FALLBACK_DAMPING**2)
    outputs = (np.zeros_like(mats), np.zeros_like(g), np.zeros_like(counts), np.zeros_like(work))
    return (
        A,
        b,
        starts,
        floor,
        mu,
        rcond,
        P0,
        free0,
        E.copy(),
        locked0,
        np.zeros_like(cf),
        *outputs,
        False,
    )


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
    _twin_due: bool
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
    _Aeq: np.ndarray
    _level_rows: np.ndarray
    scaling: LevelScaling | None
    _scaled_level: int
    exact: bool
    on_failure: str
    solver: str
    _qd: np.ndarray
    _failure_status: QPStatus
    #: stack_setup's arguments for the fallback's damped closed form (None: no fallback).
    _fallback_args: tuple | None

    def _warm_loop(self) -> None:
        """Compile (or load) the loop's kernels now, not in the first step that needs it."""
        warm_up(any_active, self._x, self._lbd, self._ubd, self._free, 1e-6)
        warm_up(advance, self._x, self._zeros, self.lb, self.ub)
        warm_up(shifted_hessian, self._H, self._H, self._H, 1.0, 0.0, self._Hq)
        warm_up(
            equality_data,
            self._Aeq,
            self._zeros,
            self._x,
            self._x,
            False,
            self.lb,
            self.ub,
            self._E,
            0,
            self._Hq,
            self._c,
            self._bounds,
            self._Aeq,
        )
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
        self._twin_due = failed == SOLVED_ALONE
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
        a solver other than DAQP's C path); none for a closed form. Each level as
        :func:`~qpik.stack._levels.solve_levels` solves it: the equality form of a strict
        level (its least-squares form with ``RELAX_MU`` where that is infeasible, then the
        equality on that velocity), the least-squares form of any other."""
        x = self._x
        x[:] = 0.0
        self._solved = True
        status = self.level_status
        status[:] = STATUS_IDLE if self.qp else STATUS_CLOSED_FORM
        starts = self._starts
        first = True  # no level solved yet (the row constraints' right side as given)
        for k in range(count if self.qp else 0):
            rank = int(self._ranks[k])
            if not rank:
                continue
            locked = int(self._locked[k])
            rows = slice(starts[k], starts[k + 1])
            Ak, bk = self._A[rows], self._b[rows]
            strict = strict_form(float(self._lam2[k]), rank, len(bk))
            step, active, relaxed = None, False, False
            if strict and k == self._scaled_level:  # the path's feedforward scaled
                step, relaxed = self._scaled_qp(Ak, bk, locked, first)
                active = step is not None and self._any_active(step)
            if step is None and strict:
                step, active, relaxed = self._strict_level(k, Ak, bk, locked, first)
            elif step is None:
                step, active = self._least_squares_level(k, locked, first)
            if step is None or not advance(x, step, self.lb, self.ub):
                if k == 0:
                    self._solved = False
                else:
                    self.failed_levels = count - k
                status[k:count] = STATUS_FAILED
                break
            status[k] = STATUS_LIMITED if active or relaxed else STATUS_OK
            first = False

    def _strict_level(
        self, k: int, Ak: np.ndarray, bk: np.ndarray, locked: int, first: bool
    ) -> tuple[np.ndarray | None, bool, bool]:
        """A strict level's step (its equality form; where the box makes that infeasible,
        the nearest task velocity first, then the equality on it), whether it lies on a
        bound or row, and whether the level was relaxed."""
        step, active = self._equality_qp(Ak, bk, None, locked, first)
        if step is not None:
            return step, active, False
        P = self._P0 if k == 0 else self._PN[k - 1]
        shifted_hessian(self._Hs[k], self._PN[k], P, self.null_weight, RELAX_MU, self._H)
        step, active = self._level_qp(k, self._H, locked, first)
        if step is not None and self._nulls[k]:
            step2, active2 = self._equality_qp(Ak, bk, step, locked, first)
            if step2 is not None:
                return step2, active2, True
        return step, active, True

    def _least_squares_level(
        self, k: int, locked: int, first: bool
    ) -> tuple[np.ndarray | None, bool]:
        """Any other level's step (its least-squares form, an undamped one again with the
        small mu where a bound is active), and whether it lies on a bound or row."""
        step, active = self._level_qp(k, self._Hs[k], locked, first)
        if step is not None and self._nulls[k] and active and not self._lam2[k]:
            PN = self._PN[k]
            a = self.null_weight - self.null_weight_active
            shifted_hessian(self._Hs[k], PN, PN, a, 0.0, self._H)
            step, active = self._level_qp(k, self._H, locked, first)
        return step, active

    def _setup(self) -> int:
        """:func:`~qpik.stack._kernels.stack_setup` on the step's rows; the levels set up."""
        return stack_setup(*self._setup_args)

    def _level_qp(
        self, k: int, H: np.ndarray, locked: int, first: bool
    ) -> tuple[np.ndarray | None, bool]:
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
        G, h = self._rows_on_step(first)
        assert self.backend is not None
        sol = self.backend.solve(self._Hq, self._c, Aeq, beq, self._lbd, self._ubd, True, G, h)
        if sol is None:
            return None, False
        return sol, self._any_active(sol)

    def _equality_qp(
        self, Ak: np.ndarray, bk: np.ndarray, d1: np.ndarray | None, locked: int, first: bool
    ) -> tuple[np.ndarray | None, bool]:
        """The step d of a strict level's equality form (on the velocity ``A_k d1`` where
        ``d1`` is given: the second stage), or None; and whether ``x + d`` lies on a bound
        or a row."""
        x, n = self._x, self.n
        rows = locked + len(bk)
        d = x if d1 is None else d1  # (not read without d1)
        equality_data(
            Ak,
            bk,
            x,
            d,
            d1 is not None,
            self.lb,
            self.ub,
            self._E,
            locked,
            self._Hq,
            self._c,
            self._bounds,
            self._Aeq,
        )
        G, h = self._rows_on_step(first)
        assert self.backend is not None
        Aeq, beq = self._Aeq[:rows], self._bounds[0, n : n + rows]
        sol = self.backend.solve(self._Hq, self._c, Aeq, beq, self._lbd, self._ubd, True, G, h)
        if sol is None:
            return None, False
        return sol, self._any_active(sol)

    def _scaled_qp(
        self, Ak: np.ndarray, bk: np.ndarray, locked: int, first: bool
    ) -> tuple[np.ndarray | None, bool]:
        """The step of the path task's level with its feedforward scaled
        (:mod:`qpik.stack.scaling`), or None (even alpha = 0 infeasible); and whether the
        feedforward was scaled down (the level ``limited``)."""
        assert self.scaling is not None and self.backend is not None
        G, h = self._rows_on_step(first)
        x = self._x
        step = self.scaling.solve(self.backend, Ak, bk, x, self.lb, self.ub, self._E, locked, G, h)
        np.subtract(self.lb, x, out=self._lbd)  # (what _any_active reads)
        np.subtract(self.ub, x, out=self._ubd)
        return step, self.scaling.alpha < 1.0 - 1e-9

    def _rows_on_step(self, first: bool) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The row constraints on a level's step ``d`` from ``x``: ``G d <= h - G x`` (None:
        no row this step). Below the first level ``x`` meets them, so ``h - G x`` is
        clipped at zero (its rounding); the first level's is kept as it is, negative where
        a pair is already closer than its minimum (the rows then push it apart)."""
        if not self._p:
            return None, None
        G = self._G[: self._p]
        h = self._h[: self._p] - G @ self._x
        if not first:
            np.maximum(h, 0.0, out=h)
        return G, h

    def _any_active(self, step: np.ndarray) -> bool:
        """Whether ``x + step`` lies on a bound (not a frozen joint's) or a row."""
        if any_active(step, self._lbd, self._ubd, self._free, self.active_tol):
            return True
        G = self._G[: self._p]  # (no rows: an empty test)
        return bool(np.any(G @ (self._x + step) >= self._h[: self._p] - self.active_tol))

    def _full_rank(self) -> None:
        """``inverse``: refuse a step where a level lost rank (Eq. 4 has no solution)."""
        if self.exact and np.any(self._ranks != self._level_rows):
            raise SingularConfiguration("resolver 'inverse' (stack): the Jacobian is singular")

    def _fallback_velocity(self) -> np.ndarray:
        """The ``fallback`` policy's command before its clip: the stack's closed form with
        every level damped by at least :data:`FALLBACK_DAMPING` (the one task's QP falls
        back to its DLS of Eq. 15 so), bounded where the undamped one is not; its set-up
        in buffers of its own (:func:`fallback_setup`), not the step's."""
        assert self._fallback_args is not None
        stack_setup(*self._fallback_args)
        return self._fallback_args[10]

    def _failure(self) -> None:
        qd = self._qd
        if self.on_failure == "abort":
            raise ControlError(f"resolver 'qp' (stack): solver {self.solver!r} found no solution")
        if self.on_failure == "hold" or self._p:
            qd[:] = 0.0
            self._failure_status = QPStatus.FAILED
        else:
            qd[:] = self._fallback_velocity()
            self._failure_status = QPStatus.FALLBACK
        if not np.all(np.isfinite(qd)):
            qd[:] = 0.0
            self._failure_status = QPStatus.FAILED
        np.clip(qd, self.lb, self.ub, out=qd)
        if not np.all(np.isfinite(qd)):
            raise NonFiniteCommand(
                "resolver 'qp' (stack): no QP solution, and no finite command inside the bounds"
            )
