"""Per-step diagnostics of a QP run: the comparison with the closed form, active bounds,
status, solve time."""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from qpik.record.base import StepRecord
from qpik.resolvers.qp.status import STATUS_NAMES

if TYPE_CHECKING:
    from qpik.record.results import Results

__all__ = ["Comparison"]


class Comparison(StepRecord):
    """A QP's commands against its closed form, per step: what the stack's record
    (:class:`~qpik.stack.record.StackRecord`) derives from ``qd``,
    ``qd_closed_form``, the bounds, ``n_active``, ``status`` and ``solve_us``. In
    steps.csv (first after the law error) and on the Rerun timeline (``qp/...``):
    ``qd_diff``, ``qd_diff_rel``, ``n_active``, ``status`` (by name in the CSV) and
    ``solve_us``."""

    key = "qp"
    place = 10
    rel_floor: ClassVar[float] = 1e-6  # [rad/s]
    qd: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    n_active: np.ndarray
    status: np.ndarray
    solve_us: np.ndarray

    @property
    def qd_closed_form(self) -> np.ndarray:
        """The closed form's command at each step (N, n) [rad/s]: each record's own."""
        raise NotImplementedError

    @cached_property
    def names(self) -> np.ndarray:
        """The status of each step by name."""
        return np.array([STATUS_NAMES[int(s)] for s in self.status])

    def csv_columns(self, results: Results) -> list[tuple[str, np.ndarray]]:
        return [
            ("qd_diff", self.qd_diff),
            ("qd_diff_rel", self.qd_diff_rel),
            ("n_active", self.n_active),
            ("status", self.names),
            ("solve_us", self.solve_us),
        ]

    def rerun_series(self, results: Results) -> dict[str, np.ndarray]:
        return {
            "qp/qd_diff": self.qd_diff,
            "qp/qd_diff_rel": self.qd_diff_rel,
            "qp/n_active": self.n_active.astype(float),
            "qp/status": self.status.astype(float),
            "qp/solve_us": self.solve_us,
        }

    @cached_property
    def qd_diff(self) -> np.ndarray:
        return np.linalg.norm(self.qd - self.qd_closed_form, axis=1)

    @cached_property
    def qd_diff_rel(self) -> np.ndarray:
        norm = np.linalg.norm(self.qd_closed_form, axis=1)
        return self.qd_diff / np.maximum(norm, self.rel_floor)

    @cached_property
    def constrained(self) -> np.ndarray:
        """Steps with an active bound, a closed form outside the bounds, or no QP solution."""
        cf = self.qd_closed_form
        outside = np.any((cf < self.lb - 1e-9) | (cf > self.ub + 1e-9), axis=1)
        return (self.n_active > 0) | outside | (self.status >= 2)

    def summary(self) -> dict:
        """Differences where no bound was active and over all steps; steps per status.

        A step counts as unconstrained when no bound is active at the QP's solution and
        the closed-form velocity lies inside the bounds (then the two must agree); this
        does not depend on how closely a solver approaches an active bound.
        """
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
        out["median_solve_us"] = float(np.median(self.solve_us))
        return out
