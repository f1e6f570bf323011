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

Hard bounds (per joint, intersected): position limits over the step,
``(q_min + margin - q) / dt <= x <= (q_max - margin - q) / dt``; the model's velocity
limits ``|x| <= v_max``, which always win: each end of the box is clipped into
``[-v_max, v_max]``, so where a joint lies so far outside its range (a start outside,
measurement noise at a limit) that one step at ``v_max`` cannot bring it back, it moves
back at ``v_max`` and the step's status is ``recovering``; optional acceleration limits ``|x - x_prev| <= a_max dt``
against the previous command (a run starts at rest), which also cap the speed toward a
position limit to what braking at ``a_max`` can stop in time; where acceleration bounds
still conflict with the position or velocity limits, those win. The returned command is clipped into the box (removing the
solver's last 1e-10 of slack), so a bound is never crossed by rounding.

When the solver finds no solution (infeasible bounds, e.g. a start outside the limits,
or a solver failure), the step's status records it and a policy applies: ``hold`` (zero
velocity, or the command nearest zero inside the bounds where acceleration limits or a
joint moving back into its range exclude zero; status ``failed``), ``fallback`` (the closed-form DLS velocity clipped into the
box, status ``fallback``), or ``abort`` (a :class:`~qpik.errors.ControlError`). Never NaN.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np

from qpik.errors import ConfigError, ControlError, NonFiniteCommand
from qpik.laws import Problem
from qpik.model.objectives import NullspaceObjective
from qpik.model.robot import Robot
from qpik.resolvers._kernels import dls_velocity
from qpik.resolvers.base import Resolver
from qpik.resolvers.qp._kernels import acceleration_box, clip_finite, least_squares_qp, velocity_box
from qpik.resolvers.qp.backends.registry import (
    PIP_PACKAGES,
    QPBackend,
    available_solvers,
    make_backend,
)

_clock = time.perf_counter_ns


__all__ = ["STATUS_NAMES", "QPLimits", "QPResolver", "QPStatus", "check_solver"]


class QPStatus(IntEnum):
    """Per-step outcome of a QP resolver."""

    OK = 0  # solved, no bound active
    LIMITED = 1  # solved, at least one bound active
    FALLBACK = 2  # no QP solution: closed-form DLS clipped into the bounds
    FAILED = 3  # no QP solution: held (the command nearest zero inside the bounds)
    RECOVERING = 4  # a joint outside its range moves back at its velocity limit


STATUS_NAMES = {s.value: s.name.lower() for s in QPStatus}


@dataclass(frozen=True)
class QPLimits:
    """Which joint limits are hard QP bounds.

    Attributes:
        position: Position limits over the step.
        velocity: The model's velocity limits.
        acceleration: Acceleration limits [rad/s^2] (one value or one per joint) against
            the previous command, or None.
        margin: Distance kept from the position limits [rad].
        velocity_scale: Fraction of the model's velocity limits to allow, in (0, 1].
    """

    position: bool = True
    velocity: bool = True
    acceleration: float | tuple[float, ...] | None = None
    margin: float = 0.0
    velocity_scale: float = 1.0


def check_solver(solver: str) -> None:
    """Raise a one-line ConfigError if qpsolvers does not have ``solver`` installed."""
    installed = available_solvers()
    if solver in installed:
        return
    if solver in PIP_PACKAGES:
        raise ConfigError(
            f"resolver.solver: {solver!r} is not installed here (installed: "
            f"{', '.join(installed)}); install it with: pip install {PIP_PACKAGES[solver]}"
        )
    raise ConfigError(
        f"resolver.solver: unknown QP solver {solver!r}; installed: {', '.join(installed)}"
    )


@dataclass
class _Bounds:
    lb: np.ndarray
    ub: np.ndarray
    q_lo: np.ndarray = field(repr=False)
    q_hi: np.ndarray = field(repr=False)
    v_max: np.ndarray = field(repr=False)
    a_step: np.ndarray | None = field(repr=False)


class QPResolver(Resolver):
    """A law's task problem as a QP with hard joint bounds, solved each step.

    Args:
        robot: The robot (limits, and the nullspace objective's state).
        dt: Control step [s] (position limits over the step).
        solver: QP solver, by qpsolvers' name (``daqp``, ``osqp``, ``proxqp``, ...).
        backend: ``auto`` (a workspace-keeping direct call for daqp, osqp, proxqp, else
            qpsolvers), ``direct``, ``qpsolvers``, or ``mink`` (the law as mink tasks,
            solved by ``mink.solve_ik``).
        damping: lambda; 0 gives the pseudoinverse twin, > 0 the DLS twin.
        objective: Secondary objective giving ``q0_dot`` (Eq. 6, 10, 11), or None.
        priority: ``strict`` (lexicographic, Eq. 6 exactly) or ``weighted``.
        weight: w of the weighted secondary cost.
        limits: Which bounds to enforce, see :class:`QPLimits`.
        on_failure: ``hold``, ``fallback`` or ``abort``.
        fallback_damping: lambda of the fallback's closed-form DLS.
        solver_options: Solver settings replacing qpik's tuned ones.
    """

    name = "qp"
    #: Every command is checked finite here (a non-finite one takes the failure path).
    checks_finite = True
    equations = "Eq. 6-15 as QPs"
    summary = "velocity QP with hard joint bounds (daqp, osqp, proxqp, ...; mink)"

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
        m: int = 6,
    ) -> None:
        super().__init__(robot.n, m)
        if not np.isfinite(dt) or dt <= 0:
            raise ConfigError(f"QP resolver: dt must be positive, got {dt}")
        if damping < 0 or not np.isfinite(damping):
            raise ConfigError(f"resolver.damping: must be >= 0 for the QP, got {damping}")
        if priority not in ("strict", "weighted"):
            raise ConfigError(f"resolver.priority: 'strict' or 'weighted', got {priority!r}")
        if priority == "strict" and damping > 0 and objective is not None:
            raise ConfigError(
                "resolver.priority: 'strict' needs damping 0 (a damped task has one optimum, "
                "which leaves nothing for the secondary objective); use 'weighted'"
            )
        if on_failure not in ("hold", "fallback", "abort"):
            raise ConfigError(
                f"resolver.on_failure: 'hold', 'fallback' or 'abort', got {on_failure!r}"
            )
        check_solver(solver)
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
        self.backend_name = backend
        self._strict = self.damping == 0.0 and (objective is None or priority == "strict")
        if backend == "mink":
            from qpik.resolvers.qp.backends.mink import MinkSolver

            self._mink: MinkSolver | None = MinkSolver(robot, self, solver, solver_options)
            self.backend: QPBackend | None = None
        else:
            self._mink = None
            self.backend = make_backend(solver, backend, solver_options)
        self._bounds = self._make_bounds()
        self._inv_dt = 1.0 / self.dt
        bnd = self._bounds
        # The box [lb; ub] (2, n): the solver's own bound arrays where it offers them (the
        # bounds are then computed straight into the solver's input, no copy).
        task_rows = m if self._strict else 0
        buffers = None if self.backend is None else self.backend.bound_buffers(self.n, task_rows)
        if buffers is None:
            self._box = np.empty((2, self.n))
            bnd.lb, bnd.ub = self._box[0], self._box[1]
        else:
            self._box, bnd.lb, bnd.ub = buffers
        # The box in joint displacement over the step [rad], before the scaling by 1/dt.
        self._q_lohi = np.vstack([bnd.q_lo, bnd.q_hi])
        # Both ends of the box inside the velocity limits: they win over the position limits.
        self._step_floor = np.vstack([-bnd.v_max, -bnd.v_max]) * self.dt
        self._step_ceil = np.vstack([bnd.v_max, bnd.v_max]) * self.dt
        self._recovering = False  # a position bound gave way to the velocity limits
        self._gap = np.empty(self.n)
        self._gap2 = np.empty(self.n)
        self._neg_q0 = np.zeros(self.n)
        self._zeros = np.zeros(self.n)
        self._eye = np.eye(self.n)
        self._q0 = self._zeros
        self._prev: np.ndarray | None = None  # None: no previous command, no accel bound
        # Per-step outcome; the diagnostics (status, n_active) are derived from it when
        # read, outside the control step.
        self._solved = False  # the last command is the QP's solution
        self._relaxed = False  # ... of the strict task relaxed to its nearest feasible one
        self._failure_status = QPStatus.OK
        self.solve_ns = 0
        # Compile (or load) the kernels now, not in the first control step.
        lb, ub = self.bounds(robot.q_home())
        clip_finite(self._qd, lb, ub, np.empty(self.n))
        least_squares_qp(np.eye(m, self.n), np.zeros(m), self._zeros, 1.0, 0.0)
        if self.on_failure == "fallback":
            dls_velocity(np.eye(m, self.n), np.zeros(m), 1.0, np.empty(self.n))
        b = self._bounds
        if b.a_step is not None:
            acceleration_box(
                robot.q_home(), b.q_lo, b.q_hi, b.a_step, self.dt, self._qd, lb.copy(), ub.copy()
            )

    @property
    def n_active(self) -> int:
        """Bounds active at the last command (0 after a failed solve)."""
        if not self._solved:
            return 0
        active = None if self.backend is None else self.backend.last_active
        if active is None:
            gap = self._gap
            np.subtract(self._qd, self._bounds.lb, out=gap)
            np.subtract(self._bounds.ub, self._qd, out=self._gap2)
            np.minimum(gap, self._gap2, out=gap)
            active = int(np.count_nonzero(gap <= self.active_tol))
        return active

    @property
    def status(self) -> QPStatus:
        """Outcome of the last :meth:`solve`, see :class:`QPStatus`."""
        if not self._solved:
            return self._failure_status
        if self._recovering:
            return QPStatus.RECOVERING
        return QPStatus.LIMITED if (self._relaxed or self.n_active) else QPStatus.OK

    # ----------------------------------------------------------------- bounds
    def _make_bounds(self) -> _Bounds:
        r, lim = self.robot, self.limits
        n = r.n
        q_lo = r.q_min + lim.margin if lim.position else np.full(n, -np.inf)
        q_hi = r.q_max - lim.margin if lim.position else np.full(n, np.inf)
        if lim.margin < 0 or not math.isfinite(lim.margin):
            raise ConfigError(f"resolver.limits.margin: must be >= 0 [rad], got {lim.margin}")
        for name, lo, hi, a, b in zip(r.joint_names, q_lo, q_hi, r.q_min, r.q_max, strict=True):
            if lo >= hi:
                raise ConfigError(
                    f"resolver.limits.margin: {lim.margin:g} rad leaves no room in the range "
                    f"of joint {name} [{a:.4g}, {b:.4g}] rad (at most {(b - a) / 2:.4g})"
                )
        v_max = r.v_max * lim.velocity_scale if lim.velocity else np.full(n, np.inf)
        a_step = None
        if lim.acceleration is not None:
            a_step = np.broadcast_to(np.asarray(lim.acceleration, dtype=float), (n,)) * self.dt
            a_step = np.ascontiguousarray(a_step)
        return _Bounds(np.empty(n), np.empty(n), q_lo, q_hi, v_max, a_step)

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The box ``lb <= q_dot <= ub`` [rad/s] at joint position ``q`` (buffers)."""
        # Both rows at once, in one compiled call: [lb; ub] = clip([q_lo; q_hi] - q,
        # -v_max dt, v_max dt) / dt (b.lb and b.ub are the rows of
        # self._box, which may be the solver's own input arrays).
        self._recovering = velocity_box(
            q, self._q_lohi, self._step_floor, self._step_ceil, self._inv_dt, self._box
        )
        b = self._bounds
        if b.a_step is not None and self._prev is not None:
            # Braking distance to the position limits, then |q_dot - prev| <= a_max dt
            # clipped into the box (qpik.resolvers.qp._kernels.acceleration_box).
            acceleration_box(q, b.q_lo, b.q_hi, b.a_step, self.dt, self._prev, b.lb, b.ub)
        return b.lb, b.ub

    @property
    def last_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The box of the last :meth:`solve` (buffers)."""
        return self._bounds.lb, self._bounds.ub

    def reset(self) -> None:
        """Start a run at rest: the previous command (for acceleration limits) is zero."""
        self._prev = np.zeros(self.n)

    # ------------------------------------------------------------ formulation
    def _least_squares(self, J, v, q0, reg):
        """(H, c) of 1/2 ||J x - v||^2 + 1/2 reg ||x - q0||^2 (+ lambda^2 ||x||^2), in one
        compiled call (qpik.resolvers.qp._kernels.least_squares_qp)."""
        return least_squares_qp(J, v, q0, self.damping**2 + reg, reg)

    def _solve_qp(self, J, v, q0, lb, ub):
        """The QP's minimiser, and whether the strict task had to be relaxed."""
        if self._mink is not None:
            return self._mink.solve(J, v, q0, lb, ub, self._strict)
        backend = self.backend
        if not self._strict:
            H, c = self._least_squares(J, v, q0, self.weight if self.objective else 0.0)
            return backend.solve(H, c, None, None, lb, ub), False
        neg_q0 = self._neg_q0  # stays zero without an objective
        if self.objective is not None:
            np.negative(q0, out=neg_q0)
        x = backend.solve(self._eye, neg_q0, J, v, lb, ub)
        if x is not None:
            return x, False
        # J x = v is infeasible under the bounds: nearest achievable task velocity first.
        H, c = self._least_squares(J, v, q0, self.stage_one_regularization)
        x1 = backend.solve(H, c, None, None, lb, ub)
        if x1 is None or self.n <= J.shape[0]:
            return x1, True
        x2 = backend.solve(self._eye, neg_q0, J, J @ x1, lb, ub)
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
        lb, ub = self.bounds(q)
        if self.objective is not None:
            # J at q from the problem: no second forward kinematics for the gradient.
            self._q0 = self.objective.velocity(q, problem.J).copy()
        x, self._relaxed = self._solve_qp(problem.J, problem.v, self._q0, lb, ub)
        qd = self._qd
        if x is not None:
            # Into the box (the solver's last ~1e-10 of slack); a non-finite solution is a
            # failed solve.
            self._solved = clip_finite(x, lb, ub, qd)
        else:
            self._solved = False
        if not self._solved:
            self._failure(problem, lb, ub)
        self.solve_ns = _clock() - t0
        if self._bounds.a_step is not None:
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
        if self.on_failure == "hold":  # zero, or the nearest command to it in the bounds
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
        return f"QPResolver(solver={self.solver!r}, backend={self.backend_name!r}, {mode}, damping={self.damping})"
