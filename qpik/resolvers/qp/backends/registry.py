"""QP solver backends: one uniform call, solvers picked by name.

Every backend solves

    min_x 1/2 x^T H x + c^T x   s.t.   A x = b (optional),   lb <= x <= ub

and returns ``x`` or ``None`` (infeasible, or the solver failed). Two kinds:

* :class:`QpsolversBackend`: through ``qpsolvers.solve_problem``, any solver qpsolvers
  knows, warm-started with the previous solution where the solver takes one.
* Direct backends for DAQP, OSQP and ProxQP that keep the solver's workspace across
  control steps (OSQP ``update``, ProxQP dense ``update``, DAQP called without the
  wrapper's per-call re-packing).

Each solver is tuned so that it agrees with a closed-form solution to about 1e-10
relative (OSQP to 1e-8): OSQP with its default tolerances returns IK velocities that are
badly off, so its tolerances are tightened and its polishing (which prints a line on
every solve in OSQP 1.1) is left off.
"""

from __future__ import annotations

import abc
import ctypes
import math
import warnings
from typing import Any, ClassVar

import numpy as np

from qpik.resolvers.qp.backends import daqp_c as _daqp_c

__all__ = [
    "DIRECT_BACKENDS",
    "PIP_PACKAGES",
    "SOLVER_OPTIONS",
    "DaqpBackend",
    "OsqpBackend",
    "ProxqpBackend",
    "QPBackend",
    "QpsolversBackend",
    "available_solvers",
    "make_backend",
]

#: qpik's tuned options per solver (qpsolvers keyword names), for accuracy at IK scale.
SOLVER_OPTIONS: dict[str, dict[str, Any]] = {
    "daqp": {},
    "osqp": {"eps_abs": 1e-11, "eps_rel": 1e-11, "polishing": False, "max_iter": 20000},
    # max_iter, max_iter_in: a feasible IK QP takes 2 to 5 iterations; on an infeasible
    # one ProxQP's defaults (10,000 outer, 1,500 inner) ran for up to 0.3 s per step.
    "proxqp": {
        "eps_abs": 1e-13,
        "eps_rel": 0.0,
        "backend": "dense",
        "compute_preconditioner": False,
        "max_iter": 200,
        "max_iter_in": 100,
    },
    "clarabel": {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12},
    "piqp": {"eps_abs": 1e-12, "eps_rel": 1e-12},
    "highs": {
        "output_flag": False,
        "primal_feasibility_tolerance": 1e-10,
        "dual_feasibility_tolerance": 1e-10,
        "qp_regularization_value": 0.0,
    },
    "quadprog": {},
}

#: pip package that brings each qpsolvers solver.
PIP_PACKAGES: dict[str, str] = {
    "clarabel": "clarabel",
    "copt": "coptpy",
    "cvxopt": "cvxopt",
    "daqp": "daqp",
    "ecos": "ecos",
    "gurobi": "gurobipy",
    "highs": "highspy",
    "hpipm": "hpipm_python",
    "jaxopt_osqp": "jaxopt",
    "kvxopt": "kvxopt",
    "mosek": "mosek",
    "osqp": "osqp",
    "piqp": "piqp",
    "proxqp": "proxsuite",
    "pyqpmad": "pyqpmad",
    "qpalm": "qpalm",
    "qpax": "qpax",
    "qpoases": "qpoases",
    "qpswift": "qpswift",
    "quadprog": "quadprog",
    "scs": "scs",
    "sip": "sip-python",
}

_INF = 1e30  # what DAQP and OSQP read as infinity
# What changes every step: the linear cost and the bounds; with equality rows, their A.
_MASK_BOX = _daqp_c.UPDATE_COST_LINEAR | _daqp_c.UPDATE_BOUNDS
_MASK_EQUALITY = _MASK_BOX | _daqp_c.UPDATE_M


def available_solvers() -> list[str]:
    """Solvers that qpsolvers finds installed here."""
    import qpsolvers

    return sorted(qpsolvers.available_solvers)


class QPBackend(abc.ABC):
    """One solver behind the uniform call :meth:`solve`.

    Args:
        solver: Solver name (qpsolvers' spelling).
        options: Solver settings that replace qpik's tuned defaults key by key.
    """

    kind: ClassVar[str]
    #: Active simple bounds at the last solution, where the solver reports them (else None).
    last_active: int | None = None

    def __init__(self, solver: str, options: dict[str, Any] | None = None) -> None:
        self.solver = solver
        self.options = {**SOLVER_OPTIONS.get(solver, {}), **(options or {})}

    def bound_buffers(self, n: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``(box, lb, ub)``: a (2, n) array and its rows that :meth:`solve` reads in place
        (no copy) when given them as ``lb``, ``ub`` for ``n`` variables and ``m`` equality
        rows; None where the backend copies anyway."""
        return None

    @abc.abstractmethod
    def solve(
        self,
        H: np.ndarray,
        c: np.ndarray,
        A: np.ndarray | None,
        b: np.ndarray | None,
        lb: np.ndarray,
        ub: np.ndarray,
    ) -> np.ndarray | None:
        """The minimiser, or None when the QP is infeasible or the solver fails."""


class QpsolversBackend(QPBackend):
    """Any qpsolvers solver through ``qpsolvers.solve_problem``, warm-started."""

    kind = "qpsolvers"

    def __init__(self, solver: str, options: dict[str, Any] | None = None) -> None:
        super().__init__(solver, options)
        import qpsolvers

        self._qpsolvers = qpsolvers
        self._sparse = solver in qpsolvers.sparse_solvers and solver not in qpsolvers.dense_solvers
        self._warm: dict[int, np.ndarray] = {}

    def solve(self, H, c, A, b, lb, ub):
        P, Aeq = H, A
        if self._sparse:
            import scipy.sparse as sp

            P = sp.csc_matrix(H)
            Aeq = None if A is None else sp.csc_matrix(A)
        problem = self._qpsolvers.Problem(P, c, A=Aeq, b=b, lb=lb, ub=ub)
        key = 0 if A is None else A.shape[0]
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


class DaqpBackend(QPBackend):
    """DAQP (dual active set), one persistent workspace per constraint shape, warm-started
    from the previous working set. Simple bounds come first, then the equality rows;
    the active bounds are read from DAQP's multipliers.

    Where :func:`qpik.resolvers.qp.backends.daqp_c.available` holds (DAQP 0.11, no solver options
    given, ``c_api`` left True), the workspace is driven through DAQP's C API (two C
    calls a step, about 1.4 us on UR10); otherwise through ``daqp.Model`` (``update`` +
    ``solve``, about 4.6 us). Both return the same solution.

    On the C path, :meth:`solve` returns a buffer that the next solve of the same shape
    overwrites; an ``H`` passed as the same object as in the previous call is taken as
    unchanged (its factorisation is kept); ``c`` and ``A`` are read in place when they are
    the same objects as before (no copy), and ``lb``, ``ub`` when they are the rows that
    :meth:`bound_buffers` handed out.
    """

    kind = "direct"

    def __init__(
        self, solver: str = "daqp", options: dict[str, Any] | None = None, c_api: bool = True
    ) -> None:
        super().__init__("daqp", options)
        import daqp

        self._daqp = daqp
        self._lib = _daqp_c.available() if c_api and not self.options else None
        # C path: per (variables, equality rows) a daqp_c.Workspace and the caller's
        # arrays it reads; Model path: model, views of its bound arrays, the last H.
        self._cwork: dict[tuple[int, int], list] = {}
        self._work: dict[tuple[int, int], tuple] = {}
        self._last_lam: np.ndarray | None = None

    @property
    def path(self) -> str:
        """``c-api`` or ``daqp.Model``: how DAQP is called here."""
        return "c-api" if self._lib is not None else "daqp.Model"

    @property
    def last_active(self) -> int | None:  # type: ignore[override]
        """Active simple bounds at the last solution (from DAQP's multipliers)."""
        lam = self._last_lam
        return None if lam is None else int(np.count_nonzero(lam))

    def bound_buffers(self, n: int, m: int):
        if self._lib is None:
            return None
        slot = self._slot(n, m)
        return slot[0].box, slot[1], slot[2]

    def _slot(self, n: int, m: int) -> list:
        slot = self._cwork.get((n, m))
        if slot is None:
            w = _daqp_c.Workspace(self._lib, n, m)
            # [workspace, lb view, ub view, H source, f source, A source, lam of the bounds]
            slot = [w, w.box[0], w.box[1], None, None, None, w.lam[:n]]
            self._cwork[(n, m)] = slot
        return slot

    def solve(self, H, c, A, b, lb, ub):
        if self._lib is None:
            return self._solve_model(H, c, A, b, lb, ub)
        n = len(c)
        m = 0 if A is None else len(A)
        slot = self._cwork.get((n, m)) or self._slot(n, m)
        w = slot[0]
        if m:
            mask = _MASK_EQUALITY
            if A is not slot[5]:
                slot[5] = self._point(w, "A", A)
            w.eq[:] = b
        else:
            mask = _MASK_BOX
        if H is not slot[3]:
            np.copyto(w.H, H)
            slot[3] = H
            mask |= _daqp_c.UPDATE_HESSIAN
        if c is not slot[4]:
            slot[4] = self._point(w, "f", c)
        if lb is not slot[1]:
            slot[1][:] = lb
        if ub is not slot[2]:
            slot[2][:] = ub
        if w.solve(mask):
            self._last_lam = slot[6]
            return w.x
        self._last_lam = None
        return None

    @staticmethod
    def _point(w, name: str, array: np.ndarray):
        """Read ``array`` in place from now on (or copy it, if it is not C float64)."""
        if array.dtype == np.float64 and array.flags.c_contiguous:
            w.use(name, array)
            return array
        getattr(w, name)[:] = array
        w.use(name, getattr(w, name))
        return None  # copied: copy again next time

    # ----------------------------------------------------------- daqp.Model path
    def _solve_model(self, H, c, A, b, lb, ub):
        n = len(c)
        m = 0 if A is None else A.shape[0]
        work = self._work.get((n, m))
        if work is None:
            return self._setup(n, m, H, c, A, b, lb, ub)
        model, upper_box, lower_box, upper_eq, lower_eq, last, upper, lower = work
        upper_box[:] = ub  # DAQP reads +-inf as unbounded
        lower_box[:] = lb
        if m:
            upper_eq[:] = b
            lower_eq[:] = b
            if H is last[0]:  # the same (constant) Hessian object: leave it
                model.update(f=c, A=A, bupper=upper, blower=lower)
            else:
                model.update(H=H, f=c, A=A, bupper=upper, blower=lower)
        else:  # DAQP's update cannot take an empty A
            model.update(H=H, f=c, bupper=upper, blower=lower)
        last[0] = H
        return self._result(model, n)

    def _setup(self, n, m, H, c, A, b, lb, ub):
        upper, lower = np.empty(n + m), np.empty(n + m)
        upper[:n], lower[:n] = ub, lb
        if m:
            upper[n:], lower[n:] = b, b
        sense = np.zeros(n + m, dtype=ctypes.c_int)
        sense[n:] = 5  # equality rows (DAQP's ACTIVE + IMMUTABLE)
        model = self._daqp.Model()
        try:
            flag, _ = model.setup(H, c, np.zeros((0, n)) if A is None else A, upper, lower, sense)
        except (RuntimeError, ValueError):
            flag = -1
        if flag < 0:  # e.g. empty bounds: infeasible from the start; set up again next time
            self._last_lam = None
            return None
        if self.options:
            model.settings = {**model.settings, **self.options}
        self._work[(n, m)] = (model, upper[:n], lower[:n], upper[n:], lower[n:], [H], upper, lower)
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


class OsqpBackend(QPBackend):
    """OSQP with one persistent workspace per constraint shape, updated each step
    (``update(Px, q, Ax, l, u)``) and warm-started from the previous solution."""

    kind = "direct"

    def __init__(self, solver: str = "osqp", options: dict[str, Any] | None = None) -> None:
        super().__init__("osqp", options)
        import osqp
        import scipy.sparse as sp

        self._osqp = osqp
        self._sp = sp
        self._work: dict[tuple[int, int], tuple[Any, np.ndarray, np.ndarray]] = {}

    def _workspace(self, n: int, m: int, H, c, Ac, l, u):
        sp = self._sp
        rows, cols = np.triu_indices(n)
        order = np.lexsort((rows, cols))  # CSC order: by column, then row
        rows, cols = rows[order], cols[order]
        P = sp.csc_matrix((H[rows, cols], (rows, cols)), shape=(n, n))
        ar, ac = np.nonzero(np.ones((n + m, n)))
        aorder = np.lexsort((ar, ac))
        ar, ac = ar[aorder], ac[aorder]
        A = sp.csc_matrix((Ac[ar, ac], (ar, ac)), shape=(n + m, n))
        solver = self._osqp.OSQP()
        settings = {"verbose": False, "warm_starting": True, **self.options}
        solver.setup(P=P, q=c, A=A, l=l, u=u, **settings)
        work = (solver, (rows, cols), (ar, ac))
        self._work[(n, m)] = work
        return work

    def solve(self, H, c, A, b, lb, ub):
        n = len(c)
        m = 0 if A is None else A.shape[0]
        Ac = np.eye(n) if A is None else np.vstack([np.eye(n), A])
        lbc, ubc = np.maximum(lb, -_INF), np.minimum(ub, _INF)
        l = lbc if A is None else np.concatenate([lbc, b])
        u = ubc if A is None else np.concatenate([ubc, b])
        work = self._work.get((n, m))
        if work is None:
            solver, _, _ = self._workspace(n, m, H, c, Ac, l, u)
        else:
            solver, (pr, pc), (ar, ac) = work
            solver.update(Px=H[pr, pc], q=c, Ax=Ac[ar, ac], l=l, u=u)
        res = solver.solve(raise_error=False)
        if res.info.status != "solved" or res.x is None or not np.isfinite(res.x).all():
            return None
        return res.x


class ProxqpBackend(QPBackend):
    """ProxQP dense with box constraints, one persistent workspace per shape, updated
    each step (``update``) and warm-started."""

    kind = "direct"

    def __init__(self, solver: str = "proxqp", options: dict[str, Any] | None = None) -> None:
        super().__init__("proxqp", options)
        import proxsuite

        self._proxqp = proxsuite.proxqp
        self._work: dict[tuple[int, int], Any] = {}

    def solve(self, H, c, A, b, lb, ub):
        n = len(c)
        m = 0 if A is None else A.shape[0]
        qp = self._work.get((n, m))
        lbox, ubox = np.maximum(lb, -_INF), np.minimum(ub, _INF)
        if qp is None:
            qp = self._proxqp.dense.QP(n, m, 0, True)
            qp.settings.verbose = False
            qp.settings.eps_abs = self.options.get("eps_abs", 1e-13)
            qp.settings.eps_rel = self.options.get("eps_rel", 0.0)
            qp.settings.max_iter = self.options.get("max_iter", 200)
            qp.settings.max_iter_in = self.options.get("max_iter_in", 100)
            qp.settings.initial_guess = self._proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            # Ruiz equilibration costs accuracy on these small dense problems (measured:
            # 2e-8 relative with it, 8e-12 without, at cond(H) ~ 3e4).
            qp.init(H, c, A, b, None, None, None, lbox, ubox, compute_preconditioner=False)
            self._work[(n, m)] = qp
        else:
            qp.update(H=H, g=c, A=A, b=b, l_box=lbox, u_box=ubox, update_preconditioner=False)
        qp.solve()
        if qp.results.info.status != self._proxqp.QPSolverOutput.PROXQP_SOLVED:
            return None
        x = qp.results.x
        return x.copy() if np.isfinite(x).all() else None


#: Solvers with a direct, workspace-keeping backend.
DIRECT_BACKENDS: dict[str, type[QPBackend]] = {
    "daqp": DaqpBackend,
    "osqp": OsqpBackend,
    "proxqp": ProxqpBackend,
}


def make_backend(
    solver: str, backend: str = "auto", options: dict[str, Any] | None = None
) -> QPBackend:
    """A backend for ``solver``: ``direct`` (daqp, osqp, proxqp), ``qpsolvers`` (any), or
    ``auto`` (direct where there is one)."""
    if backend == "direct" or (backend == "auto" and solver in DIRECT_BACKENDS):
        return DIRECT_BACKENDS[solver](solver, options)
    return QpsolversBackend(solver, options)
