"""The interface of a per-step record beside a run's own arrays (the resolver's
diagnostics, the safety filter's, the closest pair's, the physics plant's): what it adds to
``steps.csv``, the Rerun recording and ``summary.json``.

A record class sets :attr:`StepRecord.key` and registers itself (:data:`RECORDS`) by being
defined. The stepper attaches each record of a run to its :class:`~qpik.record.StepLog`
(:meth:`~qpik.record.StepLog.attach`); the log, :class:`~qpik.record.Results`, the CSV
writer, the Rerun sink and the service's recording then go over what is attached, in
:attr:`~StepRecord.place` order, and never name a record. A new record is one class: its
arrays, its ``record(k, ...)`` for the stepper, and the three hooks below.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:
    from qpik.record.results import Results

__all__ = ["AFTER_JOINTS", "RECORDS", "RingContext", "StepRecord"]

#: A :attr:`StepRecord.place` from here on puts its columns after the joints' in steps.csv.
AFTER_JOINTS = 100
#: Every record class by its key (classes may share one: a QP's and a stack's ``qp``).
RECORDS: dict[str, list[type[StepRecord]]] = {}


@dataclass(frozen=True)
class RingContext:
    """What a record rebuilt from the service's step ring needs beside the rows: the
    collision block's pair names and d_min [m], the stack's tasks as ``(name, (error,
    error))``."""

    pairs: list[str] = field(default_factory=list)
    minimum_distance: float = math.nan
    tasks: list[tuple[str, tuple[str, str]]] = field(default_factory=list)


class StepRecord:
    """Per-step arrays (``N`` rows, one per control step) of one part of a run.

    Subclasses are dataclasses of arrays; they set :attr:`key` (the attribute of
    :class:`~qpik.record.Results` and the key of ``summary.json`` they fill) and
    :attr:`place`, and override the hooks that add something.
    """

    #: The record's name: ``results.<key>``, ``summary.json``'s ``<key>``.
    key: ClassVar[str]
    #: Where its columns go in steps.csv: after the law error in increasing place, or
    #: after the joints from :data:`AFTER_JOINTS` on.
    place: ClassVar[int] = 50

    #: Its columns in the service's step ring, by name and width (the ring lays them out
    #: for the records it carries: :data:`qpik.service.wire.ring.RING_RECORDS`).
    ring_columns: ClassVar[dict[str, int]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        key = getattr(cls, "key", None)
        if key is not None:
            RECORDS.setdefault(key, []).append(cls)

    def csv_columns(self, results: Results) -> list[tuple[str, np.ndarray]]:
        """steps.csv's columns of the record: ``(name, values per step)``."""
        return []

    def rerun_series(self, results: Results) -> dict[str, np.ndarray]:
        """Scalar series for the Rerun timeline, by entity path under the run."""
        return {}

    def report(self, results: Results) -> dict:
        """The record's ``summary.json`` entry (its ``summary()`` by default)."""
        summary = getattr(self, "summary", None)
        return summary() if summary is not None else {}

    @classmethod
    def from_rows(cls, col: Callable[[str], np.ndarray], context: RingContext) -> StepRecord | None:
        """The record of a service recording's ring rows (``col(name)``: a column over
        them), or None where they hold none of it."""
        return None

    def truncate(self, steps: int, total: int) -> None:
        """Keep the first ``steps`` of ``total`` rows in every per-step array (a run that
        ended early)."""
        if not dataclasses.is_dataclass(self):
            return
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray) and value.ndim and len(value) == total:
                setattr(self, f.name, value[:steps])
