"""The seed's resolvers as a test drives them: a law's problem ``(J, v)`` in, joint
velocities out, through the one controller's resolver (a stack of one), and the closed
forms of Eq. 4 to 15 written out in numpy as the references they are checked against."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from qpik import Problem, Sample
from qpik.resolvers import QPLimits
from qpik.stack.one_task import one_task_resolver
from qpik.stack.tasks import Task

#: The sample a given problem's step is handed (its rows do not read it).
_SAMPLE = Sample.from_pose(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))


class GivenTask(Task):
    """The tool's task with rows the test sets: a law's problem ``J q_dot = v``."""

    type = "given"

    def __init__(self, m: int, n: int) -> None:
        super().__init__("tool", 0, 1.0)
        self.m = m
        self.J, self.v = np.zeros((m, n)), np.zeros(m)
        self.row_weights = np.ones(m)

    def rows(self, q: np.ndarray, sample: Sample) -> tuple[np.ndarray, np.ndarray]:
        return self.J, self.v

    def error_norms(self) -> tuple[float, float]:
        return math.nan, math.nan


class OneResolver:
    """A stack of one :class:`GivenTask` (and a nullspace objective) with the seed
    resolver's ``solve(problem, q)``: ``kind`` is ``inverse``, ``pinv``, ``dls`` or
    ``qp``, the other arguments those of :func:`qpik.stack.one_task.one_task_resolver`. Every
    attribute of the stack resolver reads through (``status``, ``last_closed_form``)."""

    def __init__(
        self,
        robot: Any,
        dt: float,
        kind: str = "qp",
        m: int = 6,
        objective: Any = None,
        priority: str = "strict",
        weight: float = 1e-3,
        limits: QPLimits | None = None,
        damping: float | None = None,
        collision: Any = None,
        **options: Any,
    ) -> None:
        self.robot = robot
        self.task = GivenTask(m, robot.n)
        self.stack = one_task_resolver(
            robot,
            self.task,
            dt,
            kind,
            objective=objective,
            priority=priority,
            weight=weight,
            limits=limits,
            damping=damping,
            collision=collision,
            **options,
        )
        self.stack.reset()

    def solve(self, problem: Problem, q: np.ndarray) -> np.ndarray:
        """The command [rad/s] at ``q`` for ``problem`` (the robot updated to ``q`` here)."""
        self.robot.update(q)
        self.task.J[:] = problem.J
        self.task.v[:] = problem.v
        return self.stack.solve(q, _SAMPLE)

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The joint box [rad/s] at ``q`` with no previous command (copies)."""
        box = self.stack.joint_limits.box
        box.update(q, None)
        return box.lb.copy(), box.ub.copy()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stack, name)


def pinv(J: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Eq. 7: ``J^+ v`` (Eq. 4's ``J^-1 v`` for a square, regular J)."""
    return np.linalg.pinv(J) @ v


def dls(J: np.ndarray, v: np.ndarray, lam: float) -> np.ndarray:
    """Eq. 14: ``(J^T J + lambda^2 I)^-1 J^T v``."""
    return np.linalg.solve(J.T @ J + lam**2 * np.eye(J.shape[1]), J.T @ v)


def eq6(J: np.ndarray, v: np.ndarray, q0_dot: np.ndarray) -> np.ndarray:
    """Eq. 6: ``J^+ v + (I - J^+ J) q0_dot``."""
    Jp = np.linalg.pinv(J)
    return Jp @ v + (np.eye(J.shape[1]) - Jp @ J) @ q0_dot
