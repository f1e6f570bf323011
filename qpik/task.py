"""A task: built from a validated :class:`~qpik.config.TaskConfig` (with
:mod:`qpik.build`'s functions), and run."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qpik.build import (
    build_collision,
    build_controller,
    build_plant,
    build_reference,
    build_robot,
    build_safety,
    build_start,
    joint_vector,
)
from qpik.config import (
    MAX_STEPS,
    TaskConfig,
    change_resolver,
    parse_task_config,
    read_task_dict,
    set_dotted,
)
from qpik.errors import ConfigError, StartError
from qpik.model.collision import DistanceRows
from qpik.model.robot import Robot
from qpik.paths import resolve_task
from qpik.record.results import Results
from qpik.record.steplog import StepLog
from qpik.reference import Reference
from qpik.run.adaptive import AdaptiveTracking, adaptive_steps
from qpik.run.controller_like import ControllerLike
from qpik.run.plant import PlantBase
from qpik.run.start import check_start, solve_frames, unreachable_waypoints
from qpik.run.stepper import Stepper, Tracking
from qpik.run.switching import ControllerManager
from qpik.stack.controller import StackController

__all__ = ["Run", "build_task", "load_task", "run_task"]


@dataclass
class Run:
    """Everything a run needs, built from a config."""

    config: TaskConfig
    robot: Robot
    reference: Reference
    controller: ControllerLike  # the stack of its tasks (a law's: a stack of one)
    q0: np.ndarray
    #: Waypoints out of reach (see qpik.run.start.unreachable_waypoints), reported in the
    #: summary.
    unreachable: list = field(default_factory=list)
    #: The collision block's geom pairs, measured each step for the record (None: none).
    collision: DistanceRows | None = None

    def meta(self) -> dict:
        """What the summary says about the run's set-up."""
        cfg = self.config
        meta: dict[str, Any] = {
            "task": cfg.name,
            "law": cfg.path_law().name,
            "resolver": cfg.resolver.name,
        }
        if isinstance(self.controller, StackController):
            meta["tasks"] = [t.name for t in self.controller.tasks]
        rc = cfg.resolver
        if rc.nullspace is not None:
            meta["nullspace"] = rc.nullspace.objective
        if rc.name == "qp":
            meta.update(solver=rc.solver, backend=rc.backend, priority=rc.priority)
        if cfg.simulation.type == "physics":
            meta["simulation"] = "physics"
        meta["unreachable_waypoints"] = self.unreachable
        return meta

    def stepper(self) -> tuple[Stepper, Reference, int]:
        """The run's stepper (driver, plant, log), the reference its errors are measured
        against, and its number of steps."""
        sim = self.config.simulation
        meta = self.meta()
        driver: Any = Tracking(self.controller, self.reference)
        reference, q_start = self.reference, self.q0
        if sim.script is not None:
            driver, reference, q_start = build_script(self, sim)
            meta["script"] = [c.name for c in sim.script.controllers]
        steps = len(reference)
        if self.config.reference.timing == "adaptive":
            steps = adaptive_steps(reference, self.config.reference.max_delay)
            if steps > MAX_STEPS:
                raise ConfigError(
                    f"reference.max_delay: {steps:,} control steps in all; at most {MAX_STEPS:,}"
                )
            driver = AdaptiveTracking(self.controller, reference, steps)
        plant = build_plant(self.config, self.robot, q_start, reference.dt, steps)
        self._start = q_start  # (a real arm's joint move goes there first)
        log = StepLog(steps, self.robot.n)
        self._meta = meta
        safety = build_safety(self.config, self.controller, reference.dt)
        return Stepper(self.robot, driver, plant, log, safety, self.collision), reference, steps

    def run(self) -> Results:
        """Run the task on its plant (kinematic or physics) and return the results."""
        stepper, reference, steps = self.stepper()
        driver = stepper.driver
        if (
            isinstance(stepper.plant, PlantBase) and stepper.plant.paced
        ):  # a real arm: connect, move to the start, then the task
            return self._run_on_robot(stepper, reference, steps)
        if isinstance(driver, AdaptiveTracking):
            return self._run_adaptive(stepper, driver, reference, steps)
        results = stepper.run(steps, reference, self._meta)
        if isinstance(driver, ControllerManager) and results.physics is not None:
            results.physics.controllers = driver.names
            results.physics.active = np.asarray(driver.active_log, dtype=np.int64)
            results.physics.events = driver.events
        return results

    def _run_on_robot(self, stepper, reference, steps) -> Results:
        """The task on a robot that paces the loop (:class:`~qpik.run.franka.FrankaPlant`):
        a joint move from where the arm is to the task's start, then the task's steps,
        one per robot state, then a braked stop. A fault on the robot is a one-line
        error, after the plant has let go of the arm."""
        import gc

        plant = stepper.plant
        gc.collect()  # no collection may fall on a step (45 ms over ~1e5 objects)
        gc.disable()
        try:
            plant.connect()
            plant.start()
            plant.move_to(self._start)
            if isinstance(stepper.driver, AdaptiveTracking):
                results = self._run_adaptive(stepper, stepper.driver, reference, steps)
            else:
                results = stepper.run(steps, reference, self._meta)
        finally:
            plant.close()
            gc.enable()
        results.meta["plant"] = {
            "interface": self.config.robot.interface,
            **plant.run_summary(),
        }
        return results

    def _run_adaptive(self, stepper, driver, reference, steps) -> Results:
        """Step until the path clock reaches the path's end (or the allowed delay runs
        out); the errors are measured against the tracked samples."""
        stepper.reset()
        done = steps
        for k in range(steps):
            stepper.step(k)
            if driver.at_end(k):
                done = k + 1
                break
        log = stepper.log
        log.truncate(done)
        driver.truncate(done)
        meta = {**self._meta, "timing": driver.summary()}
        return log.results(
            self.robot, driver.tracked(), stepper.plant.final_q(), meta, stepper.plant.record()
        )


def build_script(task: Run, sim):
    """The controllers, the run-long reference (the IK reference from when the first IK
    controller starts, its first and last samples before and after) and the start."""
    from qpik.run.switching import (
        ControllerManager,
        IKVelocityController,
        JointTrajectoryController,
        SwitchedController,
        SwitchRequest,
    )

    script, robot, ref = sim.script, task.robot, task.reference
    controllers: list[SwitchedController] = []
    for spec in script.controllers:
        if spec.type == "ik":
            controllers.append(IKVelocityController(spec.name, task.controller, ref, spec.bumpless))
            continue
        if spec.target == "start":
            target = task.q0
        elif spec.target == "hold":
            target = None
        else:
            target = joint_vector(
                spec.target, robot, f"simulation.script.controllers.{spec.name}.target"
            )
        controllers.append(
            JointTrajectoryController(spec.name, robot, target, spec.duration, spec.gain)
        )
    requests = [
        SwitchRequest(s.at, tuple(s.start), tuple(s.stop), s.strictness) for s in script.switches
    ]
    ik_names = {s.name for s in script.controllers if s.type == "ik"}
    starts = [s.at for s in script.switches if ik_names & set(s.start)]
    k_ik = round((min(starts) if starts else script.duration) / ref.dt)
    steps = round(script.duration / ref.dt) + 1
    if steps > MAX_STEPS:
        raise ConfigError(
            f"simulation.script.duration: {steps:,} control steps at dt = {ref.dt:g} s; at "
            f"most {MAX_STEPS:,}"
        )
    idx = np.clip(np.arange(steps) - k_ik, 0, len(ref) - 1)
    twist = ref.twist[idx].copy()
    twist[(np.arange(steps) < k_ik) | (np.arange(steps) - k_ik >= len(ref))] = 0.0
    run_ref = Reference(ref.dt, ref.position[idx], ref.quat[idx], twist[:, :3], twist[:, 3:])
    if sim.initial_q is not None:
        q_initial = check_start(
            robot,
            joint_vector(sim.initial_q, robot, "simulation.initial_q"),
            "simulation.initial_q",
        )
    else:
        q_initial = robot.q_home()
    return ControllerManager(controllers, requests), run_ref, q_initial


def build_task(cfg: TaskConfig, base_dir: Path | None = None) -> Run:
    """Robot, reference, controller and start configuration of a task."""
    if cfg.robot.interface == "remote":
        raise ConfigError(
            "robot.interface: 'remote' drives a robot over the network: run it with qpik serve"
        )
    robot = build_robot(cfg, base_dir)
    reference = build_reference(cfg, robot)
    controller = build_controller(cfg, robot, reference.dt)
    law = controller.law
    q0 = build_start(cfg, robot, reference, law.rows)
    goals: list[Any] = (
        controller.start_goals(reference, q0) if isinstance(controller, StackController) else []
    )
    if goals and cfg.start.q is None:  # every frame task's first pose at once
        try:
            q0 = solve_frames(robot, goals, q0)
        except StartError:  # the path task's level alone, where the lower levels conflict
            assert isinstance(controller, StackController)
            top = controller.start_goals(reference, q0, top=True)
            if len(top) == len(goals):
                raise
            q0 = solve_frames(robot, top, q0) if top else q0
    build_safety(cfg, controller, reference.dt)  # refused here, not at the run (each run
    # builds its own filter: it keeps state)
    task = Run(cfg, robot, reference, controller, q0, collision=build_collision(cfg, robot))
    path = reference.path
    if path is not None and len(path.positions) <= MAX_CHECKED_WAYPOINTS:
        times = np.concatenate([[0.0], np.cumsum(path.durations)])[: len(path.positions)]
        task.unreachable = unreachable_waypoints(
            robot, path.positions, path.quats, times, q0, law.rows
        )
    return task


#: Paths with more waypoints than this are not checked for reachability (it costs an IK
#: solve per waypoint at set-up).
MAX_CHECKED_WAYPOINTS = 500


def load_task(source: str | Path | dict, overrides: dict[str, Any] | None = None) -> Run:
    """Build a task from a YAML path, a shipped task's name (``"ur10_seed"``) or a dict,
    with dotted-key overrides.

    ``overrides`` maps dotted field paths to values, e.g. ``{"law.name": "euler",
    "resolver.damping": 0.1}``; they are applied before validation, so errors still name
    the field.
    """
    if isinstance(source, dict):
        data, base_dir, label = _deepcopy(source), None, "task"
    else:
        path = resolve_task(source)  # a file, or a shipped task's name
        data, base_dir, label = read_task_dict(path), path.parent, str(path)
    given = overrides or {}
    if not isinstance(given, dict):
        raise ConfigError(
            f"overrides: a mapping of dotted fields to values, e.g. {{'law.gain': 5.0}}, got "
            f"{type(given).__name__}"
        )
    if "resolver.name" in given:  # first: the fields the new resolver keeps, then the rest
        change_resolver(data, given["resolver.name"])
    for key, value in given.items():
        set_dotted(data, key, value, label)
    cfg = parse_task_config(data, source=label)
    return build_task(cfg, base_dir)


def run_task(source: str | Path | dict, overrides: dict[str, Any] | None = None) -> Results:
    """Load, build and run a task; returns its :class:`~qpik.record.results.Results`."""
    return load_task(source, overrides).run()


def _deepcopy(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: _deepcopy(v) for k, v in d.items()}
    if isinstance(d, list):
        return [_deepcopy(v) for v in d]
    return d


def __getattr__(name: str) -> Any:
    """``Task``: the old name of :class:`Run` (a run, where ``qpik.stack.Task`` is one
    objective of a stack), kept one release with a warning."""
    if name == "Task":
        import warnings

        warnings.warn(
            "qpik.task.Task is now qpik.Run (qpik.stack.Task is a stack's objective); "
            "the old name goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return Run
    raise AttributeError(f"module 'qpik.task' has no attribute {name!r}")
