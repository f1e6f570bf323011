"""The benchmark's goals, read from ``targets.json`` beside this file, judged from the
measured rows."""

from __future__ import annotations

import json
import operator
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["TARGETS_FILE", "judge", "load_targets"]

#: The goals: each names its cases, the column, how the values combine, the comparison
#: and the target.
TARGETS_FILE = Path(__file__).with_name("targets.json")

_OPS = {"<=": operator.le, ">=": operator.ge}
_COMBINE: dict[str, Callable[[list[float]], float]] = {
    "value": lambda v: v[0],
    "ratio": lambda v: v[0] / v[1],
    "difference": lambda v: v[0] - v[1],
    "max": max,
}


def load_targets(path: Path = TARGETS_FILE) -> dict[str, Any]:
    """The targets file as a dict: ``source`` (where the goals come from) and ``goals``."""
    return json.loads(path.read_text())


def judge(latency: list[dict[str, Any]], targets: dict[str, Any] | None = None) -> list[dict]:
    """One row per goal: the measured value and whether it is met (None where the run
    lacks the cases, or the goal is only reported)."""
    targets = targets if targets is not None else load_targets()
    rows = {r["case"]: r for r in latency if r.get("status") == "ok"}
    out = []
    for g in targets["goals"]:
        found = [rows[c].get(g["key"]) for c in g["cases"] if c in rows]
        values = [float(v) for v in found if v is not None]
        complete = len(values) == len(g["cases"]) or (g["combine"] == "max" and values)
        measured = _COMBINE[g["combine"]](values) if complete else None
        op = _OPS.get(g["op"])
        met = None if measured is None or op is None else bool(op(measured, g["target"]))
        shown = "reported" if op is None else f"{g['op']} {g['target']:g}"
        out.append({"goal": g["goal"], "measured": measured, "target": shown, "met": met})
    return out
