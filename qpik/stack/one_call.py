"""A stack's step in one compiled call, where every piece of it has a compiled form.

A stack's step is its tasks' rows (:class:`~qpik.stack.tasks.compiled.CompiledRows`),
its joint box and its levels (:func:`~qpik.stack._levels.solve_levels`), or its closed
form alone (:func:`~qpik.stack._kernels.stack_setup`): three calls and more, with about
60 arrays among their arguments, each unboxed at every call (about 70 ns each: 4 us a
step, more than the set-up's arithmetic). :class:`OneCall` names the resolver's buffers
once in an :class:`~qpik._views.AddressTable`, and
:func:`~qpik.stack._step.stack_step` runs the same kernels, in the same order, on views of
them: one call of five arguments. The figures are the separate calls' to the last bit.

It runs a stack whose every task has compiled rows, on a robot whose rows compile, with
either the closed form alone or DAQP's C path and one constraint, the joint limits (the
default ``constraints:``). Any other stack takes the separate calls.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from qpik._views import AddressTable
from qpik.reference import Sample, Target
from qpik.stack import _step as s
from qpik.stack.constraints import JointLimits
from qpik.stack.level import STATUS_CLOSED_FORM
from qpik.stack.tasks.compiled import CompiledRows
from qpik.stack.tasks.frame_task import FrameTask

if TYPE_CHECKING:
    from qpik.model.robot import Robot
    from qpik.resolvers.qp.bounds import JointBox
    from qpik.stack.constraints.base import Constraint
    from qpik.stack.spaces import LevelSpaces

__all__ = ["OneCall"]


class OneCall:
    """The step of a stack in one compiled call (see the module docstring), on the buffers
    its resolver hands it; :meth:`of` says whether the stack can.

    Args:
        rows: The stack's compiled rows (every task's).
        box: The joint limits' box (None: the closed form alone).
        level_args: :func:`~qpik.stack._levels.solve_levels`' arguments:
            :func:`~qpik.stack._kernels.stack_setup`'s 15, then ``x``, ``lb``, ``ub``,
            ``free``, the active tolerance and the second mu (its workspaces after them,
            if there, are not read: ``levels`` has them).
        levels: The DAQP workspaces of the levels (None: the closed form alone).
        status: Each level's status, written. qd: The command [rad/s], written.
        prev: The previous command [rad/s], written where ``keep_prev`` (the box's
            acceleration limits read it).
    """

    def __init__(
        self,
        rows: CompiledRows,
        box: JointBox | None,
        level_args: tuple,
        levels: LevelSpaces | None,
        status: np.ndarray,
        qd: np.ndarray,
        prev: np.ndarray,
        keep_prev: bool,
    ) -> None:
        self.compiled = rows
        A, b, starts, lam2, mu, rcond, P0, free0, E, locked0, cf, mats, g, counts, work = (
            level_args[:15]
        )
        x, _, _, free, tol, mu_active = level_args[15:21]
        n = len(x)
        z1, z2 = np.zeros(1), np.zeros((1, 1))
        accel: tuple[np.ndarray, np.ndarray, np.ndarray] = (z1, z1, z1)
        if box is not None and box.a_step is not None:
            accel = (box.q_lo, box.q_hi, box.a_step)
        self._accel = accel[2] is not z1
        self.ints = np.zeros(6, dtype=np.int64)
        self.ints[s.K_QP], self.ints[s.K_FREE0] = box is not None, free0
        self.ints[s.K_LOCKED0], self.ints[s.K_CLOSED_FORM] = locked0, STATUS_CLOSED_FORM
        self.ints[s.K_KEEP] = keep_prev
        kb = box.kernel_args if box is not None else (z2, z2, z2, 1.0, z2)
        dt = box.dt if box is not None else 1.0
        self.floats = np.array([kb[3], dt, mu, rcond, tol, mu_active])
        #: The step's results: the failed task's table row; whether the box recovered.
        self.res = np.zeros(2, dtype=np.int64)
        buffers = [
            *rows.mujoco_arrays,
            rows.joints,
            rows.tracks,
            rows.itab,
            rows.ftab,
            rows.jac,
            rows.values,
            A,
            b,
            kb[0],
            kb[1],
            kb[2],
            box.data if box is not None else z2,
            *accel,
            prev,
            starts,
            lam2,
            P0,
            E,
            cf,
            mats,
            g,
            counts,
            work,
            x,
            free,
            levels.spaces if levels is not None else z2,
            levels.addresses if levels is not None else np.zeros((1, 6), np.int64),
            status,
            self.res,
            self.ints,
            self.floats,
            qd,
            *self._kinematics(rows.robot),
        ]
        if box is not None and box.data.shape != (2, n):
            raise AssertionError("OneCall: the joint box has rows beyond lb, ub")
        table = AddressTable()
        for array in buffers:
            table.add(np.asarray(array))
        self.table = table.table()
        self._buffers = buffers  # (kept alive: the table points into them ...)
        self._levels = levels  # (... and at the DAQP workspaces these own, freed with them)
        # Compile (or load) the kernel now, on this stack's own buffers (a step of zeros).
        z3, quat = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
        self._mj[0] = 0  # (no kinematics at these zeros: the robot stays where it is)
        s.stack_step(np.zeros(n), z3, quat, np.zeros(6), self.table)
        self._mj[0] = self._mj_fn

    def _kinematics(self, robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The table's last three rows: the robot's ``qpos[:n]``, the addresses of its
        kinematics call and its ``mj_comPos``-due cell, where the step runs it
        (:attr:`updates`), else placeholders."""
        call = robot.kinematics_call()
        #: Whether :meth:`run` updates the robot at ``q`` in the kernel (else in Python).
        self.updates = call is not None
        self.robot = robot
        if call is None:
            call = (np.zeros(1), np.zeros(3, np.int64), np.zeros(1, np.int64))
        self._mj: np.ndarray = call[1]
        self._mj_fn = int(call[1][0])
        return call

    @classmethod
    def of(
        cls,
        rows: CompiledRows | None,
        python_rows: bool,
        constraints: Sequence[Constraint],
        qp: bool,
        level_args: tuple,
        levels: LevelSpaces | None,
        status: np.ndarray,
        qd: np.ndarray,
        prev: np.ndarray,
        keep_prev: bool,
    ) -> OneCall | None:
        """The one-call step of a stack (the arguments as the constructor's, with its
        constraints and whether it solves QPs), or None where a piece of its step has no
        compiled form: a task's rows in Python (``python_rows``), a constraint other than
        the joint limits, a solver other than DAQP's C path."""
        if rows is None or python_rows:
            return None
        if not all(a.flags.c_contiguous for a in rows.mujoco_arrays):
            return None
        box = None
        if qp:
            if levels is None or len(constraints) != 1:
                return None
            if not isinstance(constraints[0], JointLimits):
                return None
            box = constraints[0].box
        return cls(rows, box, level_args, levels, status, qd, prev, keep_prev)

    def run(self, q: np.ndarray, sample: Sample | Target, prev: bool) -> int:
        """The step at joints ``q`` for the path ``sample``, after a previous command
        (``prev``: the ``prev`` buffer it was given holds it) or none, the robot updated
        at ``q`` first (in the kernel where it can); :func:`~qpik.stack._step.stack_step`'s
        return.

        Raises:
            SingularConfiguration: An angle-axis task's L is singular (Eq. 18).
        """
        c = self.compiled
        if c.per_step or FrameTask.target_changes != c.changes:
            c.prepare()
        if self._accel:
            self.ints[s.K_ACCEL] = prev
        if not self.updates:
            self.robot.update(q)
        code = s.stack_step(q, sample.position, sample.quat, sample.twist, self.table)
        if code == s.ROWS_FAILED or not c.handed:
            c.finish(int(self.res[0]) if code == s.ROWS_FAILED else -1)
        return code
