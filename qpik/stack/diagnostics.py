"""What a run reads of the stack resolver after each step: the record it fills, the box,
the active bounds, the step's status (a mixin of :class:`~qpik.stack.resolver.StackResolver`,
whose solve sets the attributes read here)."""

from __future__ import annotations

from typing import Any

import numpy as np

from qpik.resolvers.qp.status import QPStatus
from qpik.stack._kernels import stack_setup
from qpik.stack.record import StackRecord, TaskErrorRecord

__all__ = ["StackDiagnostics"]


class StackDiagnostics:
    """The resolver's step diagnostics (read after :meth:`StackResolver.solve`)."""

    n: int
    tasks: list
    levels: list
    qp: bool
    solver: str
    lb: np.ndarray
    ub: np.ndarray
    active_tol: float
    joint_limits: Any
    failed_levels: int
    _solved: bool
    _qd: np.ndarray
    _free: np.ndarray
    _G: np.ndarray
    _h: np.ndarray
    _p: int
    _collision_rows: slice | None
    _failure_status: QPStatus
    _twin_due: bool
    scaling: Any
    _setup_args: tuple
    _cf: np.ndarray
    #: Each level's outcome at the last step (codes of :data:`~qpik.stack.level.LEVEL_STATUS`).
    level_status: np.ndarray

    @property
    def last_alpha(self) -> float:
        """The last step's feedforward scale (1 without direction scaling)."""
        return 1.0 if self.scaling is None else self.scaling.alpha

    @property
    def last_closed_form(self) -> np.ndarray:
        """The closed-form twin of the last step (n,) [rad/s] (a buffer the next step
        overwrites). A step whose one strict level was solved by its equality form alone
        (:data:`~qpik.stack._levels.SOLVED_ALONE`) computes it here, on first asking,
        from that step's rows: the figures of the step that computes it itself."""
        if self._twin_due:
            self._twin_due = False
            stack_setup(*self._setup_args)
        return self._cf

    def recorder(self, steps: int) -> StackRecord | TaskErrorRecord:
        """A :class:`~qpik.stack.record.StackRecord` for ``steps`` steps (the QP against
        its closed form), or for a closed form (``qp`` False) its tasks' errors alone."""
        if not self.qp:
            return TaskErrorRecord.empty(steps, self.tasks)
        return StackRecord.empty(steps, self.n, self.tasks, self.levels)

    @property
    def last_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The box of the last solve (buffers)."""
        return self.lb, self.ub

    @property
    def n_active(self) -> int:
        """Box bounds and rows active at the last command (0 after a failed solve)."""
        if not self._solved or not self.qp:
            return 0
        qd, tol = self._qd, self.active_tol
        count = int(np.count_nonzero(((qd - self.lb <= tol) | (self.ub - qd <= tol)) & self._free))
        if self._p:
            count += int(np.count_nonzero(self._G[: self._p] @ qd >= self._h[: self._p] - tol))
        return count

    @property
    def status(self) -> QPStatus:
        """Outcome of the last solve, see :class:`~qpik.resolvers.qp.QPStatus`."""
        if not self.qp:
            return QPStatus.OK
        if not self._solved:
            return self._failure_status
        if self.joint_limits is not None and self.joint_limits.recovering:
            return QPStatus.RECOVERING
        rows = self._collision_rows
        if rows is not None and np.any(self._G[rows] @ self._qd >= self._h[rows] - self.active_tol):
            return QPStatus.COLLISION
        if self.failed_levels or self.n_active:
            return QPStatus.LIMITED
        return QPStatus.OK

    def __repr__(self) -> str:
        """The form (the QP's solver, or the closed form) and each level's tasks."""
        levels = ", ".join(
            f"{lv.priority}: [{', '.join(t.name for t in lv.tasks)}]" for lv in self.levels
        )
        return f"StackResolver({'qp ' + self.solver if self.qp else 'closed form'}; {levels})"
