"""From a validated :class:`~qpik.config.TaskConfig` to runnable objects, and running it."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qpik.config import (
    MAX_STEPS,
    TaskConfig,
    change_resolver,
    parse_task_config,
    read_task_dict,
    set_dotted,
)
from qpik.errors import ConfigError
from qpik.laws import LAWS, Gains
from qpik.model.collision import DistanceRows, Obstacle, PairSet
from qpik.model.objectives import OBJECTIVES
from qpik.model.robot import BUILTIN_ROBOTS, Robot, builtin_robot_path
from qpik.model.rotations import eul2quat
from qpik.paths import resolve_task
from qpik.record.results import Results
from qpik.record.steplog import StepLog
from qpik.reference import Reference, seed_reference, waypoint_reference
from qpik.resolvers import RESOLVERS, QPLimits, Resolver
from qpik.run.adaptive import AdaptiveTracking, adaptive_steps
from qpik.run.controller import Controller
from qpik.run.kinematic import KinematicPlant
from qpik.run.safety import SafetyFilter, SafetyParams
from qpik.run.start import check_start, solve_pose, unreachable_waypoints
from qpik.run.stepper import Stepper, Tracking
from qpik.run.switching import ControllerManager

__all__ = ["Task", "build_task", "load_task", "run_task"]


@dataclass
class Task:
    """Everything a run needs, built from a config."""

    config: TaskConfig
    robot: Robot
    reference: Reference
    controller: Controller
    q0: np.ndarray
    #: Waypoints out of reach (see qpik.run.start.unreachable_waypoints), reported in the
    #: summary.
    unreachable: list = field(default_factory=list)
    #: The collision block's geom pairs, measured each step for the record (None: none).
    collision: DistanceRows | None = None

    def meta(self) -> dict:
        """What the summary says about the run's set-up."""
        cfg = self.config
        meta = {"task": cfg.name, "law": cfg.path_law().name, "resolver": cfg.resolver.name}
        if cfg.tasks is not None:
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
        if sim.type == "physics":
            from qpik.run.physics import PhysicsPlant

            plant: Any = PhysicsPlant(self.robot, sim, q_start, reference.dt, steps)
        else:
            plant = KinematicPlant(q_start, reference.dt)
        log = StepLog(steps, self.robot.n)
        self._meta = meta
        safety = build_safety(self.config, self.controller, reference.dt)
        return Stepper(self.robot, driver, plant, log, safety, self.collision), reference, steps

    def run(self) -> Results:
        """Run the task on its plant (kinematic or physics) and return the results."""
        stepper, reference, steps = self.stepper()
        driver = stepper.driver
        if isinstance(driver, AdaptiveTracking):
            return self._run_adaptive(stepper, driver, reference, steps)
        results = stepper.run(steps, reference, self._meta)
        if isinstance(driver, ControllerManager) and results.physics is not None:
            results.physics.controllers = driver.names
            results.physics.active = np.asarray(driver.active_log, dtype=np.int64)
            results.physics.events = driver.events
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


def check_rows(robot: Robot, rows: int, mask: list[int] | None) -> None:
    """Refuse a tool task with more rows than the arm has joints (it could track none of
    them exactly): a short arm needs ``law.mask``.

    Raises:
        ConfigError: Naming ``law.mask`` and how many rows the arm can take.
    """
    if rows <= robot.n:
        return
    given = "its mask keeps" if mask is not None else "the law has"
    raise ConfigError(
        f"law.mask: {robot.name} has {robot.n} joints and {given} {rows} task rows; keep at "
        f"most {robot.n}, e.g. law.mask: [1, 1, 1, 0, 0, 0] for the position"
    )


def build_safety(cfg: TaskConfig, controller: Controller, dt: float) -> SafetyFilter | None:
    """The task's safety filter (None when every feature is off). Its collision check
    runs where the resolver does not already keep the pairs apart (a closed form, or a QP
    with ``collision.constraint: false``)."""
    params = SafetyParams(**cfg.safety.model_dump())
    rows = None
    constrained = getattr(controller.resolver, "collision", None) is not None
    if params.collision and cfg.collision is not None and not constrained:
        rows = build_collision(cfg, controller.robot)
    if params.collision and rows is None:  # nothing for it to do
        params = dataclasses.replace(params, collision=False)
    if not params.enabled:
        return None
    return SafetyFilter(controller.robot, params, dt, controller.law.rows, rows)


def build_obstacles(cfg: TaskConfig) -> list[Obstacle]:
    """The task's obstacles (collision.obstacles), orientations as ``[w, x, y, z]``."""
    if cfg.collision is None:
        return []
    out = []
    for o in cfg.collision.obstacles:
        quat = orientation(o)
        quat = (1.0, 0.0, 0.0, 0.0) if quat is None else tuple(float(c) for c in quat)
        out.append(Obstacle(o.name, o.type, tuple(o.size), tuple(o.position), quat))
    return out


def build_collision(cfg: TaskConfig, robot: Robot) -> DistanceRows | None:
    """The task's geom pairs and their damper rows (None without a collision block)."""
    cc = cfg.collision
    if cc is None:
        return None
    pairs = PairSet(
        robot.model, robot.joint_ids, [o.name for o in cc.obstacles], [tuple(p) for p in cc.pairs]
    )
    return DistanceRows(robot, pairs, cc.minimum_distance, cc.detection_distance, cc.gain)


def orientation(o: Any) -> np.ndarray | None:
    """A config's orientation (``quat``, normalised, or ``euler_zyx``) as ``[w, x, y, z]``,
    or None where it gives none."""
    if o.quat is not None:
        q = np.asarray(o.quat, dtype=float)
        return q / np.linalg.norm(q)
    if o.euler_zyx is not None:
        return eul2quat(np.asarray(o.euler_zyx, dtype=float))
    return None


def build_robot(cfg: TaskConfig, base_dir: Path | None = None) -> Robot:
    """The task's robot, with its base placed, its tool frame and velocity limits."""
    rc = cfg.robot
    base_q = orientation(rc.base)
    base_p = np.asarray(rc.base.position, dtype=float)
    frame = None if rc.frame is None else (rc.frame.body, tuple(rc.frame.offset))
    extra = {
        "frame": frame, "velocity_limits": rc.velocity_limits, "obstacles": build_obstacles(cfg),
    }  # fmt: skip
    if rc.model in BUILTIN_ROBOTS:
        spec = BUILTIN_ROBOTS[rc.model]
        return Robot(
            builtin_robot_path(rc.model), rc.site or spec.site, base_p, base_q, name=spec.name,
            **extra,
        )  # fmt: skip
    path = Path(rc.model)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    if not path.is_file():
        raise ConfigError(
            f"robot.model: unknown robot {rc.model!r}: not one of {', '.join(BUILTIN_ROBOTS)} "
            "and no such MJCF or URDF file"
        )
    if rc.site is None and rc.frame is None:
        raise ConfigError(
            "robot.site: required for a robot model file (the end-effector site), or give "
            "robot.frame: {body: NAME, offset: [x, y, z]}"
        )
    packages = None
    if rc.packages is not None:
        packages = {}
        for name, folder in rc.packages.items():
            where = Path(folder).expanduser()
            if not where.is_absolute() and base_dir is not None:
                where = base_dir / where
            if not where.is_dir():
                raise ConfigError(f"robot.packages.{name}: no folder {where}")
            packages[name] = where
    return Robot(path, rc.site or "", base_p, base_q, packages=packages, **extra)


def build_reference(cfg: TaskConfig, robot: Robot | None = None) -> Reference:
    """The task's sampled reference. Waypoints without an orientation keep the one
    before; where the first has none (a law masked to positions), they take the tool's
    orientation at the start guess of ``robot`` (without one: the identity; the masked law
    reads no orientation)."""
    rc = cfg.reference
    if rc.type == "seed":
        return seed_reference(rc.zoffset, rc.tfinal, rc.samples_per_segment, rc.substeps)
    positions = np.array([w.position for w in rc.waypoints], dtype=float)
    quats = []
    last = None
    if orientation(rc.waypoints[0]) is None:
        last = np.array([1.0, 0.0, 0.0, 0.0])
        if robot is not None:
            guess = cfg.start.ik_guess if cfg.start.ik_guess is not None else cfg.start.q
            q = robot.q_home() if guess is None else _joint_vector(guess, robot, "start")
            last = robot.fk(q)[1]
    for w in rc.waypoints:
        q = orientation(w)
        last = q if q is not None else last
        quats.append(last)
    m = len(rc.waypoints)
    segments = 1 if m == 1 else m - 1 + int(rc.closed)
    durations = rc.durations if rc.durations is not None else [rc.duration / segments] * segments
    return waypoint_reference(
        positions,
        np.array(quats),
        np.array(durations),
        rc.dt,
        rc.profile,
        rc.closed,
        rc.accel_fraction,
    )


def build_resolver(cfg: TaskConfig, robot: Robot, dt: float, m: int = 6) -> Resolver:
    """The task's resolver: ``RESOLVERS[name](robot, dt, m, **options)`` with the
    ``resolver:`` fields the resolver names in its ``options`` (the others are left
    unused, so that ``--resolver`` can switch a QP task to a closed form)."""
    rc = cfg.resolver
    cls = RESOLVERS[rc.name]
    values: dict[str, Any] = {}
    for key in cls.options:
        if key == "objective":
            ns = rc.nullspace
            values[key] = None if ns is None else OBJECTIVES[ns.objective](robot, ns.gain)
        elif key == "damping":
            values[key] = rc.lambda_()
        elif key == "collision":
            cc = cfg.collision
            values[key] = build_collision(cfg, robot) if cc is not None and cc.constraint else None
        elif key == "limits":
            lim = rc.limits
            accel = lim.acceleration
            if isinstance(accel, list):
                accel = tuple(_joint_vector(accel, robot, "resolver.limits.acceleration"))
            values[key] = QPLimits(
                lim.position, lim.velocity, accel, lim.margin, lim.velocity_scale
            )
        else:
            values[key] = getattr(rc, key)
    return cls(robot, dt, m=m, **values)


def build_script(task: Task, sim):
    """The controllers, the run-long reference (the IK reference from when the first IK
    controller starts, its first and last samples before and after) and the start."""
    from qpik.run.switching import (
        ControllerManager,
        IKVelocityController,
        JointTrajectoryController,
        SwitchRequest,
    )

    script, robot, ref = sim.script, task.robot, task.reference
    controllers = []
    for spec in script.controllers:
        if spec.type == "ik":
            controllers.append(IKVelocityController(spec.name, task.controller, ref, spec.bumpless))
            continue
        if spec.target == "start":
            target = task.q0
        elif spec.target == "hold":
            target = None
        else:
            target = _joint_vector(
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
            _joint_vector(sim.initial_q, robot, "simulation.initial_q"),
            "simulation.initial_q",
        )
    else:
        q_initial = robot.q_home()
    return ControllerManager(controllers, requests), run_ref, q_initial


def _joint_vector(values: list[float], robot: Robot, field: str) -> np.ndarray:
    if len(values) != robot.n:
        raise ConfigError(
            f"{field}: needs {robot.n} values, one per joint of {robot.name}, got {len(values)}"
        )
    return np.asarray(values, dtype=float)


def build_start(
    cfg: TaskConfig, robot: Robot, reference: Reference, rows: np.ndarray | None = None
) -> np.ndarray:
    """The start joint vector: given, or IK of the first reference pose from a guess,
    inside the joint limits, in the law's task ``rows`` (None: all six)."""
    sc = cfg.start
    if sc.q is not None:
        return check_start(robot, _joint_vector(sc.q, robot, "start.q"))
    guess = (
        robot.q_home()
        if sc.ik_guess is None
        else _joint_vector(sc.ik_guess, robot, "start.ik_guess")
    )
    return solve_pose(robot, reference.position[0], reference.quat[0], guess, rows=rows)


def build_task(cfg: TaskConfig, base_dir: Path | None = None) -> Task:
    """Robot, reference, controller and start configuration of a task."""
    if cfg.robot.interface == "remote":
        raise ConfigError(
            "robot.interface: 'remote' drives a robot over the network: run it with qpik serve"
        )
    robot = build_robot(cfg, base_dir)
    reference = build_reference(cfg, robot)
    lc = cfg.path_law()
    g = lc.gains()
    law = LAWS[lc.name](robot, Gains.of(g.position, g.orientation), mask=lc.mask)
    check_rows(robot, law.m, lc.mask)
    controller: Any
    if cfg.tasks is not None:  # several tasks at once (qpik.stack)
        from qpik.stack.build import build_stack

        controller = build_stack(cfg, robot, reference.dt, law, build_collision(cfg, robot))
    else:
        controller = Controller(robot, law, build_resolver(cfg, robot, reference.dt, law.m))
    q0 = build_start(cfg, robot, reference, law.rows)
    build_safety(cfg, controller, reference.dt)  # refused here, not at the run (each run
    # builds its own filter: it keeps state)
    task = Task(cfg, robot, reference, controller, q0, collision=build_collision(cfg, robot))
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


def load_task(source: str | Path | dict, overrides: dict[str, Any] | None = None) -> Task:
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
