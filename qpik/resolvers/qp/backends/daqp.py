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
    """DAQP (dual active set) through ``daqp.Model``: one persistent model per number of
    equality rows, updated each step and warm-started from the previous working set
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
        self._work: dict[int, tuple] = {}
        self._last_lam: np.ndarray | None = None

    @property
    def last_active(self) -> int | None:  # type: ignore[override]
        lam = self._last_lam
        return None if lam is None else int(np.count_nonzero(lam))

    def solve(self, H, c, A, b, lb, ub, hessian_changed):
        n = len(c)
        m = 0 if A is None else A.shape[0]
        work = self._work.get(m)
        if work is None:
            return self._setup(n, m, H, c, A, b, lb, ub)
        model, upper_box, lower_box, upper_eq, lower_eq, upper, lower = work
        upper_box[:] = ub  # DAQP reads +-inf as unbounded
        lower_box[:] = lb
        if m:
            upper_eq[:] = b
            lower_eq[:] = b
            if hessian_changed:
                model.update(H=H, f=c, A=A, bupper=upper, blower=lower)
            else:
                model.update(f=c, A=A, bupper=upper, blower=lower)
        else:  # DAQP's update cannot take an empty A
            model.update(H=H, f=c, bupper=upper, blower=lower)
        return self._result(model, n)

    def _setup(self, n, m, H, c, A, b, lb, ub):
        upper, lower = np.empty(n + m), np.empty(n + m)
        upper[:n], lower[:n] = ub, lb
        if m:
            upper[n:], lower[n:] = b, b
        sense = np.zeros(n + m, dtype=ctypes.c_int)
        sense[n:] = _EQUALITY
        model = self._daqp.Model()
        try:
            flag, _ = model.setup(H, c, np.zeros((0, n)) if A is None else A, upper, lower, sense)
        except (RuntimeError, ValueError):
            flag = -1
        if flag < 0:  # e.g. infeasible from the start; set up again next time
            self._last_lam = None
            return None
        if self.user_options:
            model.settings = {**model.settings, **self.user_options}
        self._work[m] = (model, upper[:n], lower[:n], upper[n:], lower[n:], upper, lower)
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
