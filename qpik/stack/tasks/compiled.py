"""The rows of a stack's frame, posture and objective tasks in one compiled call per step.

A stack spends most of its step outside the solver, in each task's Python: a law's call,
``mj_jacSite``, the rows copied and weighted into the level. :class:`CompiledRows` packs
every task it can run, once, into two tables, and writes their rows straight into the
stack's ``A`` and ``b`` with one call of :func:`~qpik.stack.tasks._kernels.stack_rows`:

* a :class:`~qpik.stack.tasks.FrameTask` whose law is the quaternion (Eq. 24-26), the open
  loop (Eq. 2), the angle-axis (Eq. 16-23) or the Euler law (Eq. 3-5), on world rows with
  the law's mask or on the frame's own axes (``mask_axes: local``);
* a :class:`~qpik.stack.tasks.PostureTask`;
* an :class:`~qpik.stack.tasks.ObjectiveTask` of manipulability (Eq. 10, its analytic
  gradient on a serial hinge chain) or joint centering.

The other tasks (relative frames, look-at, the condition number) keep their own
:meth:`~qpik.stack.tasks.Task.rows`. A robot with mimic joints, or a joint that is not a
hinge or a slide, runs every task in Python. The figures are the Python tasks' to
rounding (``tests/stack/tasks/test_compiled.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from qpik._jit import address_of, warm_up
from qpik.errors import SingularConfiguration
from qpik.laws.base import Problem
from qpik.model.robot import Robot
from qpik.reference import Sample, Target
from qpik.stack.tasks._kernels import (
    F_GOAL,
    FRAME_FLOATS,
    FRAME_VALUES,
    G_P,
    G_Q,
    G_TWIST,
    GOAL_LIVE,
    GOAL_OWN,
    GOAL_PATH,
    GOAL_TRACK,
    I_ADDR,
    I_CHAIN,
    I_GOAL,
    I_M,
    I_ROW0,
    I_TRACK,
    stack_rows,
)
from qpik.stack.tasks.base import CompiledOut, Task
from qpik.stack.tasks.frame_task import FrameTask
from qpik.stack.tasks.posture_task import PostureTask

if TYPE_CHECKING:
    from qpik.stack.level import Level

__all__ = ["CompiledRows", "compilable"]

_HINGE, _SLIDE = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)


def _compilable_robot(robot: Robot) -> bool:
    types = robot.model.jnt_type[robot.joint_ids]
    return not robot.mimics and bool(np.all((types == _HINGE) | (types == _SLIDE)))


def compilable(task: Task, robot: Robot) -> bool:
    """Whether :class:`CompiledRows` runs ``task``'s rows (else its own ``rows``): a robot
    of hinges and slides without mimic joints, and a task with a compiled form
    (:meth:`~qpik.stack.tasks.base.Task.compiled`)."""
    return _compilable_robot(robot) and task.compiled(robot)


class CompiledRows:
    """The rows of ``tasks`` into ``A`` and ``b``, one compiled call a step.

    The kernel reads a frame task's target (``task.target``) and a posture's
    (``posture.target``) in place, at their arrays' addresses: a goal written into those
    arrays, or a new one assigned, is the next step's.

    Args:
        robot: The robot the tasks' frames are on.
        tasks: ``(task, first row in A, per-row scales)`` of each task to run (each one
            :func:`compilable`): the scales ``sqrt(weight w_r)`` of the level.
        A, b: The stack's rows (M x n) and targets (M,), written in place.
    """

    def __init__(
        self,
        robot: Robot,
        tasks: Sequence[tuple[Task, int, np.ndarray]],
        A: np.ndarray,
        b: np.ndarray,
    ) -> None:
        n = robot.n
        self.robot, self.A, self.b = robot, A, b
        #: Whether the frame tasks hold their problems (:meth:`finish` has run once).
        self.handed = False
        T = len(tasks)
        self.tasks = [t for t, _, _ in tasks]
        self.itab = np.zeros((T, I_CHAIN + n), dtype=np.int64)
        self.ftab = np.zeros((T, max(FRAME_FLOATS, 1 + 3 * n)))
        self.jac = np.zeros((2, T, 6, n))
        self.values = np.zeros((T, max(FRAME_VALUES, n)))
        m = robot.model
        self.joints = np.zeros((2, n), dtype=np.int64)
        self.joints[0] = robot.joint_ids
        self.joints[1] = m.jnt_type[robot.joint_ids] == _SLIDE
        #: (table row, task, its problem) of each frame task; (row, task) of each posture.
        self._frames: list[tuple[int, FrameTask, Problem]] = []
        self._postures: list[tuple[int, PostureTask]] = []
        d = robot.data
        #: The robot's MjData arrays the kernel reads (site and body poses, joint anchors
        #: and axes of the last update).
        self.mujoco_arrays = (d.site_xpos, d.site_xmat, d.xpos, d.xmat, d.xanchor, d.xaxis)
        tracks = [t.track for t, _, _ in tasks if isinstance(t, FrameTask) and t.track]
        #: Every frame task's own path, packed (position, quaternion, twist a row).
        self.tracks = np.zeros((max(1, sum(len(r) for r in tracks)), 13))
        self._tracked: list[tuple[int, FrameTask, int, int]] = []  # (row, task, first, last)
        start = 0
        for t, (task, row0, scale) in enumerate(tasks):
            it, f = self.itab[t], self.ftab[t]
            it[I_ROW0], it[I_M] = row0, task.m
            out = CompiledOut(self.jac[0, t], self.jac[1, t], self.values[t])
            problem = task.pack_row(robot, it, f, scale, out)  # (each task packs its own)
            if isinstance(task, PostureTask):
                self._postures.append((t, task))
                continue
            if not isinstance(task, FrameTask):  # (an objective: no goal to hold)
                continue
            assert problem is not None
            self._frames.append((t, task, problem))
            if task.track is not None:
                r = task.track
                rows = self.tracks[start : start + len(r)]
                rows[:, G_P : G_P + 3], rows[:, G_Q : G_Q + 4] = r.position, r.quat
                rows[:, G_TWIST : G_TWIST + 6] = r.twist
                it[I_GOAL] = GOAL_TRACK
                self._tracked.append((t, task, start, start + len(r) - 1))
                start += len(r)
        #: The frame tasks whose goal is not a track (the path sample, or their target),
        #: the target each one's row reads (see _hold) and whether it copies it each step.
        self._untracked = [(t, task) for t, task, _ in self._frames if task.track is None]
        self._held: list[Sample | Target | None] = [None] * len(self._untracked)
        self._copies = [False] * len(self._untracked)
        self._copying = False  # a target is copied into its row each step (see _hold)
        #: Whether :meth:`prepare` has work at every step (a copied target, a track, a
        #: posture), and the count of targets set (:attr:`FrameTask.target_changes`) the
        #: goals were read at: else it has work only when that count moved.
        self.per_step = bool(self._tracked) or bool(self._postures)
        for i, (t, task) in enumerate(self._untracked):
            self._hold(i, t, task)
        self.changes = FrameTask.target_changes
        self._posture_targets: list[np.ndarray | None] = [None] * len(self._postures)
        self._posture_copies = [False] * len(self._postures)
        for i, (t, posture) in enumerate(self._postures):
            self._hold_posture(i, t, posture)
        # A path sample's shapes (3, 4, 6) whatever the joints' count: on an arm of fewer
        # than six joints, slices of ``n`` zeros would be read past their end.
        warm_up(
            stack_rows,
            np.zeros(n),
            *self.mujoco_arrays,
            self.joints,
            np.zeros(3),
            np.array([1.0, 0.0, 0.0, 0.0]),
            np.zeros(6),
            self.tracks,
            self.itab,
            self.ftab,
            self.jac,
            self.values,
            A,
            b,
        )

    @classmethod
    def of_levels(
        cls,
        robot: Robot,
        levels: Sequence[Level],
        starts: np.ndarray,
        A: np.ndarray,
        b: np.ndarray,
    ) -> CompiledRows | None:
        """The compiled rows of the levels' :func:`compilable` tasks (None: none is), the
        rows of level ``k`` starting at row ``starts[k]`` of ``A``."""
        tasks = [
            (t, int(starts[k]) + row0, scale)
            for k, level in enumerate(levels)
            for t, row0, scale in level.placements
            if compilable(t, robot)
        ]
        return cls(robot, tasks, A, b) if tasks else None

    def _hold(self, i: int, t: int, task: FrameTask) -> None:
        """Table row ``t`` follows the path sample (no target), or reads the task's target
        in place at its arrays' addresses (kept alive here; a target that is not three
        float64 arrays is copied into the row at each step instead)."""
        target = task.target
        it = self.itab[t]
        self._held[i] = target
        self._copies[i] = False
        self._copying = any(self._copies)
        self.per_step = self._copying or bool(self._tracked) or bool(self._postures)
        if target is None:
            it[I_GOAL] = GOAL_PATH
            return
        arrays = (target.position, target.quat, target.twist)
        addresses = [address_of(a) for a in arrays]
        if min(addresses) >= 0 and [len(a) for a in arrays] == [3, 4, 6]:
            it[I_GOAL] = GOAL_LIVE
            it[I_ADDR : I_ADDR + 3] = addresses
        else:
            it[I_GOAL] = GOAL_OWN
            self._copies[i] = True
            self._copying = self.per_step = True

    def _hold_posture(self, i: int, t: int, posture: PostureTask) -> None:
        """Table row ``t`` reads the posture's target in place (or a copy of it, each
        step, for a target that is not n float64 values)."""
        target = self._posture_targets[i] = posture.target
        address = address_of(target)
        live = address >= 0 and len(target) == self.robot.n
        self.itab[t, I_GOAL] = GOAL_LIVE if live else GOAL_OWN
        self.itab[t, I_ADDR] = address
        self._posture_copies[i] = not live

    def run(self, q: np.ndarray, sample: Sample | Target) -> None:
        """The tasks' rows at ``q`` (the robot updated there) for the run's path
        ``sample``, into ``A`` and ``b``.

        Raises:
            SingularConfiguration: An angle-axis task's L is singular (Eq. 18).
        """
        self.prepare()
        bad = stack_rows(
            q,
            *self.mujoco_arrays,
            self.joints,
            sample.position,
            sample.quat,
            sample.twist,
            self.tracks,
            self.itab,
            self.ftab,
            self.jac,
            self.values,
            self.A,
            self.b,
        )
        self.finish(bad)

    def prepare(self) -> None:
        """Before the kernel: each table row's goal (a new target held, a copied one
        written, each track's sample index)."""
        if FrameTask.target_changes != self.changes:  # a target set since: hold anew
            self.changes = FrameTask.target_changes
            held = self._held
            for i, (t, task) in enumerate(self._untracked):
                if task.target is not held[i]:  # (a service moved the path to a task)
                    self._hold(i, t, task)
        if self._copying:
            f = self.ftab
            for i, (t, task) in enumerate(self._untracked):
                target = task.target
                if self._copies[i] and target is not None:
                    g = f[t, F_GOAL : F_GOAL + 13]
                    g[G_P : G_P + 3], g[G_Q : G_Q + 4] = target.position, target.quat
                    g[G_TWIST : G_TWIST + 6] = target.twist
        if self._tracked:
            it = self.itab
            for t, task, first, last in self._tracked:
                it[t, I_TRACK] = min(first + task.k, last)
        if self._postures:
            f = self.ftab
            for i, (t, posture) in enumerate(self._postures):
                if posture.target is not self._posture_targets[i]:
                    self._hold_posture(i, t, posture)
                if self._posture_copies[i]:
                    f[t, 1 : 1 + self.robot.n] = posture.target

    def finish(self, bad: int) -> None:
        """After the kernel (``bad``: its return): each frame task's problem is its own
        (:attr:`handed` from then on: the problems are the same objects step after step,
        their buffers the kernel's, so a step that keeps them needs no call).

        Raises:
            SingularConfiguration: Table row ``bad`` (an angle-axis task) has a singular L
                (Eq. 18).
        """
        if bad >= 0:
            raise SingularConfiguration(
                f"task {self.tasks[bad].name!r}, law 'angle_axis': L matrix (Eq. 18) is "
                "singular, the orientation error is 90 degrees or more; start closer to the "
                "reference or use law 'quaternion'"
            )
        for _t, task, problem in self._frames:
            task.last_problem = problem
        self.handed = True
