"""A per-step record is one class: once defined and attached, steps.csv, summary.json and
the log's truncation carry it without a line in the sinks (qpik.record.base)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from qpik.config import read_task_dict
from qpik.paths import data_dir
from qpik.record import StepLog
from qpik.record.base import AFTER_JOINTS, RECORDS, StepRecord
from qpik.sinks.files import step_table
from qpik.task import load_task


@dataclass
class _Odometer(StepRecord):
    """A record of a made-up sensor: one value per step, one column, a summary."""

    key = "odometer"
    place = 40
    value: np.ndarray

    def csv_columns(self, results):
        return [("odometer", self.value)]

    def summary(self) -> dict:
        return {"total": float(self.value.sum())}


@dataclass
class _Late(_Odometer):
    """The same, placed after the joints."""

    key = "late"
    place = AFTER_JOINTS + 1

    def csv_columns(self, results):
        return [("late", self.value)]


def _short_run():
    data = read_task_dict(data_dir("tasks") / "ur10_seed_qp.yaml")
    data["reference"]["tfinal"] = 0.1  # [s]
    return load_task(data).run()


def test_a_defined_record_registers_itself():
    """Defining a subclass with a key puts it in the registry under that key."""
    assert _Odometer in RECORDS["odometer"]
    assert any(cls.__name__ == "StackRecord" for cls in RECORDS["qp"])


def test_an_attached_record_reaches_the_csv_and_the_summary_in_its_place():
    """Its column comes after the QP's (place 10) and before the joints; a record placed
    from AFTER_JOINTS comes after them; summary.json has its entry under its key."""
    results = _short_run()
    n = len(results.q)
    odometer, late = _Odometer(np.arange(n, dtype=float)), _Late(np.ones(n))
    results = dataclasses.replace(
        results, records={"late": late, "odometer": odometer, **results.records}
    )
    header, cols = step_table(results)
    at = header.index("odometer")
    assert header.index("solve_us") < at < header.index(f"q_{results.robot.joint_names[0]}")
    assert header[-1] == "late"
    np.testing.assert_array_equal(cols[at], odometer.value)
    summary = results.summary()
    assert summary["odometer"] == {"total": float(np.arange(n).sum())}
    assert list(results.records) == ["qp", "odometer", "late"]


def test_the_log_truncates_every_attached_record():
    """A run that ends early keeps the first rows of each attached record; attach(None,
    key) drops one."""
    log = StepLog(5, 2)
    log.attach(_Odometer(np.arange(5.0)))
    log.truncate(3)
    np.testing.assert_array_equal(log.get("odometer").value, [0.0, 1.0, 2.0])
    log.attach(None, "odometer")
    assert log.get("odometer") is None
