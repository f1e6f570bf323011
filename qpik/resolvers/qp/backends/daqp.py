"""DAQP through the ``daqp`` package's ``daqp.Model`` (update + solve each step)."""

from __future__ import annotations

import ctypes
import math

import numpy as np

from qpik.errors import ConfigError
from qpik.resolvers.qp.backends.base import BackendContext, QPBackend, check_options

__all__ = ["DaqpModelBackend"]

_EQUALITY = 5  # DAQP's ACTIVE + IMMUTABLE: an equality row


class DaqpModelBackend(QPBackend):
    """DAQP (dual active set) through ``daqp.Model``: one persistent model per problem
    shape, updated each step and warm-started from the previous working set
    (about 4.6 us a step on UR10, against 1.4 for :class:`~.daqp_c.DaqpCBackend`).
    Options are DAQP's settings (``primal_tol``, ``iter_limit``, ...)."""

    name = "daqp"

    def __init__(self, solver: str, options: dict | None, context: BackendContext) -> None:
        super().__init__("daqp", options, context)
        import daqp

        self._daqp = daqp
        known = daqp.Model().settings
        check_options("daqp", self.user_options, known)
        for key, value in self.user_options.items():
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise ConfigError(
                    f"resolver.solver_options.{key}: daqp takes a number, got {value!r}"
                )
        self._work: dict[tuple[int, int, int], tuple] = {}
        self._last_lam: np.ndarray | None = None

    @property
    def last_active(self) -> int | None:  # type: ignore[override]
        lam = self._last_lam
        return None if lam is None else int(np.count_nonzero(lam))

    def solve(self, H, c, A, b, lb, ub, hessian_changed, G=None, h=None):
        n = len(c)
        m = 0 if A is None else A.shape[0]
        p = 0 if G is None else G.shape[0]
        key = (n, m, p)
        work = self._work.get(key)
        if work is None:
            return self._setup(key, H, c, A, b, lb, ub, G, h)
        model, rows, upper, lower = work
        upper[:n] = ub  # DAQP reads +-inf as unbounded
        lower[:n] = lb
        if m:
            upper[n : n + m] = b
            lower[n : n + m] = b
        if p:
            upper[n + m :] = h
            rows[m:] = G
        if m:
            rows[:m] = A
        if m + p:
            if hessian_changed:
                model.update(H=H, f=c, A=rows, bupper=upper, blower=lower)
            else:
                model.update(f=c, A=rows, bupper=upper, blower=lower)
        else:  # DAQP's update cannot take an empty A
            model.update(H=H, f=c, bupper=upper, blower=lower)
        return self._result(model, n)

    def _setup(self, key, H, c, A, b, lb, ub, G, h):
        n, m, p = key
        upper, lower = np.full(n + m + p, np.inf), np.full(n + m + p, -np.inf)
        upper[:n], lower[:n] = ub, lb
        rows = np.zeros((m + p, n))
        if m:
            upper[n : n + m], lower[n : n + m] = b, b
            rows[:m] = A
        if p:
            upper[n + m :] = h
            rows[m:] = G
        sense = np.zeros(n + m + p, dtype=ctypes.c_int)
        sense[n : n + m] = _EQUALITY
        model = self._daqp.Model()
        try:
            flag, _ = model.setup(H, c, rows, upper, lower, sense)
        except (RuntimeError, ValueError):
            flag = -1
        if flag < 0:  # e.g. infeasible from the start; set up again next time
            self._last_lam = None
            return None
        if self.user_options:
            model.settings = {**model.settings, **self.user_options}
        self._work[key] = (model, rows, upper, lower)
        return self._result(model, n)

    def _result(self, model, n: int) -> np.ndarray | None:
        try:
            x, _, flag, info = model.solve()
        except RuntimeError:  # the set-up failed on these data
            self._last_lam = None
            return None
        if flag < 1 or not math.isfinite(x @ x):
            self._last_lam = None
            return None
        self._last_lam = info["lam"][:n]
        return x
