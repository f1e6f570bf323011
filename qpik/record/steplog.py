"""The per-step record of a run: arrays allocated once, filled by the stepper."""

from __future__ import annotations

from typing import Any

import numpy as np

from qpik.model.robot import Robot
from qpik.record.results import Results
from qpik.reference import Reference

__all__ = ["StepLog"]


class StepLog:
    """Per-step arrays of a run, allocated once; :meth:`record` fills row k from the
    controller and robot state of the step; :meth:`results` wraps them up. The stepper
    writes the timings (``step_ns``: the command; ``cycle_ns``: command and plant) and
    attaches the resolver's ``diagnostics`` recorder (see
    :meth:`qpik.resolvers.Resolver.recorder`)."""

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
        self.diagnostics: Any = None
        self.safety: Any = None  # the safety filter's recorder (qpik.run.safety.SafetyRecord)
        self.collision: Any = None  # the closest pair's recorder (qpik.record.CollisionRecord)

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
        array, the resolver's, the safety filter's and the collision record's too."""
        import dataclasses

        n = self.steps
        for name, value in list(vars(self).items()):
            if isinstance(value, np.ndarray) and len(value) == n:
                setattr(self, name, value[:steps])
        for record in (self.diagnostics, self.safety, self.collision):
            if record is None or not dataclasses.is_dataclass(record):
                continue
            for f in dataclasses.fields(record):
                value = getattr(record, f.name)
                if isinstance(value, np.ndarray) and len(value) == n:
                    setattr(record, f.name, value[:steps])
        self.steps = steps

    def results(
        self,
        robot: Robot,
        reference: Reference,
        q_final: np.ndarray,
        meta: dict,
        physics: Any = None,
    ) -> Results:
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
            qp=self.diagnostics,
            safety=self.safety,
            collision=self.collision,
            physics=physics,
        )
