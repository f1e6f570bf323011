"""Per-step diagnostics of a stack run: the QP against its closed-form twin, each task's error."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import ClassVar

import numpy as np

from qpik.resolvers.qp.status import STATUS_NAMES

__all__ = ["StackRecord"]


@dataclass
class StackRecord:
    """What :class:`~qpik.resolvers.qp.QPRecord` records for one task (``qd_diff``,
    ``n_active``, ``status``, ``solve_us``), for the stack's command against the
    task-priority closed form, and two error norms of every task at every step
    (``errors``: steps x tasks x 2, named by each task's ``error_names``)."""

    rel_floor: ClassVar[float] = 1e-6  # [rad/s]

    n_active: np.ndarray
    status: np.ndarray
    solve_us: np.ndarray
    qd: np.ndarray = field(repr=False)
    cf: np.ndarray = field(repr=False)
    lb: np.ndarray = field(repr=False)
    ub: np.ndarray = field(repr=False)
    errors: np.ndarray = field(repr=False)
    tasks: list = field(default_factory=list, repr=False)

    @classmethod
    def empty(cls, steps: int, n: int, tasks: list) -> StackRecord:
        return cls(
            np.zeros(steps, dtype=np.int64), np.zeros(steps, dtype=np.int64), np.zeros(steps),
            np.zeros((steps, n)), np.zeros((steps, n)), np.zeros((steps, n)),
            np.zeros((steps, n)), np.zeros((steps, len(tasks), 2)), list(tasks),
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

    @cached_property
    def names(self) -> np.ndarray:
        """The status of each step by name."""
        return np.array([STATUS_NAMES[int(s)] for s in self.status])

    @cached_property
    def qd_diff(self) -> np.ndarray:
        """``|q_dot - q_dot_cf|`` [rad/s] per step."""
        return np.linalg.norm(self.qd - self.cf, axis=1)

    @cached_property
    def qd_diff_rel(self) -> np.ndarray:
        norm = np.linalg.norm(self.cf, axis=1)
        return self.qd_diff / np.maximum(norm, self.rel_floor)

    @cached_property
    def constrained(self) -> np.ndarray:
        """Steps with an active bound, a closed form outside the bounds, or no QP solution."""
        outside = np.any((self.cf < self.lb - 1e-9) | (self.cf > self.ub + 1e-9), axis=1)
        return (self.n_active > 0) | outside | (self.status >= 2)

    def summary(self) -> dict:
        """The QP summary's keys (differences where no bound was active and over all
        steps, steps per status) and, under ``tasks``, each task's final and largest
        errors."""
        free = ~self.constrained
        out: dict = {}
        for label, mask in (("inactive", free), ("all", np.ones_like(free))):
            for key in ("qd_diff", "qd_diff_rel"):
                values = getattr(self, key)[mask]
                out[f"max_{key}_{label}"] = float(values.max()) if values.size else None
                out[f"median_{key}_{label}"] = float(np.median(values)) if values.size else None
        out["steps_inactive"] = int(free.sum())
        out["status_counts"] = {
            name: int(np.count_nonzero(self.status == code)) for code, name in STATUS_NAMES.items()
        }
        out["median_solve_us"] = float(np.median(self.solve_us)) if len(self.solve_us) else None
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
        return out
