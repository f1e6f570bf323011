"""Every shipped task still gives the figures checked in at tests/data/shipped_figures.json
(errors, manipulability, cond, joint speeds, limit-violation and QP status counts) to
1e-9 relative: a refactoring that changes behaviour fails here."""

from __future__ import annotations

import json
import math

import pytest
from golden import TABLE, compute_one, shipped_tasks

EXPECTED = json.loads(TABLE.read_text())


def _compare(got, want, where: str) -> None:
    if isinstance(want, dict):
        assert set(got) == set(want), f"{where}: keys {sorted(got)} != {sorted(want)}"
        for key in want:
            _compare(got[key], want[key], f"{where}.{key}")
    elif isinstance(want, float) and isinstance(got, float):
        assert math.isclose(got, want, rel_tol=1e-9, abs_tol=1e-12), f"{where}: {got} != {want}"
    else:
        assert got == want, f"{where}: {got} != {want}"


def test_every_shipped_task_has_figures():
    """The table covers exactly the shipped tasks."""
    assert sorted(p.stem for p in shipped_tasks()) == sorted(EXPECTED)


@pytest.mark.parametrize("task", sorted(EXPECTED))
def test_shipped_task_figures_are_unchanged(task):
    """The task's accuracy figures equal the checked-in ones."""
    _compare(compute_one(task), EXPECTED[task], task)
