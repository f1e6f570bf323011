"""A frame's pose in any of the seed's four error representations (Eq. 2, 4, 23, 26)."""

from __future__ import annotations

import math

import numpy as np

from qpik.errors import ConfigError
from qpik.laws import Law
from qpik.laws.base import Problem
from qpik.model.frames import Frame
from qpik.reference import Reference, Sample
from qpik.stack.tasks.base import Task

__all__ = ["FrameTask", "HeldFrameTask"]


class FrameTask(Task):
    """Track a pose with a frame: the rows are the law's problem ``(J, v = x_d' + K e)``.

    The law (open loop, Euler, angle-axis or quaternion, with its gains and mask) is built
    on the frame: the robot itself for its tool, or a :class:`~qpik.model.frames.Frame`.

    Args:
        name, priority, weight: See :class:`~qpik.stack.tasks.base.Task`.
        law: The law on the frame.
        target: A fixed pose (a :class:`~qpik.reference.Sample`, its twist the
            feedforward), or None to follow the run's path sample of each step.
        track: The task's own path instead (a :class:`~qpik.reference.Reference` at the
            run's period, e.g. a second arm's tool): step ``k`` tracks its sample ``k``
            (the last one after its end), ``k`` set by :meth:`at_step`.
    """

    type = "frame"

    def __init__(
        self, name: str, law: Law, target: Sample | None = None, priority: int = 0,
        weight: float = 1.0, track: Reference | None = None,
    ) -> None:  # fmt: skip
        super().__init__(name, priority, weight)
        if target is not None and track is not None:
            raise ConfigError(f"task {name!r}: a fixed target or a track, not both")
        self.law = law
        self.frame = law.robot
        self.target = target
        self.track = track
        self.k = 0  # the step whose track sample the rows read
        self.m = law.m
        self.row_weights = np.ones(self.m)
        self.last_problem: Problem | None = None
        self._error = np.zeros(6)
        # The error rows the task keeps (its law's mask): the norms measure those only.
        self._kept = np.ones(6) if law.mask is None else np.asarray(law.mask, dtype=float)

    @property
    def follows_path(self) -> bool:
        """Whether the task tracks the run's path (else its fixed target or its track)."""
        return self.target is None and self.track is None

    def at_step(self, k: int) -> None:
        """The run's step ``k``: a task on a track reads its sample ``k`` next."""
        self.k = k

    def rows(self, q: np.ndarray, sample: Sample) -> tuple[np.ndarray, np.ndarray]:
        if self.track is not None:
            sample = self.track.sample(min(self.k, len(self.track) - 1))
        elif self.target is not None:
            sample = self.target
        problem = self.law.problem(sample)
        self.last_problem = problem
        return problem.J, problem.v

    def error_norms(self) -> tuple[float, float]:
        e = self.last_problem.error if self.last_problem is not None else self._error
        kept = self._kept
        return (
            float(np.sqrt(np.sum((e[:3] * kept[:3]) ** 2))),
            float(np.sqrt(np.sum((e[3:] * kept[3:]) ** 2))) if kept[3:].any() else math.nan,
        )


class HeldFrameTask(FrameTask):
    """A frame task on a fixed pose. A part not given, the position or the orientation
    (both, for a task file's ``target: start``), is the frame's own at the run's start
    (:meth:`reset`): the task holds it there.

    Args:
        name, law, priority, weight: See :class:`FrameTask`.
        position: [m] the target position, or None. quat: ``[w, x, y, z]``, or None.
    """

    def __init__(
        self, name: str, law: Law, position: np.ndarray | None = None,
        quat: np.ndarray | None = None, priority: int = 0, weight: float = 1.0,
    ) -> None:  # fmt: skip
        target = Sample.from_pose(
            np.zeros(3) if position is None else np.asarray(position, dtype=float),
            np.array([1.0, 0, 0, 0]) if quat is None else np.asarray(quat, dtype=float),
        )
        super().__init__(name, law, target, priority, weight)
        self._hold_position, self._hold_quat = position is None, quat is None

    def reset(self, q: np.ndarray) -> None:
        if self.target is None or not (self._hold_position or self._hold_quat):
            return  # (no target: a service's request moves it, see StackController.address)
        robot = self.frame.robot if isinstance(self.frame, Frame) else self.frame
        robot.update(q)
        assert self.target is not None
        if self._hold_position:
            self.target.position[:] = self.frame.position
        if self._hold_quat:
            self.frame.quat(self.target.quat)
