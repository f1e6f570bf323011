"""Per-step diagnostics of a stack run: the QP against its closed-form twin, each task's error."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from qpik.record.base import RingContext, StepRecord
from qpik.resolvers.qp.record import Comparison
from qpik.stack.level import LEVEL_STATUS

if TYPE_CHECKING:
    from qpik.record.results import Results

__all__ = ["StackRecord", "TaskErrorRecord"]


class TaskErrors:
    """Each task's two error norms per step (``errors``: steps x tasks x 2, named by each
    task's ``error_names``)."""

    errors: np.ndarray
    tasks: list

    def record_errors(self, k: int) -> None:
        """Row ``k`` of :attr:`errors`: each task's two norms after the step."""
        for i, task in enumerate(self.tasks):
            self.errors[k, i] = task.error_norms()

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

    def task_columns(self) -> list[tuple[str, np.ndarray]]:
        return [(f"task_{task}_{error}", v) for (task, error), v in self.series().items()]

    def task_series(self) -> dict[str, np.ndarray]:
        return {f"tasks/{task}/{error}": v for (task, error), v in self.series().items()}

    def task_figures(self, i: int) -> dict:
        """Task i's final and largest error norms (those of rows it keeps)."""
        entry: dict = {}
        if len(self.errors):
            for j, label in enumerate(self.tasks[i].error_names):
                values = self.errors[:, i, j]
                if not np.all(np.isnan(values)):
                    entry[f"final_{label}"] = float(values[-1])
                    entry[f"max_{label}"] = float(np.max(values))
        return entry


class TaskName(NamedTuple):
    """A task as a recording rebuilt from the service's ring knows it."""

    name: str
    error_names: tuple[str, str]


@dataclass
class TaskErrorRecord(TaskErrors, StepRecord):
    """A stack's task errors without the QP's comparison: what a service recording has of
    a stack (its ring carries each task's two norms). steps.csv's ``task_<name>_<error>``,
    the Rerun timeline's ``tasks/<name>/<error>``, ``summary.json``'s ``tasks``."""

    key = "tasks"
    place = 15
    errors: np.ndarray
    tasks: list  # TaskName (from a ring) or the stack's own tasks (a closed-form run)

    @classmethod
    def from_rows(cls, col: Any, context: RingContext) -> TaskErrorRecord | None:
        if not context.tasks:
            return None
        values = col("task_errors")
        tasks = [TaskName(name, tuple(errors)) for name, errors in context.tasks]  # type: ignore[arg-type]
        return cls(values.reshape(len(values), len(tasks), 2).copy(), tasks)

    @classmethod
    def empty(cls, steps: int, tasks: list) -> TaskErrorRecord:
        """A record of ``tasks``' errors over ``steps`` steps: a closed-form stack's, which
        has no QP to compare with its closed form."""
        return cls(np.zeros((steps, len(tasks), 2)), list(tasks))

    def record(self, k: int, qd: np.ndarray, problem: Any, resolver: Any) -> None:
        """Row k: each task's two error norms after the step."""
        self.record_errors(k)

    def csv_columns(self, results: Results) -> list[tuple[str, np.ndarray]]:
        return self.task_columns()

    def rerun_series(self, results: Results) -> dict[str, np.ndarray]:
        return self.task_series()

    def summary(self) -> dict:
        return {task.name: self.task_figures(i) for i, task in enumerate(self.tasks)}


@dataclass
class StackRecord(TaskErrors, Comparison):
    """The QP's :class:`~qpik.resolvers.qp.record.Comparison` (``qd_diff``,
    ``n_active``, ``status``, ``solve_us``) of the stack's command against the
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
            np.zeros(steps, dtype=np.int64),
            np.zeros(steps, dtype=np.int64),
            np.zeros(steps),
            np.zeros((steps, n)),
            np.zeros((steps, n)),
            np.zeros((steps, n)),
            np.zeros((steps, n)),
            np.zeros((steps, len(tasks), 2)),
            list(tasks),
            np.zeros((steps, len(levels or ())), dtype=np.int64),
            list(levels or ()),
        )

    def record(self, k: int, qd: np.ndarray, problem, resolver) -> None:
        """Row k from the command and the resolver's state (``problem`` is unused: the
        stack's closed form is computed with its solve)."""
        self.qd[k] = qd
        self.cf[k] = resolver.last_closed_form
        self.lb[k], self.ub[k] = resolver.last_bounds
        self.n_active[k] = resolver.n_active
        self.status[k] = int(resolver.status)
        self.solve_us[k] = resolver.solve_ns / 1e3
        self.record_errors(k)
        if self.levels:
            self.level_status[k] = resolver.level_status

    def level_series(self) -> dict[int, np.ndarray]:
        """Each level's outcome code per step, by priority (steps.csv's
        ``level<priority>_status`` names, the Rerun recording's ``levels/<priority>/status``
        codes of :data:`~qpik.stack.level.LEVEL_STATUS`)."""
        return {lv.priority: self.level_status[:, i] for i, lv in enumerate(self.levels)}

    @property
    def qd_closed_form(self) -> np.ndarray:
        """The task-priority closed form at each step (N, n) [rad/s]."""
        return self.cf

    @cached_property
    def constrained(self) -> np.ndarray:
        """As a QP's (:attr:`Comparison.constrained`), and the steps where any level was
        limited or failed: a level held at a bound moves the levels below it too, though
        the final command may touch no bound."""
        limited = LEVEL_STATUS.index("limited"), LEVEL_STATUS.index("failed")
        levels = np.isin(self.level_status, limited).any(axis=1) if self.levels else False
        return super().constrained | levels

    def csv_columns(self, results: Results) -> list[tuple[str, np.ndarray]]:
        """The QP's columns, then ``task_<name>_<error>`` and ``level<p>_status``."""
        cols = super().csv_columns(results) + self.task_columns()
        names = np.array(LEVEL_STATUS)
        cols += [(f"level{p}_status", names[c]) for p, c in self.level_series().items()]
        return cols

    def rerun_series(self, results: Results) -> dict[str, np.ndarray]:
        """The QP's series, then ``tasks/<name>/<error>`` and ``levels/<p>/status``
        (codes of :data:`~qpik.stack.level.LEVEL_STATUS`)."""
        series = {**super().rerun_series(results), **self.task_series()}
        for priority, codes in self.level_series().items():
            series[f"levels/{priority}/status"] = codes.astype(float)
        return series

    def summary(self) -> dict:
        """The QP summary's keys (differences where no bound was active and over all
        steps, steps per status) and, under ``tasks``, each task's final and largest
        errors."""
        out = super().summary()
        tasks: dict = {}
        for i, task in enumerate(self.tasks):
            entry: dict = {"type": task.type, "priority": task.priority, "weight": task.weight}
            tasks[task.name] = {**entry, **self.task_figures(i)}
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
