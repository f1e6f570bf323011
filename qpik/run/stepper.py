"""The one control loop: every period, measure the plant, command it, record the step.

Every run goes through :class:`Stepper`: the batch run (kinematic or physics plant), a
switching script (the controller manager as the driver), the benchmark (stepped in
blocks, interleaved with other cases) and the controller service (stepped online).
They differ only in the driver, the plant and whether a :class:`~qpik.record.StepLog`
listens.
"""

from __future__ import annotations

import time
from typing import Any, Protocol, runtime_checkable

import numpy as np

from qpik.errors import ControlError, InvalidArgument
from qpik.laws import Problem
from qpik.model.collision import DistanceRows
from qpik.model.robot import Robot
from qpik.record.collision import CollisionRecord
from qpik.record.results import Results
from qpik.record.steplog import StepLog
from qpik.reference import Reference
from qpik.run.controller_like import ControllerLike
from qpik.run.plant import Measurement, Plant
from qpik.run.safety import SafetyFilter, SafetyRecord

__all__ = ["Driver", "Stepper", "Tracking", "follow"]

_clock = time.perf_counter_ns


@runtime_checkable
class Driver(Protocol):
    """What turns a measurement into a joint velocity command, step by step."""

    @property
    def controller(self) -> ControllerLike | None:
        """The controller whose law and resolver run this step (None when none does)."""
        ...

    def reset(self) -> None:
        """Start a run at rest (the plant is not measured here: a measurement may cost a
        draw of its noise)."""
        ...

    def update(
        self, q: np.ndarray, qvel: np.ndarray, k: int, t: float, period: float
    ) -> np.ndarray:
        """The command [rad/s] of step ``k`` at time ``t`` [s] from the measured joints
        ``q`` [rad] and ``qvel`` [rad/s]; ``period`` [s] is the time this step spans
        (ros2_control's ``update(time, period)``): one control period, or more after
        deadlines a real-time loop skipped."""
        ...

    def problem(self) -> Problem | None:
        """The law's problem of the last command (None when no law ran)."""
        ...


class Tracking:
    """A controller following a sampled reference: step ``k`` tracks sample ``k``."""

    def __init__(self, controller: ControllerLike, reference: Reference) -> None:
        self.controller = controller
        self.reference = reference

    def reset(self) -> None:
        self.controller.reset()

    def update(
        self, q: np.ndarray, qvel: np.ndarray, k: int, t: float, period: float
    ) -> np.ndarray:
        self.controller.at_step(k)
        return self.controller.step(q, self.reference.sample(k))

    def problem(self) -> Problem | None:
        return self.controller.last_problem


class Stepper:
    """Drives ``plant`` with ``driver``, one control step per :meth:`step`.

    Per step: ``m = plant.measure()``; ``qd = driver.update(m.q, m.qvel, k, t, period)``, then
    the safety filter if there is one (:mod:`qpik.run.safety`);
    record (the true joints, the command, the end-effector pose and Jacobian there, the
    law's error, the resolver's diagnostics); ``plant.apply(qd, k)``. ``step_ns`` times
    the command alone (kinematics, law, resolver), ``cycle_ns`` the command and the
    plant's period (the integration, for the kinematic plant), not the recording.

    Args:
        robot: The robot the driver's laws read (and the recording uses).
        driver: See :class:`Driver`.
        plant: See :class:`~qpik.run.plant.Plant`.
        log: Where to record, or None (a service, a pure timing loop).
        safety: Runtime safety applied to every command, or None.
        monitor: Geom pairs (:class:`~qpik.model.collision.DistanceRows`) whose closest
            distance the log records each step at the true joints, or None.
    """

    def __init__(
        self,
        robot: Robot,
        driver: Driver,
        plant: Plant,
        log: StepLog | None = None,
        safety: SafetyFilter | None = None,
        monitor: DistanceRows | None = None,
    ) -> None:
        self.robot = robot
        self.monitor = monitor
        self.driver = driver
        self.plant = plant
        self.log = log
        self.safety = safety
        self.dt = plant.dt
        self.last_command: np.ndarray | None = None
        self.measurement: Measurement | None = None  # the last step's plant measurement
        #: The step the log's row 0 records (a service records in chunks).
        self.log_offset = 0
        self._no_error = np.zeros(6)

    def reset(self) -> None:
        """Start at the plant's current state, at rest."""
        self.driver.reset()
        controller = self.driver.controller
        log = self.log
        if log is None:
            return
        log.safety = None if self.safety is None else SafetyRecord.empty(log.steps)
        mon = self.monitor
        log.collision = None
        if mon is not None:
            names = [mon.pairs.name(i) for i in range(len(mon.pairs))]
            log.collision = CollisionRecord.empty(log.steps, names, mon.d_min)
        log.diagnostics = None
        if controller is not None and log.steps:
            log.diagnostics = controller.resolver.recorder(log.steps)

    def step(self, k: int, period: float | None = None) -> np.ndarray:
        """Control step ``k``: measure, command, record, apply. Returns the command.
        ``period`` [s]: the time the step spans (None: the plant's ``dt``).

        Raises:
            ControlError: The step failed (singular, non-finite, diverged); the message
                names the step and its time.
        """
        plant, t = self.plant, k * self.dt
        try:
            m = self.measurement = plant.measure()
            t0 = _clock()
            span = self.dt if period is None else period
            qd = resolved = self.driver.update(m.q, m.qvel, k, t, span)
            if self.safety is not None:  # after the resolver: singularity, limits
                qd = self.safety.filter(m.q, resolved, self.driver.problem())
            t1 = _clock()
            log = self.log
            early = log is not None and not getattr(plant, "record_after_apply", False)
            if early and log is not None:  # before apply: the plant may move m's arrays
                self._record(log, k - self.log_offset, m, qd, resolved, t1 - t0)
            t2 = _clock()
            plant.apply(qd, k)
            t3 = _clock()
            if log is not None:
                if not early:  # a robot waiting for its command: answered first
                    self._record(log, k - self.log_offset, m, qd, resolved, t1 - t0)
                log.cycle_ns[k - self.log_offset] = t1 - t0 + t3 - t2
        except ControlError as exc:
            raise type(exc)(str(exc), step=k, t=t) from None
        self.last_command = qd
        return qd

    def _record(
        self, log: StepLog, k: int, m, qd: np.ndarray, resolved: np.ndarray, step_ns: int
    ) -> None:
        log.step_ns[k] = step_ns
        driver = self.driver
        problem = driver.problem()
        controller = driver.controller
        if log.diagnostics is not None and problem is not None and controller is not None:
            # The resolver's own command (before the safety filter) against its closed form.
            log.diagnostics.record(k, resolved, problem, controller.resolver)
        # The pose the arm really has: the robot as the law left it where the measurement
        # is exact and the law ran at it, else updated to the true joints.
        if problem is None or not self.plant.exact:
            self.robot.update(m.q_true)
        error = self._no_error if problem is None else problem.error
        log.record(k, m.q_true, qd, self.robot, error)
        if log.safety is not None:
            log.safety.record(k, self.safety)
        if log.collision is not None:  # at the true joints, where the robot now is
            log.collision.record(k, self.monitor)

    def run(self, steps: int, reference: Reference, meta: dict | None = None) -> Results:
        """Reset, then ``steps`` steps; the recorded run (``reference`` for its errors)."""
        if self.log is None:
            self.log = StepLog(steps, self.robot.n)
        self.reset()
        for k in range(steps):
            self.step(k)
        return self.log.results(
            self.robot, reference, self.plant.final_q(), dict(meta or {}), self.plant.record()
        )


def follow(
    controller: ControllerLike,
    reference: Reference,
    q0: np.ndarray,
    physics: Any = None,
    meta: dict | None = None,
    safety: Any = None,
) -> Results:
    """Follow ``reference`` from ``q0`` with ``controller``, one step per sample, on the
    kinematic plant (``q_{k+1} = q_k + q_dot_k dt``) or, with ``physics`` (a
    :class:`~qpik.run.physics.PhysicsParams`), in MuJoCo under velocity servos; with
    ``safety`` (a :class:`~qpik.run.safety.SafetyParams`), its filter after the resolver.

    Raises:
        ControlError: A step failed (singular, non-finite); the message names the step.
        InvalidArgument: A controller, reference or ``q0`` of the wrong kind or shape.
    """
    if not isinstance(controller, ControllerLike):
        raise InvalidArgument(
            f"follow: controller must be a qpik.Controller, got {type(controller).__name__}"
        )
    if not isinstance(reference, Reference):
        raise InvalidArgument(
            f"follow: reference must be a qpik.Reference (e.g. qpik.load_task(NAME).reference), "
            f"got {type(reference).__name__}"
        )
    n = controller.robot.n
    try:
        q0 = np.array(q0, dtype=float)
    except (TypeError, ValueError):
        raise InvalidArgument(f"follow: q0 must be {n} joint positions [rad]") from None
    if q0.shape != (n,) or not np.isfinite(q0).all():
        raise InvalidArgument(
            f"follow: q0 must be {n} finite joint positions [rad], got shape {q0.shape}"
        )
    steps, dt = len(reference), reference.dt
    if physics is None:
        from qpik.run.kinematic import KinematicPlant

        plant: Any = KinematicPlant(q0, dt)
    else:
        from qpik.run.physics import PhysicsPlant

        plant = PhysicsPlant(controller.robot, physics, q0, dt, steps)
        meta = {**(meta or {}), "simulation": "physics"}
    log = StepLog(steps, controller.robot.n)
    guard = None
    if safety is not None:
        guard = SafetyFilter(controller.robot, safety, dt, controller.law.rows)
    stepper = Stepper(controller.robot, Tracking(controller, reference), plant, log, guard)
    return stepper.run(steps, reference, meta)
