"""A frame's pose in any of the seed's four error representations (Eq. 2, 4, 23, 26)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from qpik.config.reference import WaypointsReferenceConfig
from qpik.config.stack import FrameTaskConfig
from qpik.errors import ConfigError
from qpik.laws import LAWS, EulerLaw, Law
from qpik.laws.base import Problem
from qpik.model.frames import Frame, GoalError
from qpik.model.robot import Robot
from qpik.reference import Reference, Sample, Target
from qpik.stack.context import BuildContext, pose_target, refield
from qpik.stack.tasks._kernels import (
    F_K,
    F_MIN_DET,
    F_SCALE,
    FRAME_BODY,
    FRAME_SITE,
    I_CHAIN,
    I_ID,
    I_KIND,
    I_LAW,
    I_LOCAL,
    I_ROWS,
    LAW_ANGLE_AXIS,
    LAW_EULER,
    LAW_QUATERNION,
    V_E,
    V_KEPT,
    V_V,
)
from qpik.stack.tasks.base import CompiledOut, Task, moving_joints

__all__ = ["FrameTask", "HeldFrameTask"]

#: The laws with a compiled form, by their code in the compiled table (the open loop is
#: the quaternion law's rows without the error term: its gains are zero).
_LAWS = {
    "quaternion": LAW_QUATERNION,
    "open_loop": LAW_QUATERNION,
    "angle_axis": LAW_ANGLE_AXIS,
    "euler": LAW_EULER,
}


class FrameTask(Task):
    """Track a pose with a frame: the rows are the law's problem ``(J, v = x_d' + K e)``.

    The law (open loop, Euler, angle-axis or quaternion, with its gains and mask) is built
    on the frame: the robot itself for its tool, or a :class:`~qpik.model.frames.Frame`.

    Args:
        name: The task's name (in the summary and the messages).
        priority: Its level, 0 the highest (see :class:`~qpik.stack.tasks.base.Task`).
        weight: Its weight inside its level, positive.
        law: The law on the frame.
        target: A fixed pose (a :class:`~qpik.reference.Sample`, its twist the
            feedforward), or None to follow the run's path sample of each step.
        track: The task's own path instead (a :class:`~qpik.reference.Reference` at the
            run's period, e.g. a second arm's tool): step ``k`` tracks its sample ``k``
            (the last one after its end), ``k`` set by :meth:`at_step`.
        local_mask: Rows ``[x, y, z, rx, ry, rz]`` to keep in the frame's own axes, for a
            law without a mask of its own on world rows (open loop, angle-axis,
            quaternion): the rows are ``blkdiag(R^T, R^T) (J, v)`` at the step's pose, so
            that a tool may turn freely about its own approach axis (``[1, 1, 1, 1, 1,
            0]``) wherever that axis points.
    """

    type = "frame"
    config = FrameTaskConfig

    @classmethod
    def from_config(cls, tc: FrameTaskConfig, ctx: BuildContext) -> FrameTask:
        """A task file's ``{type: frame}``: the law (the entry's, else the file's) on its
        frame, toward the run's path, a pose held, or a path of its own."""
        where = f"tasks.{tc.name}"
        cfg = ctx.cfg
        local = tc.mask_axes == "local"
        lc = cfg.path_law() if tc.target == "path" else (tc.law or cfg.law)
        if local and lc.mask is None:
            raise ConfigError(f"{where}.mask_axes: local needs a law.mask (the rows to keep)")
        local_mask = lc.mask if local else None
        frame = ctx.frame(tc.frame, f"{where}.frame")
        track = None
        if isinstance(tc.target, WaypointsReferenceConfig):
            track = ctx.track(tc, frame, f"{where}.target")
        try:
            if tc.target == "path" and not local:
                law = ctx.path_law
            else:  # (a mask in the frame's axes: the law on all six world rows)
                mask = None if local else lc.mask
                law = LAWS[lc.name](frame, ctx.gains(lc.gains()), mask=mask)
            if tc.target == "path":
                return cls(tc.name, law, None, tc.priority, tc.weight, local_mask=local_mask)
            if track is not None:
                return cls(tc.name, law, None, tc.priority, tc.weight, track, local_mask)
            p, quat = pose_target(tc.target)
            return HeldFrameTask(tc.name, law, p, quat, tc.priority, tc.weight, local_mask)
        except ConfigError as exc:
            raise refield(f"{where}.mask_axes", exc) from None

    def __init__(
        self,
        name: str,
        law: Law,
        target: Sample | None = None,
        priority: int = 0,
        weight: float = 1.0,
        track: Reference | None = None,
        local_mask: Sequence[int] | None = None,
    ) -> None:
        super().__init__(name, priority, weight)
        if target is not None and track is not None:
            raise ConfigError(f"task {name!r}: a fixed target or a track, not both")
        self._local: np.ndarray | None = None  # the rows kept in the frame's axes
        if local_mask is not None:
            if law.mask is not None or law.name == "euler":
                raise ConfigError(
                    f"task {name!r}: a mask in the frame's axes needs a law on world rows "
                    "without a mask of its own (open_loop, angle_axis or quaternion)"
                )
            self._local = np.flatnonzero(np.asarray(local_mask))
            if len(self._local) == 0:
                raise ConfigError(f"task {name!r}: the mask keeps no row")
        self.law = law
        self.frame = law.robot
        self._target: Sample | Target | None = None
        self.target = target
        self._own: Target | None = None  # set_target's buffers, made at its first call
        self.track = track
        self.k = 0  # the step whose track sample the rows read
        self.m = law.m if self._local is None else len(self._local)
        self.row_weights = np.ones(self.m)
        self.last_problem: Problem | None = None
        self._error = np.zeros(6)
        #: The error rows the task keeps (its law's mask, 1/0): the norms measure those only.
        self.kept = np.ones(6) if law.mask is None else np.asarray(law.mask, dtype=float)
        if self._local is not None:
            self.kept = np.zeros(6)
            self.kept[self._local] = 1.0
        #: The frame's error to a request's goal, on the rows the task keeps (its axes).
        self.goal_error = GoalError(law.robot, self.kept, local=self._local is not None)
        n = law.robot.n
        self._J6, self._v6 = np.zeros((6, n)), np.zeros(6)  # the rows in the frame's axes
        self._J, self._v = np.zeros((self.m, n)), np.zeros(self.m)
        self._e6 = np.zeros(6)

    #: How many times any frame task's :attr:`target` was set (the compiled rows read
    #: their goals anew only when it moved: :meth:`CompiledRows.prepare`).
    target_changes = 0

    @property
    def target(self) -> Sample | Target | None:
        """The pose held (a Sample or the task's own Target), or None: the path's sample.
        Move it with :meth:`set_target` (a copy, checked) and :meth:`follow_path`."""
        return self._target

    @target.setter
    def target(self, value: Sample | Target | None) -> None:
        self._target = value
        FrameTask.target_changes += 1

    def set_target(
        self, position: np.ndarray, quat: np.ndarray, twist: np.ndarray | None = None
    ) -> None:
        """Hold a fixed pose from now: ``position`` [m], ``quat`` ``[w, x, y, z]``
        (normalised) and the feedforward ``twist`` ``[p_dot; omega]`` (default zero),
        copied into the task's own :class:`~qpik.reference.Target` after its checks, so
        the rows (compiled or not) never read an array the caller goes on changing.

        Raises:
            InvalidTarget: A non-finite value, a zero quaternion or a wrong shape (the
                task keeps what it tracked).
            ConfigError: The task follows a track of its own.
        """
        if self.track is not None:
            raise ConfigError(f"task {self.name!r}: it follows its own track, not a target")
        if self._own is None:
            self._own = Target(position, quat, twist)  # (checked before it is kept)
        else:
            self._own.set(position, quat, twist)
        self.target = self._own

    def follow_path(self) -> None:
        """Track the run's path sample of each step from now (no fixed target)."""
        self.target = None

    def compiled(self, robot: Robot) -> bool:
        """A frame task of any of the four laws, on ``robot`` or one of its frames, has
        compiled rows (a subclass with rows of its own has not)."""
        frame = self.frame
        on_robot = frame is robot or getattr(frame, "robot", None) is robot
        return type(self).rows is FrameTask.rows and self.law.name in _LAWS and on_robot

    def pack_row(
        self, robot: Robot, it: np.ndarray, f: np.ndarray, scale: np.ndarray, out: CompiledOut
    ) -> Problem:
        """The task's compiled row: its frame (a site or a body, the joints of its chain),
        its law and rows (world, masked, or in the frame's axes), K, the row scales; the
        problem the kernel's views make (the law's masked rows where it has a mask)."""
        frame, law, m = self.frame, self.law, robot.model
        if isinstance(frame, Frame):
            it[I_KIND] = FRAME_SITE if frame.kind == "site" else FRAME_BODY
            it[I_ID] = frame.id
            body = m.site_bodyid[frame.id] if frame.kind == "site" else frame.id
        else:
            it[I_KIND], it[I_ID] = FRAME_SITE, robot.site_id
            body = m.site_bodyid[robot.site_id]
        it[I_LAW] = _LAWS[law.name]
        it[I_CHAIN : I_CHAIN + robot.n] = moving_joints(robot, int(body))
        local = self.local_mask
        rows = local if local is not None else law.rows
        rows = np.arange(6) if rows is None else rows
        it[I_LOCAL] = local is not None
        it[I_ROWS : I_ROWS + len(rows)] = rows
        f[F_K : F_K + 6] = law.k
        f[F_SCALE : F_SCALE + len(rows)] = scale
        f[F_MIN_DET] = law.euler_damping if isinstance(law, EulerLaw) else law.min_det_l
        val = out.values
        e = val[V_E : V_E + 6]
        if law.rows is not None:  # the law's masked problem: its rows, the full error
            return Problem(out.kept[: len(rows)], val[V_KEPT : V_KEPT + len(rows)], e)
        return Problem(out.J, val[V_V : V_V + 6], e)

    @property
    def local_mask(self) -> np.ndarray | None:
        """The rows kept in the frame's own axes (indices), or None (a mask on world rows)."""
        return self._local

    @property
    def follows_path(self) -> bool:
        """Whether the task tracks the run's path (else its fixed target or its track)."""
        return self.target is None and self.track is None

    def at_step(self, k: int) -> None:
        """The run's step ``k``: a task on a track reads its sample ``k`` next."""
        self.k = k

    def goal(self, sample: Sample | Target) -> Sample | Target:
        """The pose the rows track this step: the track's sample of the step, the fixed
        target, or the run's path ``sample``."""
        if self.track is not None:
            return self.track.sample(min(self.k, len(self.track) - 1))
        if self.target is not None:
            return self.target
        return sample

    def rows(self, q: np.ndarray, sample: Sample) -> tuple[np.ndarray, np.ndarray]:
        problem = self.law.problem(self.goal(sample))
        self.last_problem = problem
        rows = self._local
        if rows is None:
            return problem.J, problem.v
        Rt = self.frame.rotation.T  # world -> the frame's axes
        J6, v6 = self._J6, self._v6
        np.matmul(Rt, problem.J[:3], out=J6[:3])
        np.matmul(Rt, problem.J[3:], out=J6[3:])
        np.matmul(Rt, problem.v[:3], out=v6[:3])
        np.matmul(Rt, problem.v[3:], out=v6[3:])
        np.take(J6, rows, axis=0, out=self._J)
        np.take(v6, rows, out=self._v)
        return self._J, self._v

    def error_norms(self) -> tuple[float, float]:
        e = self.last_problem.error if self.last_problem is not None else self._error
        if self._local is not None and self.last_problem is not None:  # in the frame's axes
            Rt = self.frame.rotation.T
            e6 = self._e6
            np.matmul(Rt, e[:3], out=e6[:3])
            np.matmul(Rt, e[3:], out=e6[3:])
            e = e6
        kept = self.kept
        return (
            float(np.sqrt(np.sum((e[:3] * kept[:3]) ** 2))),
            float(np.sqrt(np.sum((e[3:] * kept[3:]) ** 2))) if kept[3:].any() else math.nan,
        )


class HeldFrameTask(FrameTask):
    """A frame task on a fixed pose. A part not given, the position or the orientation
    (both, for a task file's ``target: start``), is the frame's own at the run's start
    (:meth:`reset`): the task holds it there.

    Args:
        name: The task's name.
        law: The law on the frame.
        priority: Its level, 0 the highest.
        weight: Its weight inside its level.
        position: [m] the target position, or None. quat: ``[w, x, y, z]``, or None.
    """

    def __init__(
        self,
        name: str,
        law: Law,
        position: np.ndarray | None = None,
        quat: np.ndarray | None = None,
        priority: int = 0,
        weight: float = 1.0,
        local_mask: Sequence[int] | None = None,
    ) -> None:
        target = Sample.from_pose(
            np.zeros(3) if position is None else np.asarray(position, dtype=float),
            np.array([1.0, 0, 0, 0]) if quat is None else np.asarray(quat, dtype=float),
        )
        super().__init__(name, law, target, priority, weight, local_mask=local_mask)
        self._hold_position, self._hold_quat = position is None, quat is None

    def given_rows(self) -> np.ndarray:
        """The rows of ``[x, y, z, rx, ry, rz]`` the given parts fix (the position's, the
        orientation's), among the law's: what a start must reach."""
        rows = range(6) if self.law.rows is None else self.law.rows
        keep = [
            r
            for r in rows
            if (r < 3 and not self._hold_position) or (r >= 3 and not self._hold_quat)
        ]
        return np.array(keep, dtype=int)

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
