"""What the batch run, the physics plant, the benchmark and the service drive: a
controller, ``step(q, sample) -> q_dot`` [rad/s] once a control step.

The one controller, :class:`~qpik.stack.StackController` (a stack of tasks; a ``law:``
task file's one law, Eq. 2-27, is a stack of one), is one; the builders
(:func:`qpik.build.build_controller`) return this type, so a caller relies on nothing
else of it (a test's or a user's own controller may be one too).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, Protocol, runtime_checkable

import numpy as np

from qpik.laws import Law, Problem
from qpik.model.robot import Robot
from qpik.reference import Sample, Target

__all__ = ["ControllerLike", "warm_up_steps"]


@runtime_checkable
class ControllerLike(Protocol):
    """A controller as its drivers see it."""

    robot: Robot
    #: The law on the path's frame (its rows, gains and representation).
    law: Law
    #: What turns the law's problem (or the stack's) into joint velocities.
    resolver: Any
    #: The law's problem of the last step (None before the first).
    last_problem: Problem | None

    def reset(self, last: np.ndarray | None = None) -> None:
        """Start a run from the command ``last`` [rad/s] sent before (None: at rest)."""

    def at_step(self, k: int) -> None:
        """The run's step ``k`` is next (a task on a path of its own reads sample ``k``)."""

    def step(self, q: np.ndarray, sample: Sample | Target) -> np.ndarray:
        """The joint velocities [rad/s] at joints ``q`` [rad] for the step's sample."""

    def goal_error(self, sample: Sample) -> tuple[float, float]:
        """``(e_pos [m], e_ori [rad])`` of the path's frame to a goal, on the rows kept."""

    def address(self, name: str | None) -> bool:
        """Let the samples move frame task ``name`` (None: the path's); whether it changed."""

    @property
    def path_frame(self) -> Any:
        """The frame the samples move (the tool, or another frame task's)."""

    @property
    def solve_ns(self) -> int:
        """[ns] the resolver's share of the last step."""


def warm_up_steps(controller: ControllerLike, q0: np.ndarray) -> Iterator[None]:
    """Three steps of ``controller`` holding the pose at ``q0``, one per ``next`` (so that
    a loop can take them between its own steps), then a reset: the controller starts as if
    new, every kernel it calls compiled and warm."""
    r = controller.robot
    r.update(q0)
    sample = Sample.from_pose(r.position, r.quat())  # copies both
    for i in range(3):
        if i:
            yield
        r.update(q0)
        controller.step(q0, sample)
    controller.reset()
