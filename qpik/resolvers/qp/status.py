"""The per-step outcome of a QP resolver."""

from __future__ import annotations

from enum import IntEnum

__all__ = ["STATUS_NAMES", "QPStatus"]


class QPStatus(IntEnum):
    """Per-step outcome of a QP resolver (``steps.csv``'s ``status``)."""

    OK = 0  # solved, no bound active
    LIMITED = 1  # solved, at least one bound active
    FALLBACK = 2  # no QP solution: closed-form DLS clipped into the bounds
    FAILED = 3  # no QP solution: held (the command nearest zero inside the bounds)
    RECOVERING = 4  # a joint outside its range moves back at its velocity limit
    COLLISION = 5  # solved, at least one collision row (velocity damper) active


#: Status names by value, as steps.csv and summary.json write them.
STATUS_NAMES: dict[int, str] = {s.value: s.name.lower() for s in QPStatus}
