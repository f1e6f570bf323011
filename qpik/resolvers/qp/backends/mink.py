"""The QP resolver's mink backend: each law as mink tasks, solved by ``mink.solve_ik``.

mink's variable is a displacement ``Delta q = q_dot dt``, and a task contributes
``1/2 ||cost (J Delta q + gain e)||^2``. So the law's ``J q_dot = v`` becomes a task with
Jacobian J, error ``e = -v dt`` and gain 1 (the feedforward and the feedback K e are both
inside v); the secondary objective a task with Jacobian I and error ``-q0_dot dt``, cost
``sqrt(w)``; lambda^2 is ``solve_ik``'s damping. Every term is the qpsolvers backend's
times ``dt^2``: the same minimiser. Strict priority passes the law task as a mink
equality constraint. The bounds are mink's own ``ConfigurationLimit`` (gain 1) and
``VelocityLimit``, plus an acceleration limit written as a mink ``Limit``.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any

import mink
import numpy as np

from qpik.errors import ConfigError
from qpik.resolvers.qp.backends.registry import SOLVER_OPTIONS

if TYPE_CHECKING:
    from qpik.model.robot import Robot
    from qpik.resolvers.qp.resolver import QPResolver

__all__ = ["AccelerationLimit", "LawTask", "MinkSolver", "NullspaceVelocityTask"]


class LawTask(mink.Task):
    """``J Delta q = v dt``: the law's task problem as a mink task (gain 1)."""

    def __init__(self, m: int = 6) -> None:
        super().__init__(cost=np.ones(m), gain=1.0)
        self._J = np.zeros((m, 0))
        self._e = np.zeros(m)

    def set(self, J: np.ndarray, v: np.ndarray, dt: float) -> None:
        """Load this step's Jacobian and desired task velocity."""
        self._J = J
        np.multiply(v, -dt, out=self._e)

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        return self._e

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        return self._J


class NullspaceVelocityTask(mink.Task):
    """``Delta q = q0_dot dt`` with cost ``sqrt(w)``: the secondary objective."""

    def __init__(self, n: int, weight: float) -> None:
        super().__init__(cost=np.full(n, np.sqrt(weight)), gain=1.0)
        self._I = np.eye(n)
        self._e = np.zeros(n)

    def set(self, q0_dot: np.ndarray, dt: float) -> None:
        np.multiply(q0_dot, -dt, out=self._e)

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        return self._e

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        return self._I


class AccelerationLimit(mink.Limit):
    """``|Delta q / dt - q_dot_prev| <= a_max dt`` as ``G Delta q <= h``."""

    def __init__(self, resolver: QPResolver) -> None:
        self.resolver = resolver
        n = resolver.n
        self._G = np.vstack([np.eye(n), -np.eye(n)])

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        prev = self.resolver._prev
        a_step = self.resolver._bounds.a_step
        if prev is None or a_step is None:
            return mink.Constraint()
        h = np.concatenate([(prev + a_step) * dt, -(prev - a_step) * dt])
        return mink.Constraint(G=self._G, h=h)


class MinkSolver:
    """Solves the QP resolver's problem through ``mink.solve_ik``."""

    def __init__(
        self, robot: Robot, resolver: QPResolver, solver: str, options: dict[str, Any] | None
    ) -> None:
        model = robot.model
        if model.nv != robot.n:
            raise ConfigError(
                f"resolver.backend: mink needs every joint of the model on the chain "
                f"(model has {model.nv} DoFs, the chain {robot.n}); use backend 'auto'"
            )
        self.robot = robot
        self.resolver = resolver
        self.solver = solver
        self.options = {**SOLVER_OPTIONS.get(solver, {}), **(options or {})}
        self.configuration = mink.Configuration(model)
        self.law_task = LawTask(resolver.m)
        weight = resolver.weight if resolver.objective is not None else 1.0
        self.nullspace_task = NullspaceVelocityTask(robot.n, 1.0 if resolver._strict else weight)
        self.regularization_task = NullspaceVelocityTask(robot.n, resolver.stage_one_regularization)
        lim = resolver.limits
        self.limits: list[mink.Limit] = []
        if lim.position:
            self.limits.append(
                mink.ConfigurationLimit(model, gain=1.0, min_distance_from_limits=lim.margin)
            )
        if lim.velocity:
            velocities = {
                name: v * lim.velocity_scale
                for name, v in zip(robot.joint_names, robot.v_max, strict=True)
                if np.isfinite(v)
            }
            if velocities:
                self.limits.append(mink.VelocityLimit(model, velocities))
        if lim.acceleration is not None:
            self.limits.append(AccelerationLimit(resolver))

    def _solve_ik(self, tasks, damping, constraints=None) -> np.ndarray | None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                x = mink.solve_ik(
                    self.configuration,
                    tasks,
                    self.resolver.dt,
                    self.solver,
                    damping=damping,
                    limits=self.limits,
                    constraints=constraints,
                    **self.options,
                )
            except (mink.NoSolutionFound, ValueError):
                return None
        return x if np.isfinite(x).all() else None

    def solve(self, J, v, q0, lb, ub, strict: bool) -> tuple[np.ndarray | None, bool]:
        """The QP's minimiser (a velocity; mink's Delta q / dt) and whether the strict task
        was relaxed."""
        dt = self.resolver.dt
        self.configuration.update(self.robot.data.qpos)
        self.law_task.set(J, v, dt)
        self.nullspace_task.set(q0, dt)
        if not strict:
            tasks = [self.law_task]
            if self.resolver.objective is not None:
                tasks.append(self.nullspace_task)
            return self._solve_ik(tasks, self.resolver.damping**2), False
        x = self._solve_ik([self.nullspace_task], 1e-12, constraints=[self.law_task])
        if x is not None:
            return x, False
        self.regularization_task.set(q0, dt)
        x1 = self._solve_ik([self.law_task, self.regularization_task], 1e-12)
        if x1 is None or self.robot.n <= J.shape[0]:
            return x1, True
        self.law_task.set(J, J @ x1, dt)
        x2 = self._solve_ik([self.nullspace_task], 1e-12, constraints=[self.law_task])
        return (x2 if x2 is not None else x1), True
