"""The QP backend interface: one uniform call, solvers picked by name.

Every backend solves

    min_x 1/2 x^T H x + c^T x   s.t.   A x = b (optional),   G x <= h (optional),
                                    lb <= x <= ub

and returns ``x`` or ``None`` (infeasible, or the solver failed). The inequality rows
``G x <= h`` are the collision dampers (:class:`qpik.model.collision.DistanceRows`); a row
with ``h = +inf`` (a pair out of detection range) constrains nothing. A backend keeps one
workspace per problem shape ``(variables, equality rows, inequality rows)``. The resolver owns every
array it passes; a backend may keep a workspace across steps, and reads the bounds in
place where the resolver has bound them to it (:meth:`QPBackend.bind`).
"""

from __future__ import annotations

import abc
import contextlib
import os
import sys
from collections.abc import Iterable
from typing import Any, ClassVar, NamedTuple

import numpy as np

from qpik.errors import ConfigError

__all__ = ["SOLVER_OPTIONS", "BackendContext", "QPBackend", "check_options", "quiet_stdout"]

#: qpik's tuned options per solver (qpsolvers keyword names), for accuracy at IK scale:
#: each solver agrees with a closed-form solution to about 1e-10 relative (OSQP 1e-8).
#: OSQP with its default tolerances returns IK velocities that are badly off, so its
#: tolerances are tightened and its polishing (a printed line per solve in OSQP 1.1) off.
SOLVER_OPTIONS: dict[str, dict[str, Any]] = {
    "daqp": {},
    "osqp": {"eps_abs": 1e-11, "eps_rel": 1e-11, "polishing": False, "max_iter": 20000},
    # max_iter, max_iter_in: a feasible IK QP takes 2 to 5 iterations; on an infeasible
    # one ProxQP's defaults (10,000 outer, 1,500 inner) ran for up to 0.3 s per step.
    # eps_rel: at velocities of 1e3 rad/s (a stack's posture level, no limits) residuals
    # of 1e-12 are rounding, which eps_abs alone never accepts (PROXQP_MAX_ITER_REACHED).
    "proxqp": {
        "eps_abs": 1e-13,
        "eps_rel": 1e-13,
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


class BackendContext(NamedTuple):
    """What a backend may need to know of the problem it will solve.

    Attributes:
        n: Variables (joints). rows: Equality rows of the largest problem.
        dt: Control step [s]. model: The robot's MuJoCo model (for mink).
    """

    n: int
    rows: int
    dt: float
    model: Any = None


@contextlib.contextmanager
def quiet_stdout():
    """Send the process's stdout (file descriptor 1, where C libraries print) to
    /dev/null for the block."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def check_options(solver: str, given: dict[str, Any], known: Iterable[str]) -> None:
    """Raise a one-line ConfigError naming the first option ``solver`` does not know."""
    known = sorted(set(known))
    for key in given:
        if key not in known:
            raise ConfigError(
                f"resolver.solver_options: {solver} has no option {key!r} "
                f"(known: {', '.join(known)})"
            )


class QPBackend(abc.ABC):
    """One solver behind the uniform call :meth:`solve`.

    Args:
        solver: Solver name (qpsolvers' spelling).
        options: Solver settings that replace qpik's tuned defaults key by key; an
            unknown key, or a value the solver refuses, is a ConfigError here.
        context: The problem's sizes, see :class:`BackendContext`.
    """

    #: Registry name (``resolver.backend`` picks by kind, see
    #: :func:`qpik.resolvers.qp.backends.make_backend`).
    name: ClassVar[str]
    #: Active simple bounds at the last solution, where the solver reports them (else None).
    last_active: int | None = None

    def __init__(
        self, solver: str, options: dict[str, Any] | None, context: BackendContext
    ) -> None:
        self.solver = solver
        self.user_options = dict(options or {})
        self.options = {**SOLVER_OPTIONS.get(solver, {}), **self.user_options}
        self.context = context

    def probe(self) -> bool:
        """Whether the backend solves ``min 1/2 |x|^2 + 1.x`` s.t. ``-1 <= x <= 1`` (one
        variable a joint; the minimiser is ``x = -1``) to 1e-3 with its options. The solve
        may raise or return None for options the solver refuses: both are a no."""
        n = self.context.n
        lb, ub = -np.ones(n), np.ones(n)
        try:
            with quiet_stdout():  # C solvers print their complaints to file descriptor 1
                x = self.solve(np.eye(n), np.ones(n), None, None, lb, ub, True)
        except Exception:
            return False
        return x is not None and bool(np.all(np.abs(np.asarray(x) + 1.0) < 1e-3))

    def bind(self, data: np.ndarray) -> None:  # noqa: B027 (optional hook)
        """The resolver's bound buffer (2, n + rows) (:class:`~qpik.resolvers.qp.bounds.JointBox`):
        every later :meth:`solve` gets ``lb``, ``ub`` and ``b`` as views of it, so a
        backend may read it in place. Default: nothing (the backend copies)."""

    @abc.abstractmethod
    def solve(
        self,
        H: np.ndarray,
        c: np.ndarray,
        A: np.ndarray | None,
        b: np.ndarray | None,
        lb: np.ndarray,
        ub: np.ndarray,
        hessian_changed: bool,
        G: np.ndarray | None = None,
        h: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """The minimiser, or None when the QP is infeasible or the solver fails.

        ``hessian_changed`` says whether ``H`` differs from the last solve of this shape
        (same numbers of variables, equality and inequality rows); a backend may keep its
        factorisation when not. ``G`` (p x n) and ``h`` (p,): inequality rows, or None.
        The returned array may be a buffer that the next solve overwrites.
        """
