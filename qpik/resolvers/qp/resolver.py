"""Every law as a velocity QP, solved each control step, with joint limits as hard bounds.

The law gives ``(J, v)``; the QP is over the joint velocity ``x = q_dot``. Three forms,
each the exact twin of a closed-form resolver where no bound is active:

* **DLS twin** (``damping = lambda > 0``, Eq. 12-15): regularised least squares
  ``min 1/2 ||J x - v||^2 + 1/2 lambda^2 ||x||^2``; unconstrained optimum
  ``(J^T J + lambda^2 I)^-1 J^T v`` (Eq. 14).
* **Pseudoinverse twin** (``damping = 0``; with a nullspace objective in ``strict``
  priority): lexicographic. The task is an equality, ``J x = v``, and inside its solution
  set the QP minimises ``1/2 ||x - q0_dot||^2`` (``q0_dot = 0`` without an objective).
  With no bound active that is ``q0_dot + J^+ (v - J q0_dot) = J^+ v + (I - J^+ J) q0_dot``,
  Eq. 6 (Eq. 7 for ``q0_dot = 0``; ``J^-1 v`` for a square J) exactly: an equality task,
  not a tiny regularisation, so the twin is exact to solver precision. When the bounds
  make ``J x = v`` infeasible, a first stage ``min ||J x - v||^2 + mu ||x - q0_dot||^2``
  under the bounds finds the nearest achievable task velocity ``v* = J x_1`` and the
  second stage runs with ``J x = v*`` (strict priority: task first, then the objective).
* **Weighted nullspace** (``priority: weighted``, the way mink and pink treat posture
  tasks): one QP ``min 1/2 ||J x - v||^2 + 1/2 lambda^2 ||x||^2 + 1/2 w ||x - q0_dot||^2``;
  unconstrained optimum ``(J^T J + (lambda^2 + w) I)^-1 (J^T v + w q0_dot)``.

The bounds are :class:`~qpik.resolvers.qp.bounds.JointBox`'s: the velocity limits always
win, so no command leaves them; a joint so far outside its range (a start outside,
measurement noise at a limit) that one step at ``v_max`` cannot bring it back moves back
at ``v_max`` with status ``recovering``. The returned command is clipped into the box
(removing the solver's last 1e-10 of slack), so a bound is never crossed by rounding.

Direction scaling (``scaling = "direction"``, strict form only): one more variable
``alpha`` scales the law's feedforward, as large as the bounds allow, so that where the
limits bind the arm slows along the path instead of leaving it
(:class:`~qpik.resolvers.qp.scaling.DirectionScaling`).

Collision rows (:mod:`qpik.model.collision`): with ``collision`` given, each step adds
one inequality ``-j_d x <= gain (d - d_min) / dt`` per geom pair within the
detection distance (the velocity damper), to every stage of the solve; with no pair in
range the QP is the one above, unchanged. A step with a damper row active (within
``active_tol``) has status ``collision``.

When the solver finds no solution, the step's status records it and a policy applies:
``hold`` (the command nearest zero inside the bounds: zero, unless acceleration limits or
a joint moving back into its range exclude it; status ``failed``), ``fallback`` (the
closed-form DLS velocity clipped into the box, status ``fallback``; with a collision row
in range ``hold`` instead, since the DLS velocity knows nothing of the obstacles), or
``abort`` (a :class:`~qpik.errors.ControlError`). Never NaN.
"""

from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np

from qpik._jit import warm_up
from qpik.errors import ConfigError, ControlError, NonFiniteCommand
from qpik.laws import Problem
from qpik.model.objectives import NullspaceObjective
from qpik.model.robot import Robot
from qpik.names import FAILURE_POLICIES, PRIORITIES
from qpik.resolvers._kernels import dls_velocity
from qpik.resolvers.base import Resolver
from qpik.resolvers.qp._kernels import clip_finite, least_squares_qp
from qpik.resolvers.qp.backends import BackendContext, QPBackend, make_backend
from qpik.resolvers.qp.bounds import JointBox, QPLimits
from qpik.resolvers.qp.record import QPRecord
from qpik.resolvers.qp.scaling import DirectionScaling
from qpik.resolvers.qp.status import QPStatus
from qpik.resolvers.qp.strict_step import StrictStep

__all__ = ["QPResolver"]

_clock = time.perf_counter_ns

# PRIORITIES, FAILURE_POLICIES: the resolver.priority and resolver.on_failure choices.


class QPResolver(Resolver):
    """A law's task problem as a QP with hard joint bounds, solved each step.

    Args:
        robot: The robot (limits, the mink backend's model).
        dt: Control step [s] (position limits over the step).
        solver: QP solver, by qpsolvers' name (``daqp``, ``osqp``, ``proxqp``, ...).
        backend: ``auto``, ``direct``, ``qpsolvers`` or ``mink`` (see
            :mod:`qpik.resolvers.qp.backends`).
        damping: lambda; 0 gives the pseudoinverse twin, > 0 the DLS twin.
        objective: Secondary objective giving ``q0_dot`` (Eq. 6, 10, 11), or None.
        priority: ``strict`` (lexicographic, Eq. 6 exactly) or ``weighted``.
        weight: w of the weighted secondary cost.
        limits: Which bounds to enforce, see :class:`~qpik.resolvers.qp.bounds.QPLimits`.
        on_failure: ``hold``, ``fallback`` or ``abort``.
        fallback_damping: lambda of the fallback's closed-form DLS.
        solver_options: Solver settings replacing qpik's tuned ones.
        collision: The geom pairs' damper rows
            (:class:`~qpik.model.collision.DistanceRows`), or None.
        scaling: ``none`` or ``direction`` (see the module docstring).
        m: Task rows.
    """

    name = "qp"
    #: Every command is checked finite here (a non-finite one takes the failure path).
    checks_finite = True
    equations = "Eq. 6-15 as QPs"
    summary = "velocity QP with hard joint bounds (daqp, osqp, proxqp, ...; mink)"
    options: ClassVar[tuple[str, ...]] = (
        "solver",
        "backend",
        "damping",
        "objective",
        "priority",
        "weight",
        "limits",
        "on_failure",
        "solver_options",
        "collision",
        "scaling",
    )

    #: Weight of ||x - q0_dot||^2 in the strict first stage (only when J x = v is infeasible).
    stage_one_regularization = 1e-9
    #: A bound counts as active within this distance [rad/s] (interior-point solvers stop
    #: about 1e-7 short of an active bound).
    active_tol = 1e-6

    def __init__(
        self,
        robot: Robot,
        dt: float,
        solver: str = "daqp",
        backend: str = "auto",
        damping: float = 0.0,
        objective: NullspaceObjective | None = None,
        priority: str = "strict",
        weight: float = 1e-3,
        limits: QPLimits | None = None,
        on_failure: str = "fallback",
        fallback_damping: float = 0.05,
        solver_options: dict[str, Any] | None = None,
        collision: Any = None,
        scaling: str = "none",
        m: int = 6,
    ) -> None:
        super().__init__(robot, dt, m)
        if not np.isfinite(dt) or dt <= 0:
            raise ConfigError(f"QP resolver: dt must be positive, got {dt}")
        if damping < 0 or not np.isfinite(damping):
            raise ConfigError(f"resolver.damping: must be >= 0 for the QP, got {damping}")
        if priority not in PRIORITIES:
            raise ConfigError(f"resolver.priority: 'strict' or 'weighted', got {priority!r}")
        if priority == "strict" and damping > 0 and objective is not None:
            raise ConfigError(
                "resolver.priority: 'strict' needs damping 0 (a damped task has one optimum, "
                "which leaves nothing for the secondary objective); use 'weighted'"
            )
        if on_failure not in FAILURE_POLICIES:
            raise ConfigError(
                f"resolver.on_failure: 'hold', 'fallback' or 'abort', got {on_failure!r}"
            )
        self.robot = robot
        self.dt = float(dt)
        self.solver = solver
        self.damping = float(damping)
        self.objective = objective
        self.priority = priority
        self.weight = float(weight)
        self.limits = limits or QPLimits()
        self.on_failure = on_failure
        self.fallback_damping = float(fallback_damping)
        self.collision = collision
        if scaling not in ("none", "direction"):
            raise ConfigError(f"resolver.scaling: 'none' or 'direction', got {scaling!r}")
        self.scaling = scaling
        self._G: np.ndarray | None = None  # the step's damper rows (None: no pair in range)
        self._h: np.ndarray | None = None
        self._strict = self.damping == 0.0 and (objective is None or priority == "strict")
        if scaling == "direction":
            if not self._strict:
                raise ConfigError(
                    "resolver.scaling: 'direction' needs the strict form (damping 0, priority "
                    "'strict')"
                )
            self._scaling = DirectionScaling(robot.n, m)
            #: The law's feedforward v_ff (m,), set by the controller before each solve.
            self.feedforward = self._scaling.feedforward
        # The resolver owns the box; rows for the strict task's equality right-hand side.
        rows = m if self._strict else 0
        self.box = JointBox(robot, self.limits, self.dt, rows)
        context = BackendContext(robot.n, rows, self.dt, robot.model)
        self.backend: QPBackend = make_backend(solver, backend, solver_options, context)
        if self.scaling == "direction" and self.backend.name == "mink":
            raise ConfigError(
                "resolver.scaling: 'direction' adds a variable mink's displacement does not "
                "have; use backend 'auto', 'direct' or 'qpsolvers'"
            )
        self.backend.bind(self.box.data)
        # b of J x = b: both rows of the box's right-hand side (DAQP reads lower and upper
        # rows), and row 0 as the vector the backends are handed.
        self._rhs = self.box.rhs
        self._b = self.box.rhs[0]
        self._neg_q0 = np.zeros(self.n)
        self._zeros = np.zeros(self.n)
        self._eye = np.eye(self.n)
        self._q0 = self._zeros
        self._prev: np.ndarray | None = None  # None: no previous command, no accel bound
        self._gap = np.empty(self.n)
        self._gap2 = np.empty(self.n)
        # Per-step outcome; the diagnostics (status, n_active) are derived from it when
        # read, outside the control step.
        self._solved = False  # the last command is the QP's solution
        self._relaxed = False  # ... of the strict task relaxed to its nearest feasible one
        self._scaled = False  # ... of the direction-scaled QP
        self._failure_status = QPStatus.OK
        self.solve_ns = 0
        # Compile (or load) the kernels now, not in the first control step.
        warm_up(clip_finite, self._qd, self.box.lb, self.box.ub, np.empty(self.n))
        warm_up(least_squares_qp, np.eye(m, self.n), np.zeros(m), self._zeros, 1.0, 0.0)
        if self.on_failure == "fallback":
            warm_up(dls_velocity, np.eye(m, self.n), np.zeros(m), 1.0, np.empty(self.n))
        #: The plain strict step in one compiled call (None where more is asked of it).
        self._fast = StrictStep.of(self, self._qd)

    # ----------------------------------------------------------- diagnostics
    @property
    def n_active(self) -> int:
        """Bounds active at the last command (0 after a failed solve)."""
        if not self._solved:
            return 0
        active = None if self._scaled else self.backend.last_active
        if active is None:
            gap = self._gap
            np.subtract(self._qd, self.box.lb, out=gap)
            np.subtract(self.box.ub, self._qd, out=self._gap2)
            np.minimum(gap, self._gap2, out=gap)
            active = int(np.count_nonzero(gap <= self.active_tol))
        return active

    @property
    def status(self) -> QPStatus:
        """Outcome of the last :meth:`solve`, see :class:`QPStatus`."""
        if not self._solved:
            return self._failure_status
        if self.box.recovering:
            return QPStatus.RECOVERING
        G, h = self._G, self._h
        if G is not None and h is not None and np.any(G @ self._qd >= h - self.active_tol):
            return QPStatus.COLLISION
        scaled = self._scaled and self.last_alpha < 1.0 - 1e-9
        return QPStatus.LIMITED if (self._relaxed or scaled or self.n_active) else QPStatus.OK

    def recorder(self, steps: int) -> QPRecord:
        """A :class:`QPRecord` for ``steps`` steps (closed-form comparison, status)."""
        return QPRecord.empty(steps, self.n, self.m)

    # ----------------------------------------------------------------- bounds
    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The box ``lb <= q_dot <= ub`` [rad/s] at joint position ``q`` (buffers)."""
        self.box.update(q, self._prev)
        return self.box.lb, self.box.ub

    @property
    def last_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The box of the last :meth:`solve` (buffers)."""
        return self.box.lb, self.box.ub

    def reset(self, last: np.ndarray | None = None) -> None:
        """Start a run: the previous command (for acceleration limits) is ``last`` [rad/s],
        the command actually sent before this resolver took over, or zero (at rest)."""
        self._prev = np.zeros(self.n) if last is None else np.array(last, dtype=float)

    # ------------------------------------------------------------ formulation
    def _least_squares(self, J, v, q0, reg):
        """(H, c) of 1/2 ||J x - v||^2 + 1/2 reg ||x - q0||^2 (+ lambda^2 ||x||^2), in one
        compiled call (qpik.resolvers.qp._kernels.least_squares_qp)."""
        return least_squares_qp(J, v, q0, self.damping**2 + reg, reg)

    def _solve_qp(self, J, v, q0, lb, ub):
        """The QP's minimiser, and whether the strict task had to be relaxed: the
        lexicographic solve of the module docstring, on any backend."""
        backend = self.backend
        G, h = self._G, self._h
        if not self._strict:
            H, c = self._least_squares(J, v, q0, self.weight if self.objective else 0.0)
            return backend.solve(H, c, None, None, lb, ub, True, G, h), False
        neg_q0 = self._neg_q0  # stays zero without an objective
        if self.objective is not None:
            np.negative(q0, out=neg_q0)
        b = self._b
        self._rhs[:] = v
        x = backend.solve(self._eye, neg_q0, J, b, lb, ub, False, G, h)
        if x is not None:
            return x, False
        # J x = v is infeasible under the bounds: nearest achievable task velocity first.
        H, c = self._least_squares(J, v, q0, self.stage_one_regularization)
        x1 = backend.solve(H, c, None, None, lb, ub, True, G, h)
        if x1 is None or self.n <= J.shape[0]:
            return x1, True
        self._rhs[:] = J @ x1
        x2 = backend.solve(self._eye, neg_q0, J, b, lb, ub, False, G, h)
        return (x2 if x2 is not None else x1), True

    def closed_form(self, problem: Problem, q: np.ndarray) -> np.ndarray:
        """The same QP's unconstrained optimum (the closed-form law it twins):
        Eq. 6/7 (strict, damping 0), Eq. 14 (DLS), or the weighted formula. Uses the
        ``q0_dot`` of the last :meth:`solve`."""
        return self.closed_form_batch(problem.J[None], problem.v[None], self._q0[None])[0]

    def closed_form_batch(self, J: np.ndarray, v: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """:meth:`closed_form` for a stack of steps: J (N, m, n), v (N, m), q0_dot (N, n)."""
        if self._strict:  # J^+ v + (I - J^+ J) q0_dot, Eq. 6
            J_pinv = np.linalg.pinv(J, rcond=1e-12)
            Jq0 = np.einsum("kij,kj->ki", J, q0)
            return np.einsum("kij,kj->ki", J_pinv, v - Jq0) + q0
        # (J^T J + (lambda^2 + w) I)^-1 (J^T v + w q0_dot)
        reg = self.weight if self.objective else 0.0
        H = np.einsum("kji,kjl->kil", J, J)
        H[:, range(self.n), range(self.n)] += self.damping**2 + reg
        rhs = np.einsum("kji,kj->ki", J, v) + reg * q0
        return np.linalg.solve(H, rhs[..., None])[..., 0]

    @property
    def last_q0(self) -> np.ndarray:
        """``q0_dot`` of the last :meth:`solve` (zeros without an objective)."""
        return self._q0

    # ------------------------------------------------------------------ solve
    def solve(self, problem: Problem, q: np.ndarray) -> np.ndarray:
        t0 = _clock()
        if self._fast is not None and self._fast.step(problem, q):  # the same command
            self._solved, self._relaxed, self._scaled = True, False, False
            self.solve_ns = _clock() - t0
            return self._qd
        self.box.update(q, self._prev)
        lb, ub = self.box.lb, self.box.ub
        if self.collision is not None:  # the damper rows of the pairs in range, at q
            count = self.collision.update(self.dt)
            if count:
                self._G, self._h = self.collision.G[:count], self.collision.h[:count]
            else:
                self._G = self._h = None
        if self.objective is not None:
            # J at q from the problem: no second forward kinematics for the gradient.
            self._q0 = self.objective.velocity(q, problem.J).copy()
        x = None
        self._scaled = False
        if self.scaling == "direction":
            sc = self._scaling
            q0 = self._q0 if self.objective is not None else None
            x = sc.solve(self.backend, problem.J, problem.v, q0, lb, ub, self._G, self._h)
            self._scaled = x is not None
            self.last_alpha = sc.alpha
            self._relaxed = False
        if x is None:
            x, self._relaxed = self._solve_qp(problem.J, problem.v, self._q0, lb, ub)
            if self.scaling == "direction":
                self.last_alpha = 0.0
        qd = self._qd
        # Into the box (the solver's last ~1e-10 of slack); a non-finite solution is a
        # failed solve.
        self._solved = x is not None and clip_finite(x, lb, ub, qd)
        if not self._solved:
            self._failure(problem, lb, ub)
        self.solve_ns = _clock() - t0
        if self.box.a_step is not None:
            if self._prev is None:
                self._prev = np.empty(self.n)
            self._prev[:] = qd
        return qd

    def _failure(self, problem: Problem, lb: np.ndarray, ub: np.ndarray) -> None:
        """The failure policy's command, inside the box ``[lb, ub]`` (never empty: both
        ends lie in the velocity limits and ``q_min + margin < q_max - margin``)."""
        qd = self._qd
        if self.on_failure == "abort":
            raise ControlError(f"resolver 'qp': solver {self.solver!r} found no solution")
        if self.on_failure == "hold" or self._G is not None:
            # Zero, or the nearest command to it in the bounds (with a collision row in
            # range too: zero keeps every pair where it is).
            qd[:] = 0.0
            self._failure_status = QPStatus.FAILED
        else:
            try:  # the closed-form DLS of Eq. 15 (as resolver 'dls')
                dls_velocity(problem.J, problem.v, self.fallback_damping**2, qd)
            except np.linalg.LinAlgError:  # J J^T + mu^2 I is PD for a finite J
                qd[:] = np.nan
            self._failure_status = QPStatus.FALLBACK
        if not clip_finite(qd, lb, ub, qd):
            raise NonFiniteCommand(
                f"resolver 'qp': no QP solution, and the {self.on_failure} velocity is not "
                "finite (non-finite joints, Jacobian or reference)"
            )

    def __repr__(self) -> str:
        mode = "strict" if self._strict else "weighted"
        return (
            f"QPResolver(solver={self.solver!r}, backend={self.backend.name!r}, {mode}, "
            f"damping={self.damping})"
        )
