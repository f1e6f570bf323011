"""One priority level of the stack: its tasks' rows, weighted, stacked into ``A x ~= b``
(rows ``sqrt(w) J_i``, ``sqrt(w) v_i``), and its damping ``lambda`` (see
:mod:`qpik.stack.resolver`)."""

from __future__ import annotations

from collections.abc import Collection, Sequence

import numpy as np

from qpik.errors import ConfigError
from qpik.reference import Sample
from qpik.stack.constraints import Constraint, FrozenJoints
from qpik.stack.tasks import DampingTask, Task

__all__ = [
    "LEVEL_STATUS",
    "STATUS_CLOSED_FORM",
    "STATUS_FAILED",
    "STATUS_IDLE",
    "STATUS_LIMITED",
    "STATUS_OK",
    "Level",
    "check_exact",
    "check_stack",
    "frozen_joints",
]

#: A level's outcome at a step: ok (its QP solved, no bound active in its step), limited
#: (a bound or row active in its step), idle (no rank left for it, or its rows are zero:
#: nothing to do), failed (its solver found no solution: it and the levels below dropped),
#: closed_form (a pinv/dls stack: no QP).
LEVEL_STATUS = ("ok", "limited", "idle", "failed", "closed_form")
#: Each status's code in a resolver's ``level_status`` (its index in LEVEL_STATUS).
STATUS_OK, STATUS_LIMITED, STATUS_IDLE, STATUS_FAILED, STATUS_CLOSED_FORM = range(len(LEVEL_STATUS))


class Level:
    """The tasks of one priority, stacked: ``A`` (m x n) and ``b`` (m,), views into the
    resolver's buffers of all levels."""

    def __init__(self, priority: int, tasks: list[Task], damping: float) -> None:
        self.priority = priority
        self.tasks = [t for t in tasks if t.locks]
        damping_tasks = [t for t in tasks if isinstance(t, DampingTask)]
        if len(damping_tasks) > 1:
            raise ConfigError(f"priority {priority}: at most one damping task a level")
        #: lambda of the level [-] (its damping task's, else the resolver's default).
        self.damping = damping_tasks[0].damping if damping_tasks else float(damping)
        self.m = sum(t.m for t in self.tasks)
        self.A = np.zeros((0, 0))
        self.b = np.zeros(0)
        self._slices: list[tuple[slice, np.ndarray]] = []
        start = 0
        for t in self.tasks:
            self._slices.append((slice(start, start + t.m), np.sqrt(t.weight * t.row_weights)))
            start += t.m
        self._parts: list = []  # per task: (task, A rows, b rows, scale or None: ones)

    @property
    def placements(self) -> list[tuple[Task, int, np.ndarray]]:
        """Each task's first row in the level and its rows' scales ``sqrt(weight w_r)``."""
        return [(t, rows.start, s) for t, (rows, s) in zip(self.tasks, self._slices, strict=True)]

    def bind(self, A: np.ndarray, b: np.ndarray, elsewhere: Collection[Task] = ()) -> None:
        """Write the level's rows into ``A`` (m x n) and ``b`` (m,) (views); the tasks
        ``elsewhere`` have their rows written by another (the stack's compiled rows)."""
        self.A, self.b = A, b
        self._parts = [
            (task, A[rows], b[rows], None if np.all(scale == 1.0) else scale)
            for task, (rows, scale) in zip(self.tasks, self._slices, strict=True)
            if task not in elsewhere
        ]

    @property
    def assembles(self) -> bool:
        """Whether :meth:`assemble` has rows to write (a task not compiled elsewhere)."""
        return bool(self._parts)

    def assemble(self, q: np.ndarray, sample: Sample) -> None:
        """Each task's rows at ``q``, weighted, into :attr:`A` and :attr:`b`."""
        for task, A, b, scale in self._parts:
            J, v = task.rows(q, sample)
            if scale is None:  # (weight 1: a copy, the cheaper call)
                A[:] = J
                b[:] = v
            else:
                np.multiply(J, scale[:, None], out=A)
                np.multiply(v, scale, out=b)

    def non_finite(self) -> str | None:
        """The name of the first task whose rows are not finite (None: all are)."""
        for task, (rows, _) in zip(self.tasks, self._slices, strict=True):
            if not (np.all(np.isfinite(self.A[rows])) and np.all(np.isfinite(self.b[rows]))):
                return task.name
        return None


def check_stack(
    tasks: Sequence[Task], constraints: Sequence[Constraint], qp: bool, on_failure: str
) -> None:
    """Refuse a stack that cannot run, in one line naming the field.

    Raises:
        ConfigError: No task with rows, two tasks of one name, constraints on a closed
            form, or an unknown failure policy.
    """
    if not tasks or not any(t.locks for t in tasks):
        raise ConfigError("tasks: give at least one task with rows (frame, posture, ...)")
    names = [t.name for t in tasks]
    dup = next((x for x in names if names.count(x) > 1), None)
    if dup is not None:
        raise ConfigError(f"tasks: two tasks named {dup!r}")
    if not qp and constraints:
        raise ConfigError(
            f"constraints: a closed-form resolver keeps no constraint ({constraints[0].type}"
            "); use resolver.name: qp"
        )
    if on_failure not in ("hold", "fallback", "abort"):
        raise ConfigError(f"resolver.on_failure: 'hold', 'fallback' or 'abort', got {on_failure!r}")


def frozen_joints(constraints: Sequence[Constraint]) -> list[int]:
    """The joints the ``frozen_joints`` constraints hold, sorted."""
    return sorted({int(i) for c in constraints if isinstance(c, FrozenJoints) for i in c.index})


def check_exact(exact: bool, qp: bool, levels: Sequence[Level], free: int) -> bool:
    """Whether the stack is the ``inverse`` resolver's (``exact``): its levels' rows, stacked,
    a square system on the ``free`` joints, undamped (Eq. 4 as a stack: each step of full
    rank, else :class:`~qpik.errors.SingularConfiguration`).

    Raises:
        ConfigError: ``inverse`` with a QP, with damping, or on rows that are not as many
            as the free joints.
    """
    if not exact:
        return False
    if qp:
        raise ConfigError("resolver.name: 'inverse' is a closed form; use qp for the QP")
    rows = sum(lv.m for lv in levels)
    if rows != free:
        raise ConfigError(
            f"resolver.name: 'inverse' needs as many task rows as free joints, but the tasks "
            f"have {rows} rows for {free} joints; use 'pinv' or 'dls'"
        )
    if any(lv.damping for lv in levels):
        raise ConfigError("resolver.name: 'inverse' is undamped; use 'dls' for a damping task")
    return True
