"""The per-step record of a run: arrays allocated once, filled by the stepper."""

from __future__ import annotations

from typing import Any

import numpy as np

from qpik.model.robot import Robot
from qpik.record.base import StepRecord
from qpik.record.results import Results
from qpik.reference import Reference

__all__ = ["StepLog"]


class StepLog:
    """Per-step arrays of a run, allocated once; :meth:`record` fills row k from the
    controller and robot state of the step; :meth:`results` wraps them up. The stepper
    writes the timings (``step_ns``: the command; ``cycle_ns``: command and plant) and
    attaches the run's other records (:class:`~qpik.record.base.StepRecord`: the
    resolver's diagnostics, the safety filter's, the closest pair's, the physics
    plant's) with :meth:`attach`; :attr:`records` holds them by key."""

    def __init__(self, steps: int, n: int) -> None:
        self.steps = steps
        self.q = np.empty((steps, n))
        self.qd = np.empty((steps, n))
        self.position = np.empty((steps, 3))
        self.quat = np.empty((steps, 4))
        self.law_error = np.empty((steps, 6))  # the law's full error [e_p; e_o]
        self.jacobian = np.empty((steps, 6, n))
        self.step_ns = np.zeros(steps, dtype=np.int64)  # [ns]
        self.cycle_ns = np.zeros(steps, dtype=np.int64)  # [ns]
        #: The attached records by key, in :attr:`~qpik.record.base.StepRecord.place` order.
        self.records: dict[str, StepRecord] = {}

    def attach(self, record: StepRecord | None, key: str | None = None) -> None:
        """Keep ``record`` under its key (None: drop what ``key`` held)."""
        if record is None:
            if key is not None:
                self.records.pop(key, None)
            return
        self.records[record.key] = record
        self.records = dict(sorted(self.records.items(), key=lambda item: item[1].place))

    def get(self, key: str) -> Any:
        """The record attached under ``key``, or None."""
        return self.records.get(key)

    # The stepper's own three, by name (it feeds each from its source every step).
    @property
    def diagnostics(self) -> Any:
        """The resolver's record (key ``qp``; :meth:`qpik.stack.StackResolver.recorder`)."""
        return self.records.get("qp")

    @diagnostics.setter
    def diagnostics(self, record: StepRecord | None) -> None:
        self.attach(record, "qp")

    @property
    def safety(self) -> Any:
        """The safety filter's record (:class:`~qpik.run.safety.SafetyRecord`)."""
        return self.records.get("safety")

    @safety.setter
    def safety(self, record: StepRecord | None) -> None:
        self.attach(record, "safety")

    @property
    def collision(self) -> Any:
        """The closest pair's record (:class:`~qpik.record.CollisionRecord`)."""
        return self.records.get("collision")

    @collision.setter
    def collision(self, record: StepRecord | None) -> None:
        self.attach(record, "collision")

    def record(
        self, k: int, q: np.ndarray, qd: np.ndarray, robot: Robot, error: np.ndarray
    ) -> None:
        """Row k: joints, command, the robot's current end-effector pose and Jacobian
        (update the robot to the state to record first), the law's error."""
        self.q[k] = q
        self.qd[k] = qd
        self.position[k] = robot.position
        robot.quat(self.quat[k])
        self.law_error[k] = error
        self.jacobian[k] = robot.jacobian()

    def truncate(self, steps: int) -> None:
        """Keep the first ``steps`` rows (a run that ended early), in every per-step
        array and every attached record."""
        n = self.steps
        for name, value in list(vars(self).items()):
            if isinstance(value, np.ndarray) and len(value) == n:
                setattr(self, name, value[:steps])
        for record in self.records.values():
            record.truncate(steps, n)
        self.steps = steps

    def results(
        self,
        robot: Robot,
        reference: Reference,
        q_final: np.ndarray,
        meta: dict,
        physics: StepRecord | None = None,
    ) -> Results:
        records = dict(self.records)
        if physics is not None:
            records[physics.key] = physics
        return Results(
            robot=robot,
            reference=reference,
            q=self.q,
            qd=self.qd,
            position=self.position,
            quat=self.quat,
            law_error=self.law_error,
            jacobian=self.jacobian,
            step_us=self.step_ns / 1e3,
            q_final=q_final,
            meta=meta,
            records=records,
        )
