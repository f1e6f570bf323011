"""Any number of strict priority levels: a lexicographic QP, and its closed-form twin.

The tasks of one level are stacked with their weights into ``A_k x ~= b_k`` (rows
``sqrt(w) J_i``, ``sqrt(w) v_i``). Level k is solved in the optimal set of the levels
above, with every constraint at every level. With ``x_(k-1)`` the solution so far and
``Z`` an orthonormal basis of the directions the levels above leave free (``Z = I`` at
the first level, ``E`` the locked ones, ``E Z = 0``), the SVD ``A_k Z = U S V^T`` splits
the free directions into the level's own, ``R = Z V_r`` (singular values above
``rcond ||A_k||_F``), and the rest ``N = Z V_0``. Level k's QP over the step ``d``:

    min 1/2 ||A_k d - r||^2 + 1/2 lambda_k^2 ||R^T d||^2 + 1/2 mu ||N^T d||^2 + 1/2 ||E d||^2
    s.t. E d = 0,   lb - x <= d <= ub - x,   G d <= h - G x,

with ``r = b_k - A_k x`` and ``lambda_k`` the level's damping (a damped level takes
``mu = lambda_k^2``: ``lambda_k^2 ||d||^2``, the one task's DLS QP, Eq. 12). Then
``x_k = x + d``; the rows of ``R^T`` join ``E`` and ``N`` becomes the next ``Z``. The
optimal set of a least-squares level over a convex set is the feasible ``x`` with the same
``A_k x``, so that is exactly strict priority; ``x = x_(k-1)`` is always feasible for
level k, so a level below the first never makes the problem infeasible. The
``mu ||N^T d||^2`` term makes the Hessian definite: with no bound active, ``N^T d = 0``
and mu plays no part (the first solve has mu = 1, well conditioned); where a bound or row
is active at that solution, an undamped level is solved again with mu = 1e-7, so that a
bound which forces a move in the directions N costs the level's own rows at most
mu / sigma^2 of their residual. ``E``'s term is constant where ``E d = 0``. Frozen joints
are no variables: the first level's ``Z`` leaves them out and ``E`` holds them from the
start.

**A strict level** (``lambda_k = 0``, ``A_k`` of full row rank in the free directions) is
that equality, as the one task's strict QP has it (Eq. 7 as ``J x = v``; Eq. 6 with an
objective below): ``min 1/2 ||d||^2`` s.t. ``E d = 0``, ``A_k d = r`` and the constraints,
so a bound that binds trades none of its rows. Where the box makes it infeasible, the
least-squares form with ``mu = RELAX_MU`` (1e-9) on every free direction finds the nearest
task velocity, then (directions left free) the equality runs on it, status ``limited``:
the single QP's two stages, so a strict task file and its stack of one give the same
commands. The first level's ``h - G x`` is kept (negative: a pair nearer than its
minimum, pushed apart), the levels below clip it at zero (rounding: their ``x`` meets it).
(The setup kernel carries the projector ``Z Z^T``, not ``Z``, and takes Cholesky factors
where a level is well conditioned, the SVD only near a rank loss: the same figures, see
:func:`~qpik.stack._kernels.stack_setup`. With DAQP's C path and no row constraint in the
step, the set-up and every level's QP are one compiled call, :mod:`qpik.stack._levels`.)

**The closed-form twin** where no bound is active (the task-priority pseudoinverse,
Nakamura 1987; Siciliano & Slotine 1991; damped per level, Chiaverini 1997):

    x_k = x_(k-1) + (A_k N_(k-1))^#lambda_k (b_k - A_k x_(k-1)),
    N_k = N_(k-1) - (A_k N_(k-1))^+ (A_k N_(k-1)),

``M^#lambda = M^T (M M^T + lambda^2 I)^-1`` (``M^+`` for ``lambda = 0``): for two
undamped levels ``J1^+ v1 + (J2 N1)^+ (v2 - J2 J1^+ v1)``. For one level it is Eq. 7
(pinv) or Eq. 14 (DLS), and a task at level 0 with an objective task at level 1 gives
Eq. 6. Each step has both; :attr:`StackResolver.last_closed_form` is the twin (computed
when asked where the step did not need it: a lone strict level, ``SOLVED_ALONE``).

Failure (no QP solution at the first level, which only rows ``G x <= h`` that exclude
the whole box can cause): ``resolver.on_failure``'s policies
(``hold``: zero, clipped into the box; ``fallback``: the closed form damped by at least
0.05 a level (DLS, Eq. 14, for one task), clipped into the box,
``hold`` with a row constraint; ``abort``). A lower level's solver failure keeps the
levels above (status ``limited``). Never NaN. The levels one by one in Python are
:mod:`qpik.stack.level_loop`'s.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from qpik._jit import compiled_for
from qpik.errors import NonFiniteCommand
from qpik.model.robot import Robot
from qpik.reference import Sample, Target
from qpik.resolvers.qp.backends import BackendContext, QPBackend, make_backend
from qpik.resolvers.qp.backends.daqp_c import DaqpCBackend
from qpik.resolvers.qp.status import QPStatus
from qpik.stack._kernels import work_size
from qpik.stack._levels import NON_FINITE, SOLVED_ALONE, solve_levels
from qpik.stack._step import CLOSED_FORM_NOT_FINITE
from qpik.stack.constraints import CollisionAvoidance, Constraint, JointLimits
from qpik.stack.constraints.base import intersect, stack_constraint_rows
from qpik.stack.diagnostics import StackDiagnostics
from qpik.stack.level import Level, check_exact, check_stack, frozen_joints
from qpik.stack.level_loop import CLOSED_FORM_MESSAGE, LevelLoop, fallback_setup
from qpik.stack.one_call import OneCall
from qpik.stack.scaling import level_scaling
from qpik.stack.spaces import LevelSpaces
from qpik.stack.tasks import Task
from qpik.stack.tasks.compiled import CompiledRows

__all__ = ["Level", "StackResolver"]

_clock = time.perf_counter_ns


class StackResolver(StackDiagnostics, LevelLoop):
    """Strict levels of weighted tasks under hard constraints, solved each step.

    Args:
        robot: The robot (joints, the backend's model).
        dt: Control step [s].
        tasks: The tasks; their priorities make the levels (0 first).
        constraints: Boxes and rows that hold at every level.
        solver: The QP solver, by qpsolvers' name.
        backend: How it is called (:func:`~qpik.resolvers.qp.backends.make_backend`).
        solver_options: Settings replacing qpik's tuned ones (None: those).
        qp: False: the closed form alone (resolvers ``pinv``/``dls``; no constraints).
        damping: lambda of every level without a damping task.
        rcond: Singular values below ``rcond ||A_k||_F`` count as zero (both forms).
        on_failure: ``hold``, ``fallback`` or ``abort``.
        compiled: False: each task's own ``rows``, none by :class:`CompiledRows`.
        exact: ``inverse``: a square closed form, a step that loses rank refused.
        scaling: ``direction``: the path task's level scales its feedforward
            (:mod:`qpik.stack.scaling`; the levels then one by one, in Python).
    """

    #: The form, as ``resolver.name`` names it: ``qp``, or the closed form ``inverse``,
    #: ``dls`` (damped) or ``pinv`` (set per instance).
    name = "qp"
    #: A bound counts as active within this distance [rad/s].
    active_tol = 1e-6
    #: mu of an undamped least-squares level's ``mu ||N^T d||^2`` (module docstring): 1
    #: first, then this where a bound or row is active (near lexicographic).
    null_weight, null_weight_active = 1.0, 1e-7

    def __init__(
        self,
        robot: Robot,
        dt: float,
        tasks: Sequence[Task],
        constraints: Sequence[Constraint] = (),
        solver: str = "daqp",
        backend: str = "auto",
        solver_options: dict[str, Any] | None = None,
        qp: bool = True,
        damping: float = 0.0,
        rcond: float = 1e-10,
        on_failure: str = "fallback",
        compiled: bool = True,
        exact: bool = False,
        scaling: str = "none",
    ) -> None:
        check_stack(tasks, constraints, qp, on_failure)
        self.robot, self.n, self.dt = robot, robot.n, float(dt)
        n = self.n
        self.tasks = list(tasks)
        self.levels = [
            Level(p, [t for t in tasks if t.priority == p], damping)
            for p in sorted({t.priority for t in tasks})
        ]
        self.levels = [lv for lv in self.levels if lv.m]  # a level of damping alone: nothing
        L = len(self.levels)
        starts = np.cumsum([0] + [lv.m for lv in self.levels])
        self._starts = starts.astype(np.int64)
        self._level_rows = np.diff(self._starts)  # each level's rows m_k
        self._A = np.zeros((int(starts[-1]), n))  # every level's rows, stacked
        self._b = np.zeros(int(starts[-1]))
        #: The frame and posture tasks' rows, in one compiled call (the others: their own).
        self.compiled: CompiledRows | None = None
        if compiled:
            self.compiled = CompiledRows.of_levels(robot, self.levels, starts, self._A, self._b)
        done = self.compiled.tasks if self.compiled is not None else []
        for k, lv in enumerate(self.levels):
            span = slice(starts[k], starts[k + 1])
            lv.bind(self._A[span], self._b[span], done)
        self._assembled = [lv for lv in self.levels if lv.assembles]
        self._lam2 = np.array([lv.damping**2 for lv in self.levels])
        #: ``inverse``: the levels' rows a square system, each step of full rank (Eq. 4).
        self.exact = check_exact(exact, qp, self.levels, n - len(frozen_joints(constraints)))
        self._mats = np.zeros((3, L, n, n))  # per level: H, P_N, A^T A (the setup's)
        self._Hs, self._PN, self._M = self._mats
        self._g = np.zeros((L, n))
        self._counts = np.zeros((3, L), dtype=np.int64)  # per level: rank, nullity, locked
        self._ranks, self._nulls, self._locked = self._counts
        self.constraints = list(constraints)
        self.boxes = [c for c in constraints if c.kind == "box"]
        self.row_constraints = [c for c in constraints if c.kind == "rows"]
        # Frozen joints are no variables: the first level's free directions leave them out
        # (both forms), and they are locked from the start.
        frozen = frozen_joints(constraints)
        self._free = np.ones(n, dtype=bool)
        self._free[frozen] = False
        self._P0 = np.diag(self._free.astype(float))  # the projector on the free joints
        self._nfrozen = len(frozen)
        limits = [c for c in constraints if isinstance(c, JointLimits)]
        self.joint_limits: JointLimits | None = limits[0] if limits else None
        self._box = self.joint_limits.box if self.joint_limits is not None else None
        hits = [c for c in constraints if isinstance(c, CollisionAvoidance)]
        #: The collision dampers' rows, when a constraint keeps the pairs apart (None: none).
        self.collision = hits[0].rows if hits else None
        self.qp = qp
        self.name = "qp" if qp else "inverse" if exact else "dls" if damping > 0 else "pinv"
        self.solver = solver
        self.rcond = float(rcond)
        self.on_failure = on_failure
        self.backend: QPBackend | None = None
        if qp:
            self.backend = make_backend(
                solver, backend, solver_options, BackendContext(n, n, self.dt, robot.model)
            )
        rows = sum(len(c.G) for c in self.row_constraints) if self.row_constraints else 0
        self._G = np.zeros((rows, n))
        self._h = np.zeros(rows)
        self._p = 0  # rows this step
        self._collision_rows: slice | None = None  # the collision constraint's, this step
        self.lb, self.ub = np.full(n, -np.inf), np.full(n, np.inf)
        if len(self.boxes) == 1:  # the box itself (updated in place by its constraint)
            self.lb, self.ub = self.boxes[0].lb, self.boxes[0].ub
        # A level's box on its step d, [lb - x; ub - x], then (a strict level's) its
        # equality rows' right side; and those rows, [E; A_k].
        self._bounds = np.zeros((2, 2 * n))
        self._lbd, self._ubd = self._bounds[0, :n], self._bounds[1, :n]
        self._Hq = np.zeros((n, n))  # a level's Hessian, as given to the solver
        self._Aeq = np.zeros((n, n))
        # DAQP's C path: every level in one compiled call (no row constraints this step),
        # with a workspace per count of locked rows; else the backend's solve.
        self._levels: LevelSpaces | None = None
        if isinstance(self.backend, DaqpCBackend):
            self._levels = LevelSpaces(self.backend, n)
        self._E = np.zeros((n, n))
        self._zeros = np.zeros(n)
        self._x = np.zeros(n)
        self._cf = np.zeros(n)
        self._H = np.zeros((n, n))
        self._c = np.zeros(n)
        self._qd = np.zeros(n)
        self._prev: np.ndarray | None = None  # the previous command (None: none yet) ...
        self._prev_buf = np.zeros(n)  # ... always in this buffer (a kernel reads it in place)
        self._needs_prev = any(getattr(c, "uses_previous", False) for c in constraints)
        self._failure_status = QPStatus.OK
        self._solved = True
        self.failed_levels = 0  # lower levels whose solver failed at the last step
        self.level_status = np.zeros(L, dtype=np.int64)
        self.solve_ns = 0
        self._E[: self._nfrozen] = np.eye(n)[frozen]  # locked from the start, every step
        self._twin_due = False  # the last step's closed form is not computed yet
        self._work = np.zeros(work_size(len(self._A), n))  # the set-up's scratch
        # stack_setup's arguments, then solve_levels' but the workspaces (buffers, made once).
        self._setup_args = (
            self._A,
            self._b,
            self._starts,
            self._lam2,
            self.null_weight,
            self.rcond,
            self._P0,
            n - self._nfrozen,
            self._E,
            self._nfrozen,
            self._cf,
            self._mats,
            self._g,
            self._counts,
            self._work,
            False,  # (cf_only: the QP's matrices too)
        )
        self._fallback_args = fallback_setup(self._setup_args) if on_failure == "fallback" else None
        self._level_args: tuple[Any, ...] = (
            *self._setup_args[:15],
            self._x,
            self.lb,
            self.ub,
            self._free,
            self.active_tol,
            self.null_weight_active,
        )
        # Compile (or load) the kernels now, not in the first control step.
        self._setup()
        if self._levels is not None:  # (its arguments: this resolver's own buffers)
            sp = self._levels
            self._level_args += (sp.spaces, sp.addresses, self.level_status)
            self._solve_all = compiled_for(solve_levels, *self._level_args)  # (no rows: idle)
        #: Direction scaling of the path task's level (None: none); its step's alpha.
        self.scaling, self._scaled_level = level_scaling(scaling, self.backend, self.levels, n)
        #: The whole step in one compiled call, where the stack allows (None: it does not;
        #: a scaled level is solved in the loop, so none is built for it).
        self.one_call = None
        if self.scaling is None:
            self.one_call = OneCall.of(
                self.compiled,
                bool(self._assembled),
                self.constraints,
                self.qp,
                self._level_args,
                self._levels,
                self.level_status,
                self._qd,
                self._prev_buf,
                self._needs_prev,
            )
            if self.one_call is not None and self._box is not None:  # (the kernel writes it)
                self._box.share_recovering(self.one_call.res[1:2])
        self._warm_loop()

    # ----------------------------------------------------------- run control
    def reset(self, last: np.ndarray | None = None) -> None:
        """Start a run from the command ``last`` [rad/s] sent before (None: at rest)."""
        self._prev = self._prev_buf
        self._prev[:] = 0.0 if last is None else np.asarray(last, dtype=float)
        for c in self.constraints:
            c.reset()

    # ----------------------------------------------------------- constraints
    def _constraints(self, q: np.ndarray) -> None:
        lb, ub = self.lb, self.ub
        for c in self.constraints:
            c.update(q, self._prev)
        if len(self.boxes) != 1:  # (one box: lb, ub are its own arrays, never empty)
            intersect(self.boxes, self.joint_limits, lb, ub)
        if self.row_constraints:  # stacked, the collision rows marked
            self._p, self._collision_rows = stack_constraint_rows(
                self.row_constraints, self._G, self._h, CollisionAvoidance
            )

    # ----------------------------------------------------------------- solve
    def solve(self, q: np.ndarray, sample: Sample | Target) -> np.ndarray:
        """Joint velocity [rad/s] at joints ``q`` for the run's path sample, the robot
        updated at ``q`` first (in the one compiled call where the step has one). Returns
        a buffer that the next call overwrites."""
        t0 = _clock()
        self.failed_levels = 0
        self._twin_due = False
        one = self.one_call
        if one is not None:  # (never with scaling: a scaled stack has no one-call step)
            code = one.run(q, sample, self._prev is not None)
            if code == SOLVED_ALONE:  # the single task's step: nothing more to decide
                # (a QP's closed-form twin is computed on asking; a closed form's is _cf)
                self._twin_due, self._solved = self.qp, True
                self._prev = self._prev_buf if self._needs_prev else self._prev
                self.solve_ns = _clock() - t0
                return self._qd
            if self._one_step(one, code):
                self.solve_ns = _clock() - t0
                return self._qd
        if self.scaling is not None:
            self.scaling.take(sample)
        if one is None:
            self.robot.update(q)
            self._separate(q, sample)
        qd = self._qd
        if not self.qp:
            self._full_rank()
            qd[:] = self._cf
            if not math.isfinite(qd @ qd):  # (a QP's x is finite: advance keeps it so)
                raise NonFiniteCommand(CLOSED_FORM_MESSAGE)
        elif self._solved:
            qd[:] = self._x
        else:
            self._failure()
        self.solve_ns = _clock() - t0
        if self._needs_prev:
            self._prev = self._prev_buf
            self._prev[:] = qd
        return qd

    def _one_step(self, one: OneCall, code: int) -> bool:
        """After the one-call step (:class:`~qpik.stack.one_call.OneCall`) returned ``code``
        (not ``SOLVED_ALONE``, which :meth:`solve` ends on): whether it wrote the command
        (and the previous one), else the first level failed (the failure policy's to write).

        Raises:
            NonFiniteCommand: A task's rows, or the closed form, are not finite.
            SingularConfiguration: An angle-axis task's L is singular (Eq. 18).
        """
        if code < -1:
            if code == CLOSED_FORM_NOT_FINITE:
                raise NonFiniteCommand(CLOSED_FORM_MESSAGE)
            self._non_finite()
        if self._needs_prev:
            self._prev = self._prev_buf
        if not self.qp:
            self._solved = True
            self._full_rank()
            return True
        self._levels_done(code)
        return code != 0

    def _separate(self, q: np.ndarray, sample: Sample | Target) -> None:
        """The step in separate calls: the rows (compiled, then each task's own), the
        constraints, the levels (in one compiled call where no row constraint is in range,
        else one by one)."""
        if self.compiled is not None:
            self.compiled.run(q, sample)
        for level in self._assembled:
            level.assemble(q, sample)
        if self.qp:
            self._constraints(q)
        if self._levels is not None and not self._p and self.scaling is None:  # in one call
            failed = self._solve_all(*self._level_args)  # solve_levels, compiled for them
            if failed == NON_FINITE:
                self._non_finite()
            self._levels_done(failed)
        else:
            count = self._setup()  # factorisations, the closed form, each level's QP data
            if count < 0:
                self._non_finite()
            self._loop(count)
