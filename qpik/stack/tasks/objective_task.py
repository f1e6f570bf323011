"""The nullspace objectives of Eq. 10-11 and joint centering as tasks, and damping."""

from __future__ import annotations

import math

import numpy as np

from qpik.config.stack import DampingTaskConfig, ObjectiveTaskConfig
from qpik.errors import ConfigError
from qpik.model.objectives import OBJECTIVES, JointCentering, Manipulability, NullspaceObjective
from qpik.model.robot import Robot
from qpik.reference import Sample
from qpik.stack.context import BuildContext
from qpik.stack.tasks._kernels import (
    I_CHAIN,
    I_ID,
    I_KIND,
    I_LAW,
    OBJ_CENTERING,
    OBJ_MANIPULABILITY,
    OBJECTIVE,
)
from qpik.stack.tasks.base import CompiledOut, Task, moving_joints

__all__ = ["DampingTask", "ObjectiveTask"]


class ObjectiveTask(Task):
    """``J = I``, ``v = q0_dot = sign eta grad f(q)`` (Eq. 10, 11; joint centering).

    Below a task at priority p (this one at p + 1), the stack's closed form is
    ``J^+ v + (I - J^+ J) q0_dot``: Eq. 6 exactly.

    Args:
        name: The task's name (in the summary and the messages).
        priority: Its level, 0 the highest (see :class:`~qpik.stack.tasks.base.Task`).
        weight: Its weight inside its level, positive.
        objective: The objective (its gain eta).
    """

    type = "objective"
    config = ObjectiveTaskConfig
    error_names = ("objective", "q0_dot")

    @classmethod
    def from_config(cls, tc: ObjectiveTaskConfig, ctx: BuildContext) -> ObjectiveTask:
        """A task file's ``{type: objective}``: Eq. 10, Eq. 11 or joint centering."""
        return cls(tc.name, OBJECTIVES[tc.objective](ctx.robot, tc.gain), tc.priority, tc.weight)

    def __init__(
        self, name: str, objective: NullspaceObjective, priority: int = 1, weight: float = 1.0
    ) -> None:
        super().__init__(name, priority, weight)
        self.objective = objective
        self.n = self.m = objective.robot.n
        self.row_weights = np.ones(self.m)
        self._J = np.eye(self.n)
        self._v = np.zeros(self.n)
        self._value = 0.0

    def rows(self, q: np.ndarray, sample: Sample) -> tuple[np.ndarray, np.ndarray]:
        self._v[:] = self.objective.velocity(q, self.objective.robot.jacobian())
        return self._J, self._v

    def compiled(self, robot: Robot) -> bool:
        """Manipulability's analytic gradient (Eq. 10, a serial hinge chain) and joint
        centering have compiled rows; the condition number's (an SVD) runs in Python."""
        o = self.objective
        own = type(self).rows is ObjectiveTask.rows and o.robot is robot
        return own and (
            isinstance(o, JointCentering) or (isinstance(o, Manipulability) and o.analytic)
        )

    def pack_row(
        self, robot: Robot, it: np.ndarray, f: np.ndarray, scale: np.ndarray, out: CompiledOut
    ) -> None:
        """The task's compiled row: the tool's chain (its Jacobian, for Eq. 10), the
        objective, ``sign eta``, joint centering's centres and weights, the row scales;
        ``q0_dot`` is read from the kernel's values from now on."""
        o, n = self.objective, robot.n
        it[I_KIND], it[I_ID] = OBJECTIVE, robot.site_id
        it[I_LAW] = OBJ_MANIPULABILITY if isinstance(o, Manipulability) else OBJ_CENTERING
        it[I_CHAIN : I_CHAIN + n] = moving_joints(
            robot, int(robot.model.site_bodyid[robot.site_id])
        )
        f[0] = o.sign * o.gain
        if isinstance(o, JointCentering):
            f[1 : 1 + n], f[1 + n : 1 + 2 * n] = o.centre, o.weights
        f[1 + 2 * n : 1 + 3 * n] = scale
        self._v = out.values[:n]

    def error_norms(self) -> tuple[float, float]:
        return math.nan, float(np.linalg.norm(self._v))


class DampingTask(Task):
    """Damping lambda of its level (Eq. 12-15 per level, the singularity-robust priority).

    It adds ``lambda^2 ||P_R (q_dot - q_dot_above)||^2`` to its level, ``P_R`` the
    projector on the directions the level's own tasks move in: the level's step is the
    damped least-squares one, ``(A N)^T ((A N)(A N)^T + lambda^2 I)^-1 r``, and the
    nullspace left to the levels below is the undamped one (Chiaverini 1997). It has no
    rows and locks nothing.
    """

    type = "damping"
    config = DampingTaskConfig
    locks = False
    m = 0
    error_names = ("lambda", "lambda")

    @classmethod
    def from_config(cls, tc: DampingTaskConfig, ctx: BuildContext) -> DampingTask:
        """A task file's ``{type: damping}``: lambda of its level."""
        return cls(tc.name, tc.damping, tc.priority)

    def __init__(self, name: str, damping: float, priority: int = 0) -> None:
        super().__init__(name, priority, 1.0)
        if not math.isfinite(damping) or damping < 0:
            raise ConfigError(f"task {name!r}: damping must be >= 0, got {damping!r}")
        self.damping = float(damping)
        self.row_weights = np.ones(0)

    def rows(self, q: np.ndarray, sample: Sample) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError("a damping task has no rows")

    def error_norms(self) -> tuple[float, float]:
        return self.damping, self.damping
