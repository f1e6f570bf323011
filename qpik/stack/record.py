"""Per-step diagnostics of a stack run: the QP against its closed-form twin, each task's error."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qpik.resolvers.qp.record import Comparison
from qpik.stack.level import LEVEL_STATUS

__all__ = ["StackRecord"]


@dataclass
class StackRecord(Comparison):
    """What :class:`~qpik.resolvers.qp.QPRecord` records for one task (``qd_diff``,
    ``n_active``, ``status``, ``solve_us``), for the stack's command against the
    task-priority closed form, two error norms of every task at every step (``errors``:
    steps x tasks x 2, named by each task's ``error_names``), and each priority level's
    outcome (``level_status``: steps x levels, codes of
    :data:`~qpik.stack.level.LEVEL_STATUS`)."""

    n_active: np.ndarray
    status: np.ndarray
    solve_us: np.ndarray
    qd: np.ndarray = field(repr=False)
    cf: np.ndarray = field(repr=False)
    lb: np.ndarray = field(repr=False)
    ub: np.ndarray = field(repr=False)
    errors: np.ndarray = field(repr=False)
    tasks: list = field(default_factory=list, repr=False)
    level_status: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    levels: list = field(default_factory=list, repr=False)

    @classmethod
    def empty(cls, steps: int, n: int, tasks: list, levels: list | None = None) -> StackRecord:
        return cls(
            np.zeros(steps, dtype=np.int64), np.zeros(steps, dtype=np.int64), np.zeros(steps),
            np.zeros((steps, n)), np.zeros((steps, n)), np.zeros((steps, n)),
            np.zeros((steps, n)), np.zeros((steps, len(tasks), 2)), list(tasks),
            np.zeros((steps, len(levels or ())), dtype=np.int64), list(levels or ()),
        )  # fmt: skip

    def record(self, k: int, qd: np.ndarray, problem, resolver) -> None:
        """Row k from the command and the resolver's state (``problem`` is unused: the
        stack's closed form is computed with its solve)."""
        self.qd[k] = qd
        self.cf[k] = resolver.last_closed_form
        self.lb[k], self.ub[k] = resolver.last_bounds
        self.n_active[k] = resolver.n_active
        self.status[k] = int(resolver.status)
        self.solve_us[k] = resolver.solve_ns / 1e3
        for i, task in enumerate(self.tasks):
            self.errors[k, i] = task.error_norms()
        if self.levels:
            self.level_status[k] = resolver.level_status

    def series(self) -> dict[tuple[str, str], np.ndarray]:
        """Each task's two error norms per step, by ``(task, error)`` (steps.csv's
        ``task_<name>_<error>`` columns, the Rerun recording's ``tasks/<name>/<error>``
        series); a norm of rows the task does not keep is left out."""
        out: dict[tuple[str, str], np.ndarray] = {}
        for i, task in enumerate(self.tasks):
            for j, label in enumerate(task.error_names):
                values = self.errors[:, i, j]
                if not np.all(np.isnan(values)):
                    out[(task.name, label)] = values
        return out

    def level_series(self) -> dict[int, np.ndarray]:
        """Each level's outcome code per step, by priority (steps.csv's
        ``level<priority>_status`` names, the Rerun recording's ``levels/<priority>/status``
        codes of :data:`~qpik.stack.level.LEVEL_STATUS`)."""
        return {lv.priority: self.level_status[:, i] for i, lv in enumerate(self.levels)}

    @property
    def qd_closed_form(self) -> np.ndarray:
        """The task-priority closed form at each step (N, n) [rad/s]."""
        return self.cf

    def summary(self) -> dict:
        """The QP summary's keys (differences where no bound was active and over all
        steps, steps per status) and, under ``tasks``, each task's final and largest
        errors."""
        out = super().summary()
        tasks: dict = {}
        for i, task in enumerate(self.tasks):
            entry: dict = {"type": task.type, "priority": task.priority, "weight": task.weight}
            if len(self.errors):
                for j, label in enumerate(task.error_names):
                    values = self.errors[:, i, j]
                    if np.all(np.isnan(values)):  # a norm of rows the task does not keep
                        continue
                    entry[f"final_{label}"] = float(values[-1])
                    entry[f"max_{label}"] = float(np.max(values))
            tasks[task.name] = entry
        out["tasks"] = tasks
        if self.levels:  # each level: its tasks and its steps per outcome
            out["levels"] = [
                {
                    "priority": lv.priority,
                    "tasks": [t.name for t in lv.tasks],
                    "status_counts": {
                        name: int(np.count_nonzero(self.level_status[:, i] == code))
                        for code, name in enumerate(LEVEL_STATUS)
                        if np.any(self.level_status[:, i] == code)
                    },
                }
                for i, lv in enumerate(self.levels)
            ]
        return out
