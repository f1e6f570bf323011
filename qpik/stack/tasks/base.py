"""The task interface: rows ``(J_i, v_i)`` of one control step, a priority and a weight."""

from __future__ import annotations

import abc
import builtins
import math
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple

import numpy as np

from qpik.errors import ConfigError
from qpik.reference import Sample

if TYPE_CHECKING:
    from pydantic import BaseModel

    from qpik.laws.base import Problem
    from qpik.model.robot import Robot
    from qpik.stack.context import BuildContext

__all__ = ["CompiledOut", "Task", "moving_joints"]


def moving_joints(robot: Robot, body: int) -> np.ndarray:
    """Per chain joint of ``robot``, whether it moves MuJoCo body ``body`` (a joint of one
    of its ancestors): a compiled row's chain columns."""
    m = robot.model
    ancestors = set()
    while body > 0:
        ancestors.add(int(body))
        body = int(m.body_parentid[body])
    return np.array([int(m.jnt_bodyid[j]) in ancestors for j in robot.joint_ids])


class CompiledOut(NamedTuple):
    """Where the compiled rows kernel writes one task's step (views into its tables)."""

    J: np.ndarray  # (6, n) a frame's Jacobian, world rows
    kept: np.ndarray  # (6, n) the rows it keeps (a masked law's problem)
    values: np.ndarray  # a frame: v, the kept v, the error (V_*); a posture: its error;
    # an objective: its velocity q0_dot


class Task(abc.ABC):
    """One objective of the stack: find ``q_dot`` with ``J q_dot ~= v``.

    At each step, after the robot's :meth:`~qpik.model.robot.Robot.update` to the measured
    joints, :meth:`rows` gives the task's Jacobian ``J`` (m x n) and desired velocity
    ``v`` (m,) from its own reference. The resolver stacks the tasks of one priority level
    as ``sqrt(weight * w_r) J`` and ``sqrt(weight * w_r) v`` (``w_r``: :attr:`row_weights`),
    so that inside a level it minimises ``sum_i weight_i ||W_i^1/2 (J_i q_dot - v_i)||^2``.

    Args:
        name: The task's name (in the summary and the error messages).
        priority: Its level: 0 is the highest, then 1, 2, ... (strict: a lower level acts
            only in the optimal set of the levels above).
        weight: Its weight inside its level, positive.
    """

    #: The ``type:`` of the task in a task file.
    type: ClassVar[str]
    #: The pydantic model of its task-file entry (a ``type: Literal[...]`` field and the
    #: task's own), which :meth:`from_config` reads.
    config: ClassVar[builtins.type[BaseModel]]
    #: Rows of the problem.
    m: int
    #: Whether the level's solution locks this task's rows for the levels below (a damping
    #: task regularises its level and locks nothing).
    locks: ClassVar[bool] = True
    #: Names of the two error norms the record keeps (units in brackets).
    error_names: ClassVar[tuple[str, str]] = ("e_pos", "e_ori")

    def __init__(self, name: str, priority: int = 0, weight: float = 1.0) -> None:
        if not isinstance(priority, int) or priority < 0:
            raise ConfigError(f"task {name!r}: priority must be an integer >= 0, got {priority!r}")
        weight = float(weight)
        if not math.isfinite(weight) or weight <= 0:
            raise ConfigError(f"task {name!r}: weight must be positive, got {weight!r}")
        self.name = name
        self.priority = priority
        self.weight = weight
        #: Per-row weights w_r (m,), ones unless the task sets them.
        self.row_weights: np.ndarray = np.ones(0)

    @classmethod
    def from_config(cls, tc: Any, ctx: BuildContext) -> Task:
        """The task of its validated task-file entry ``tc`` (an instance of :attr:`config`)
        for the run ``ctx``; a value the robot cannot take raises a
        :class:`~qpik.errors.ConfigError` naming the field (``tasks.NAME.target``)."""
        raise ConfigError(f"task type {cls.type!r}: has no task-file form")

    def at_step(self, k: int) -> None:  # noqa: B027 (a hook: most tasks need no step)
        """The run's step ``k`` comes next (a task with its own track reads its sample)."""

    @abc.abstractmethod
    def rows(self, q: np.ndarray, sample: Sample) -> tuple[np.ndarray, np.ndarray]:
        """``(J, v)`` at joints ``q`` (the robot already updated there); ``sample`` is the
        run's path sample of the step (a task on the path reads it, others ignore it).
        Returns buffers that the next call overwrites."""

    def compiled(self, robot: Robot) -> bool:
        """Whether this task's rows have a compiled form on ``robot``
        (:mod:`qpik.stack.tasks.compiled`, which then calls :meth:`pack_row`); False: its
        :meth:`rows` run in Python each step."""
        return False

    def pack_row(
        self, robot: Robot, it: np.ndarray, f: np.ndarray, scale: np.ndarray, out: CompiledOut
    ) -> Problem | None:
        """Write the task into its row of the compiled tables: ``it`` (integers) and ``f``
        (floats) by the column names of :mod:`qpik.stack.tasks._kernels`, with the level's
        per-row scales ``scale``; ``out`` holds the views the kernel writes its rows,
        problem and error into. Returns the problem those views make (a frame task's), or
        None. Only for a task whose :meth:`compiled` is True."""
        raise NotImplementedError(f"task {self.name!r} has no compiled form")

    def reset(self, q: np.ndarray) -> None:  # noqa: B027 (most tasks keep no state)
        """Start a run at joints ``q`` (a target of ``start`` takes its value here)."""

    @abc.abstractmethod
    def error_norms(self) -> tuple[float, float]:
        """The two norms of the last step's task error, see :attr:`error_names`."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, priority={self.priority}, weight={self.weight:g})"
