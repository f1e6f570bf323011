"""One benchmark case on the shared stepper: the task's controller, or plain
``mink.solve_ik`` as the outside baseline, on the kinematic plant."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from qpik.bench.cases import Case
from qpik.config import parse_task_config
from qpik.record import Results, StepLog
from qpik.reference import Reference
from qpik.run.kinematic import KinematicPlant
from qpik.run.stepper import Stepper, Tracking
from qpik.task import build_task

__all__ = ["CaseRunner", "MinkBaselineDriver", "make_runner"]


class CaseRunner:
    """One case: the task's controller on the kinematic plant, stepped by the shared
    :class:`~qpik.run.stepper.Stepper` one step at a time (so cases can interleave),
    recording into its :class:`~qpik.record.StepLog` (``cycle_ns``: the whole step with
    the integration; the controller's ``solve_ns``: the resolver alone)."""

    def __init__(self, case: Case, task: dict, steps: int) -> None:
        self.case = case
        self.failed: str | None = None
        data = {**task, "law": {**task.get("law", {}), "name": case.law}, "resolver": case.resolver}
        if case.collision is not None:
            data["collision"] = case.collision
        t = build_task(parse_task_config(data, source=case.label))
        self.robot, reference = t.robot, t.reference
        self.N = min(steps, len(reference))
        if len(reference) > self.N:  # the recorded stretch, so Results line up with it
            reference = Reference(
                reference.dt,
                reference.position[: self.N],
                reference.quat[: self.N],
                reference.linear_velocity[: self.N],
                reference.angular_velocity[: self.N],
            )
        self.reference = reference
        self.controller = t.controller
        self.solve = np.zeros(self.N, dtype=np.int64)
        self.stepper = self._stepper(t)
        log = self.stepper.log
        assert log is not None  # _stepper gives it one
        self.log: StepLog = log
        self.stepper.reset()

    def _stepper(self, t) -> Stepper:
        plant = KinematicPlant(t.q0, self.reference.dt)
        if self.case.own_loop:
            driver: Any = OwnLoopDriver(self.controller, self.reference, self.case.own_loop)
        else:
            driver = Tracking(self.controller, self.reference)
        safety = None
        if self.case.safety:
            from qpik.run.safety import SafetyFilter, SafetyParams

            safety = SafetyFilter(
                self.robot, SafetyParams.servo_defaults(), self.reference.dt, t.controller.law.rows
            )
        return Stepper(self.robot, driver, plant, StepLog(self.N, self.robot.n), safety)

    def step(self, k: int) -> None:
        self.stepper.step(k)
        self.solve[k] = self.controller.solve_ns

    def results(self) -> Results:
        """What was recorded, as a run's Results (accuracy and safety come from there)."""
        log = self.log
        return log.results(self.robot, self.reference, self.stepper.plant.final_q(), {})


class OwnLoopDriver:
    """A user's own loop: each step moves a :class:`~qpik.reference.Target` (``set``) or
    builds a :meth:`~qpik.reference.Sample.from_pose`, then calls ``Controller.step``."""

    def __init__(self, controller, reference: Reference, how: str) -> None:
        from qpik.reference import Sample, Target

        self.controller, self.reference, self.how = controller, reference, how
        s = reference.sample(0)
        self.target = Target(s.position, s.quat, s.twist)
        self._from_pose = Sample.from_pose

    def reset(self) -> None:
        self.controller.reset()

    def update(
        self, q: np.ndarray, qvel: np.ndarray, k: int, t: float, period: float
    ) -> np.ndarray:
        s = self.reference.sample(k)
        if self.how == "target":
            self.target.set(s.position, s.quat, s.twist)
            return self.controller.step(q, self.target)
        return self.controller.step(q, self._from_pose(s.position, s.quat, s.twist))

    def problem(self):
        return self.controller.last_problem


class MinkBaselineDriver:
    """Plain mink as the driver: FrameTask (dead-beat, no feedforward) + PostureTask +
    ConfigurationLimit, set up as mink's arm examples do, solved by ``mink.solve_ik``
    from the measured joints. With ``velocity``, also mink's ``VelocityLimit`` at the
    robot's ``v_max`` [rad/s], as mink's UR5e example adds it: the joint limits qpik's QP
    holds, both kinds (plain, mink's command may exceed the joints' speed limits)."""

    controller = None

    def __init__(self, robot, reference: Reference, q0: np.ndarray, velocity: bool = False) -> None:
        import mink

        self._mink = mink
        self.robot, self.reference = robot, reference
        model = robot.model
        self._full = model.qpos0.copy()
        self.configuration = mink.Configuration(model, q=self._full_q(q0))
        self.frame = mink.FrameTask(
            robot.site_name, "site", position_cost=1.0, orientation_cost=1.0, lm_damping=1.0
        )
        self.posture = mink.PostureTask(model, cost=1e-2)
        self.posture.set_target(self.configuration.q.copy())
        self.limits: list = [mink.ConfigurationLimit(model)]
        if velocity:
            pairs = zip(robot.joint_names, robot.v_max, strict=True)
            speeds = {name: float(v) for name, v in pairs if np.isfinite(v)}  # [rad/s]
            self.limits.append(mink.VelocityLimit(model, speeds))
        self.solve_ns = 0
        # The chain is the whole model (both shipped arms): mink's v is the command as is.
        self._whole = bool(np.array_equal(robot.dof_idx, np.arange(model.nv)))

    def _full_q(self, q: np.ndarray) -> np.ndarray:
        self._full[self.robot.qpos_idx] = q
        return self._full

    def reset(self) -> None:
        return None

    def update(
        self, q: np.ndarray, qvel: np.ndarray, k: int, t: float, period: float
    ) -> np.ndarray:
        # As mink's examples loop: the configuration integrates its own command
        # (integrate_inplace: q + v dt for hinges, the kinematic plant's integration, so
        # it stays equal to the measured q) instead of being reset from q each step.
        mink, conf = self._mink, self.configuration
        sample = self.reference.sample(k)
        target = mink.SE3.from_rotation_and_translation(mink.SO3(sample.quat), sample.position)
        self.frame.set_target(target)
        t0 = time.perf_counter_ns()
        v = mink.solve_ik(
            conf,
            [self.frame, self.posture],
            self.reference.dt,
            "daqp",
            damping=1e-3,
            limits=self.limits,
        )
        self.solve_ns = time.perf_counter_ns() - t0
        conf.integrate_inplace(v, self.reference.dt)
        return v if self._whole else v[self.robot.dof_idx]

    def problem(self):
        return None


class _OwnDriver(CaseRunner):
    """A case whose driver is not a qpik controller (:meth:`_driver`), on the same stepper
    and plant; its ``solve`` time is the driver's own ``solve_ns``."""

    def _driver(self, t) -> Any:
        raise NotImplementedError

    def _stepper(self, t) -> Stepper:
        plant = KinematicPlant(t.q0, self.reference.dt)
        self.driver = self._driver(t)
        return Stepper(self.robot, self.driver, plant, StepLog(self.N, self.robot.n))

    def step(self, k: int) -> None:
        self.stepper.step(k)
        self.solve[k] = self.driver.solve_ns


class _MinkBaseline(_OwnDriver):
    """The plain ``mink.solve_ik`` baseline."""

    def _driver(self, t) -> MinkBaselineDriver:
        return MinkBaselineDriver(
            self.robot, self.reference, t.q0, velocity=self.case.baseline_velocity
        )


class _Floor(_OwnDriver):
    """The floor of a step (:class:`~qpik.bench.floor.FloorDriver`)."""

    def _driver(self, t) -> Any:
        from qpik.bench.floor import FloorDriver

        return FloorDriver(self.robot, t.q0)


def make_runner(case: Case, tasks: dict[str, dict], steps: int) -> CaseRunner:
    cls = _MinkBaseline if case.baseline else _Floor if case.floor else CaseRunner
    return cls(case, tasks[case.robot], steps)
