"""The stack controller: every task's rows and the stack resolver, one call per step."""

from __future__ import annotations

import numpy as np

from qpik.errors import InvalidArgument, InvalidTarget, QpikError
from qpik.laws import Problem
from qpik.model.frames import Frame
from qpik.model.robot import Robot
from qpik.model.rotations import quat_mul
from qpik.reference import Reference, Sample, Target
from qpik.stack.resolver import StackResolver
from qpik.stack.tasks import FrameTask, HeldFrameTask, RelativeFrameTask

__all__ = ["Controller", "StackController"]

#: The step's check of ``q``, by identity (a third of the cost of isinstance and kind).
_NDARRAY, _FLOAT64 = np.ndarray, np.dtype(np.float64)


class StackController:
    """``step(q, sample) -> q_dot`` for a stack of tasks: the one controller (``qpik.Controller``).
    A ``law:`` task file's one law is a stack of one (:func:`~qpik.stack.one_task.one_task`);
    the batch run, the physics plant, the service and the recording drive it alike.

    The task that follows the run's path (a :class:`~qpik.stack.tasks.FrameTask` on the
    tool with no fixed target) is the *path task*: its law's problem is the step's
    ``last_problem``, whose error the recording keeps as ``e_pos``/``e_ori``.

    Args:
        robot: The robot. resolver: The stack (its tasks and constraints).
    """

    def __init__(self, robot: Robot, resolver: StackResolver) -> None:
        if not isinstance(resolver, StackResolver):
            raise InvalidArgument("StackController: resolver must be a qpik.stack.StackResolver")
        self.robot = robot
        self.resolver = resolver
        self.tasks = resolver.tasks
        path = [t for t in self.tasks if isinstance(t, FrameTask) and t.follows_path]
        if len(path) != 1:
            raise InvalidArgument(
                f"StackController: exactly one frame task follows the path, got {len(path)}"
            )
        self.path_task: FrameTask = path[0]
        self._path_default = self.path_task  # the task file's path task
        #: The frame tasks a request may name (those on no track of their own).
        self._addressable = {
            t.name: t for t in self.tasks if isinstance(t, FrameTask) and t.track is None
        }
        self.law = self.path_task.law
        self.last_problem: Problem | None = None
        self._fresh = True
        self._q_shape = (robot.n,)  # (the step's check of q, made once)

    def reset(self, last: np.ndarray | None = None) -> None:
        """Start a run from the command ``last`` [rad/s] sent before (None: at rest); each
        task takes its start value (a ``start`` target) at the first step's joints."""
        self.last_problem = None
        self.resolver.reset(last)
        self._fresh = True

    def start_goals(self, reference: Reference, q: np.ndarray, top: bool = False) -> list:
        """What the start must reach beside the tool's first pose, for
        :func:`~qpik.run.start.solve_frames`: each track's first pose (in its law's rows),
        each fixed target's given parts (its position, orientation or both), and each relative task's given pose of A, placed on B as B is at the tool's start
        ``q`` (a handover starts in its grip). Empty when no task asks for more; else the
        path task's first pose comes first. ``top``: the tasks of the path task's level
        only (the lower levels' goals may not be reachable with it)."""
        goals: list = []
        self.robot.update(q)
        for t in self.tasks:
            if top and t.priority != self.path_task.priority:
                continue
            if isinstance(t, FrameTask) and t.track is not None:
                goals.append((t.frame, t.track.position[0], t.track.quat[0], t.law.rows))
            elif isinstance(t, HeldFrameTask) and t.target is not None:  # the parts given
                rows = t.given_rows()
                if len(rows):
                    goals.append((t.frame, t.target.position, t.target.quat, rows))
            elif isinstance(t, RelativeFrameTask) and t.fixed:
                b = t.b
                position = b.position + b.rotation @ t.p_d
                quat = quat_mul(b.quat(), t.q_d)
                goals.append((t.a, position, quat, None))
        if not goals:
            return []
        return [(self.robot, reference.position[0], reference.quat[0], self.law.rows), *goals]

    @property
    def solve_ns(self) -> int:
        """[ns] The resolver's share of the last step (its own clock)."""
        return self.resolver.solve_ns

    def goal_error(self, sample: Sample) -> tuple[float, float]:
        """``(e_pos [m], e_ori [rad])`` of the path task's frame to a request's goal
        ``sample`` at the robot's last update, on the rows the task keeps: its law's mask
        in world axes, or its mask in the frame's own axes (``mask_axes: local``); NaN
        without orientation rows."""
        return self.path_task.goal_error(sample.position, sample.quat)

    @property
    def path_frame(self) -> Robot | Frame:
        """The frame the requests' samples move: the path task's (the tool, or the frame
        of the task :meth:`address` named)."""
        return self.path_task.frame

    def address(self, name: str | None) -> bool:
        """Let the samples given to :meth:`step` move frame task ``name`` from now (None:
        the task file's path task). The task that followed them before holds its frame's
        pose of the robot's last update; the named one drops its own target. Returns
        whether the task changed.

        Raises:
            InvalidArgument: No frame task of that name (the frame tasks named).
        """
        task = self._path_default
        if name is not None:
            frames = self._addressable
            if name not in frames:
                raise InvalidArgument(
                    f"task {name!r}: not a frame task of the stack (its frame tasks: "
                    f"{', '.join(frames)})"
                )
            task = frames[name]
        old = self.path_task
        if task is old:
            return False
        frame = old.frame
        old.set_target(frame.position, frame.quat())  # held there
        task.follow_path()
        self.path_task, self.law = task, task.law
        return True

    def at_step(self, k: int) -> None:
        """The run's step ``k`` comes next: the tasks on their own tracks read sample ``k``."""
        for task in self.tasks:
            task.at_step(k)

    def step(self, q: np.ndarray, sample: Sample | Target) -> np.ndarray:
        """Joint velocity command [rad/s] at measured joints ``q``; ``sample`` is the run's
        path sample. Returns a buffer that the next call overwrites.

        Raises:
            NonFiniteCommand: The command would contain NaN or inf (it is never returned).
            InvalidArgument: ``q`` is not ``n`` joint positions [rad].
        """
        if q.__class__ is not _NDARRAY or q.dtype is not _FLOAT64 or q.shape != self._q_shape:
            q = self._checked(q)
        if self._fresh:
            for task in self.tasks:
                task.reset(q)
            self._fresh = False
        # The resolver updates the robot at q. The try is free on the happy path; a wrong
        # target is named, not a numba error.
        try:
            qd = self.resolver.solve(q, sample)
        except QpikError:
            raise
        except Exception:
            _check_target(sample)
            raise
        self.last_problem = self.path_task.last_problem
        return qd  # (finite: the resolver raises NonFiniteCommand before any other)

    def _checked(self, q: object) -> np.ndarray:
        """``q`` that is not a float64 array of shape (n,) (the step's check): another
        float array of that shape as a C-ordered float64 copy (not a new compiled form of
        the step for its dtype or strides: seconds of compiling), else the error."""
        if not isinstance(q, np.ndarray) or q.shape != self._q_shape or q.dtype.kind != "f":
            raise InvalidArgument(self._q_message(q))
        return np.ascontiguousarray(q, dtype=np.float64)

    def _q_message(self, q: object) -> str:
        n, shape = self.robot.n, getattr(q, "shape", None)
        return (
            f"Controller.step: q must be {n} joint positions [rad] as a float array of shape "
            f"({n},), got {type(q).__name__}" + (f" of shape {shape}" if shape else "")
        )

    def __repr__(self) -> str:
        return f"StackController({self.resolver!r})"


def _check_target(sample: object) -> None:
    """Raise the error that names a step's target that is not a Sample or Target."""
    for name, size in (("position", 3), ("quat", 4), ("twist", 6)):
        value = getattr(sample, name, None)
        if not isinstance(value, np.ndarray) or value.shape != (size,):
            raise InvalidTarget(
                f"Controller.step: the target must be a qpik.Sample or qpik.Target (its "
                f"{name} an array of shape ({size},)), got {type(sample).__name__}"
            )


#: The one controller's public name, ``qpik.Controller``.
Controller = StackController
