"""A service file: the task schema (robot, law, resolver, limits, simulation, safety,
start; the reference optional) plus a ``service:`` block (:class:`ServiceConfig`)."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from qpik.build import build_controller, build_reference, build_robot, build_start
from qpik.config import ServiceTaskConfig, parse_task_config, read_task_dict, set_dotted
from qpik.errors import ConfigError
from qpik.model.robot import Robot
from qpik.paths import data_dir, shipped_file
from qpik.service.wire.api import ServiceConfig

__all__ = [
    "DEFAULT_SERVICE",
    "ServiceSpec",
    "load_service",
    "resolve_service",
]

#: The service ``qpik serve`` runs without an argument (services/ur10.yaml).
DEFAULT_SERVICE = "ur10"


@dataclass
class ServiceSpec:
    """A validated service file."""

    service: ServiceConfig
    task: ServiceTaskConfig
    #: The task fields as given (configure requests edit a copy and validate it again).
    data: dict
    base_dir: Path | None
    dt: float  # [s] control period
    has_reference: bool

    def robot(self) -> Robot:
        return build_robot(self.task, self.base_dir)

    def deceleration(self, robot: Robot) -> np.ndarray:
        """[rad/s^2] per joint: service.deceleration, else the QP's acceleration limits,
        else 5.

        Raises:
            ConfigError: A list that is not one value per joint.
        """
        d = self.service.deceleration
        if d is None:
            accel = self.task.resolver.limits.acceleration
            d = accel if self.task.resolver.name == "qp" and accel is not None else 5.0
        if isinstance(d, list):
            if len(d) != robot.n:
                raise ConfigError(f"service.deceleration: needs {robot.n} values, got {len(d)}")
            return np.asarray(d, dtype=float)
        return np.full(robot.n, float(d))

    def check(self, robot: Robot) -> None:
        """Build once what the loop process builds from the file (controller, safety
        filter, collision pairs, deceleration), so a file that cannot run is refused
        before any session, process or shared memory exists.

        Raises:
            ConfigError: What cannot be built, naming the field.
        """
        from qpik.build import build_collision, build_safety

        if self.task.simulation.script is not None:
            raise ConfigError(
                "simulation.script: a service switches on request (switch), not by script"
            )
        controller = build_controller(self.task, robot, self.dt)
        #: A stack's tasks, in order: (name, the names of its two error norms); empty for
        #: one task. The ring and the state stream carry their errors.
        self.task_errors: list[tuple[str, tuple[str, str]]] = [
            (t.name, t.error_names) for t in getattr(controller, "tasks", ())
        ]
        #: A stack's task on the path (the tool's), and the other frame tasks a request may
        #: name, by name: their frames on ``robot`` (the request threads' checker).
        path = getattr(controller, "path_task", None)
        self.path_task: str | None = None if path is None else path.name
        self.frame_tasks: dict[str, Any] = {
            t.name: t.frame
            for t in getattr(controller, "tasks", ())
            if getattr(t, "type", "") == "frame" and t is not path and t.track is None
        }
        build_safety(self.task, controller, self.dt)
        build_collision(self.task, robot)
        self.deceleration(robot)

    def start(self, robot: Robot) -> np.ndarray:
        """Where the arm starts: start.q, the IK of the reference's first pose, or the
        model's qpos0."""
        from qpik.run.start import check_start

        sc = self.task.start
        if self.has_reference:
            mask = self.task.law.mask
            rows = None if mask is None else np.flatnonzero(mask)
            return build_start(self.task, robot, build_reference(self.task, robot), rows)
        if sc.ik_guess is not None:
            raise ConfigError("start.ik_guess: needs a reference (its first pose); give start.q")
        if sc.q is not None:
            if len(sc.q) != robot.n:
                raise ConfigError(f"start.q: needs {robot.n} values, got {len(sc.q)}")
            return check_start(robot, np.asarray(sc.q, dtype=float))
        return check_start(robot, robot.q_home(), "the model's qpos0")


def resolve_service(source: str | Path | None) -> Path:
    """A service file, or a shipped one by name (``ur10``); None: the default.

    Raises:
        ConfigError: Neither a file nor a shipped service.
    """
    path = shipped_file("services", source, DEFAULT_SERVICE)
    if path is None and source is not None:  # a task file (or a shipped task) serves too
        path = shipped_file("tasks", source, "")
    if path is None:
        names = sorted(p.stem for p in data_dir("services").glob("*.yaml"))
        raise ConfigError(
            f"service file not found: {source} (shipped services: {', '.join(names)}; or a task)"
        )
    return path


def load_service(source: str | Path | dict | None, overrides: dict[str, Any] | None = None):
    """Validate a service file (a path, a shipped service or task name, or a dict) with
    dotted-key overrides (``{"service.name": "left"}``).

    Raises:
        ConfigError: One line naming each offending field.
    """
    if isinstance(source, dict):
        data, base_dir, label = copy.deepcopy(source), None, "service"
    else:
        path = resolve_service(source)
        data, base_dir, label = read_task_dict(path), path.parent, str(path)
    for dotted, value in (overrides or {}).items():
        set_dotted(data, dotted, value, label)
    raw_service = data.pop("service", None) or {}
    if not isinstance(raw_service, dict):
        raise ConfigError(f"{label}: service: must be a mapping")
    from pydantic import ValidationError

    from qpik._schema import format_errors

    try:
        service = ServiceConfig.model_validate(raw_service)
    except ValidationError as exc:
        raise ConfigError(f"{label}: {format_errors(exc, 'service')}") from None
    if service.zenoh_config is not None:  # relative to the file that names it
        zc = Path(service.zenoh_config).expanduser()
        if not zc.is_absolute() and base_dir is not None:
            zc = base_dir / zc
        if not zc.is_file():
            raise ConfigError(f"{label}: service.zenoh_config: no file {zc}")
        service.zenoh_config = str(zc)
    task = parse_task_config(data, label, ServiceTaskConfig)
    assert isinstance(task, ServiceTaskConfig)
    has_reference = task.reference is not None
    for tc in task.tasks or ():  # a track would need the run's clock: refused, not ignored
        if getattr(getattr(tc, "target", None), "type", None) == "waypoints":
            raise ConfigError(
                f"{label}: tasks.{tc.name}.target: a service's tasks follow its requests or "
                "hold their targets; a path of a task's own runs with qpik run"
            )
    if service.rate is not None:
        dt = 1.0 / service.rate
    elif has_reference:
        dt = build_reference(task).dt
    else:
        dt = 0.001
    if service.telemetry_hz is None:
        service.telemetry_hz = min(100.0, 1.0 / dt)
    elif service.telemetry_hz > 1.0 / dt + 1e-9:
        raise ConfigError(
            f"service.telemetry_hz: {service.telemetry_hz:g} Hz is above the control rate "
            f"{1 / dt:g} Hz"
        )
    return ServiceSpec(service, task, data, base_dir, dt, has_reference)
