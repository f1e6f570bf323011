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

from typing import TYPE_CHECKING

import numpy as np

from qpik._views import AddressTable
from qpik.reference import Sample, Target
from qpik.stack import _step as s
from qpik.stack.constraints import JointLimits
from qpik.stack.level import STATUS_CLOSED_FORM
from qpik.stack.tasks.compiled import CompiledRows

if TYPE_CHECKING:
    from qpik.stack.resolver import StackResolver

__all__ = ["OneCall"]


class OneCall:
    """The step of ``resolver`` in one compiled call (see the module docstring); build it
    with :meth:`of`, which says whether the stack can."""

    def __init__(self, resolver: StackResolver, compiled: CompiledRows) -> None:
        r, c = resolver, compiled
        self.compiled = c
        z1, z2 = np.zeros(1), np.zeros((1, 1))
        n = r.n
        qp = r.qp
        limits = r.joint_limits
        box = limits.box if (qp and limits is not None) else None
        accel: tuple[np.ndarray, np.ndarray, np.ndarray] = (z1, z1, z1)
        if box is not None and box.a_step is not None:
            accel = (box.q_lo, box.q_hi, box.a_step)
        self._accel = accel[2] is not z1
        self.ints = np.zeros(6, dtype=np.int64)
        self.ints[s.K_QP], self.ints[s.K_FREE0] = qp, n - r._nfrozen
        self.ints[s.K_LOCKED0], self.ints[s.K_CLOSED_FORM] = r._nfrozen, STATUS_CLOSED_FORM
        self.ints[s.K_KEEP] = r._needs_prev
        kb = box.kernel_args if box is not None else (z2, z2, z2, 1.0, z2)
        self.floats = np.array(
            [
                kb[3],
                box.dt if box is not None else r.dt,
                r.null_weight,
                r.rcond,
                r.active_tol,
                r.null_weight_active,
            ]
        )
        #: The step's results: the failed task's table row; whether the box recovered.
        self.res = np.zeros(2, dtype=np.int64)
        spaces = r._levels.spaces if r._levels is not None else z2
        addresses = r._levels.addresses if r._levels is not None else np.zeros((1, 6), np.int64)
        rows = [
            *c._mj,
            c.joints,
            c.tracks,
            c.itab,
            c.ftab,
            c.jac,
            c.values,
            r._A,
            r._b,
            kb[0],
            kb[1],
            kb[2],
            box.data if box is not None else z2,
            *accel,
            r._prev_buf,
            r._starts,
            r._lam2,
            r._P0,
            r._E,
            r._cf,
            r._mats,
            r._g,
            r._counts,
            r._work,
            r._x,
            r._free,
            spaces,
            addresses,
            r.level_status,
            self.res,
            self.ints,
            self.floats,
            r._qd,
        ]
        table = AddressTable()
        for row in rows:
            table.add(np.asarray(row))
        if box is not None and box.data.shape != (2, n):
            raise AssertionError("OneCall: the joint box has rows beyond lb, ub")
        self.table = table.table()
        self._rows = rows  # (kept alive: the table points into them)
        # Compile (or load) the kernel now, on this stack's own buffers (a step of zeros).
        z3, quat = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
        s.stack_step(np.zeros(n), z3, quat, np.zeros(6), self.table)

    @classmethod
    def of(cls, resolver: StackResolver) -> OneCall | None:
        """The one-call step of ``resolver``, or None where a piece of its step has no
        compiled form (a task's own rows, a row constraint, another box, another solver)."""
        r = resolver
        if r.compiled is None or r._assembled:
            return None
        if r.qp and (
            r._levels is None
            or len(r.constraints) != 1
            or not isinstance(r.constraints[0], JointLimits)
        ):
            return None
        if not all(a.flags.c_contiguous for a in r.compiled._mj):
            return None
        return cls(r, r.compiled)

    def run(self, q: np.ndarray, sample: Sample | Target, prev: bool) -> int:
        """The step at joints ``q`` (the robot updated there) for the path ``sample``, after
        a previous command (``prev``: the resolver's ``_prev_buf`` holds it) or none;
        :func:`~qpik.stack._step.stack_step`'s return.

        Raises:
            SingularConfiguration: An angle-axis task's L is singular (Eq. 18).
        """
        c = self.compiled
        c.prepare()
        if self._accel:
            self.ints[s.K_ACCEL] = prev
        code = s.stack_step(q, sample.position, sample.quat, sample.twist, self.table)
        c.finish(int(self.res[0]) if code == s.ROWS_FAILED else -1)
        return int(code)
