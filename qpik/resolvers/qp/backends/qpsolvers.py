"""Any solver qpsolvers knows, through ``qpsolvers.solve_problem``."""

from __future__ import annotations

import warnings

import numpy as np

from qpik.errors import ConfigError
from qpik.resolvers.qp.backends.base import BackendContext, QPBackend, quiet_stdout

__all__ = ["QpsolversBackend", "probe_options"]

#: Solvers whose native library prints a banner to stdout on first use (HiGHS: two lines
#: of copyright): qpik makes that first use at construction, with stdout closed.
_BANNER_SOLVERS = ("highs",)


def probe_options(solver: str, options: dict) -> None:
    """Solve a two-variable QP with ``options``: a solver that refuses them (an unknown
    or badly typed key) is a one-line ConfigError now, not a failed solve every step."""
    import qpsolvers

    problem = qpsolvers.Problem(np.eye(2), np.ones(2), lb=-np.ones(2), ub=np.ones(2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            qpsolvers.solve_problem(problem, solver=solver, **options)
        except Exception as exc:
            text = str(exc).strip().splitlines()
            raise ConfigError(
                f"resolver.solver_options: {solver} refuses them: "
                f"{text[0] if text else type(exc).__name__}"
            ) from None


class QpsolversBackend(QPBackend):
    """Any qpsolvers solver, warm-started with the previous solution where the solver
    takes one. Options are passed to the solver; it is asked once, at construction,
    whether it takes them."""

    name = "qpsolvers"

    def __init__(self, solver: str, options: dict | None, context: BackendContext) -> None:
        super().__init__(solver, options, context)
        import qpsolvers

        self._qpsolvers = qpsolvers
        self._sparse = solver in qpsolvers.sparse_solvers and solver not in qpsolvers.dense_solvers
        self._warm: dict[tuple[int, int, int], np.ndarray] = {}
        if self.user_options:
            probe_options(solver, self.options)
        if solver in _BANNER_SOLVERS:
            with quiet_stdout():
                probe_options(solver, self.options)

    def solve(self, H, c, A, b, lb, ub, hessian_changed, G=None, h=None):
        P, Aeq, Gin = H, A, G
        if self._sparse:
            import scipy.sparse as sp

            P = sp.csc_matrix(H)
            Aeq = None if A is None else sp.csc_matrix(A)
            Gin = None if G is None else sp.csc_matrix(G)
        if G is not None:  # rows out of detection range: an inf bound some solvers refuse
            h = np.minimum(h, 1e20)
        problem = self._qpsolvers.Problem(P, c, G=Gin, h=h, A=Aeq, b=b, lb=lb, ub=ub)
        key = (len(c), 0 if A is None else A.shape[0], 0 if G is None else G.shape[0])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                sol = self._qpsolvers.solve_problem(
                    problem, solver=self.solver, initvals=self._warm.get(key), **self.options
                )
            except Exception:  # a solver's own error is a failed step, handled by the policy
                return None
        if not sol.found or sol.x is None or not np.isfinite(sol.x).all():
            return None
        self._warm[key] = sol.x
        return sol.x
