"""A whole task file (:class:`TaskConfig`), and reading one: the YAML loader, dotted
overrides, one-line errors."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Any

import yaml
from pydantic import Field, ValidationError, field_validator, model_validator

from qpik._schema import (
    format_errors,
)
from qpik.config.collision import CollisionConfig
from qpik.config.common import MAX_TASK_BYTES, _Strict
from qpik.config.control import LawConfig, ResolverConfig
from qpik.config.reference import (
    SeedReferenceConfig,
    WaypointsReferenceConfig,
)
from qpik.config.robot import RobotConfig, StartConfig
from qpik.config.simulation import (
    SafetyConfig,
    SimulationConfig,
)
from qpik.config.stack import (
    StackConstraintConfig,
    StackTaskConfig,
)
from qpik.errors import ConfigError


class TaskConfig(_Strict):
    """A whole task: what runs when you call ``qpik run TASK.yaml``."""

    name: str = "task"
    """The run's name: its output folder runs/NAME (letters, digits, _ . -; no leading dot)."""
    description: Annotated[str, Field(max_length=2000)] = ""
    """One line on what the task shows."""
    robot: RobotConfig = RobotConfig()
    """The arm."""
    reference: Annotated[
        SeedReferenceConfig | WaypointsReferenceConfig, Field(discriminator="type")
    ]
    """The path to follow: the seed's or waypoints."""
    law: LawConfig = LawConfig()
    """The IK law and its gain."""
    resolver: ResolverConfig = ResolverConfig()
    """How the law's task becomes joint velocities."""
    start: StartConfig = StartConfig()
    """Where the arm starts."""
    simulation: SimulationConfig = SimulationConfig()
    """The plant: kinematic or physics."""
    safety: SafetyConfig = SafetyConfig()
    """Runtime safety after the resolver (singularities, velocity and joint limits, collisions)."""
    collision: CollisionConfig | None = None
    """Obstacles and geom pairs kept apart (QP constraint; closed form: safety.collision)."""
    tasks: Annotated[list[StackTaskConfig], Field(min_length=1, max_length=100)] | None = None
    """Several tasks at once, with priorities and weights (the tool on the path is one)."""
    constraints: Annotated[list[StackConstraintConfig], Field(max_length=100)] | None = None
    """The stack's hard constraints (default: joint_limits from resolver.limits, and collision)."""
    compiled: bool = True
    """With tasks:, the frame and posture tasks' rows in one compiled call; false: each task's own Python rows (the same numbers to 1e-12, slower)."""

    @model_validator(mode="after")
    def _stack(self) -> TaskConfig:
        if self.tasks is None:
            if self.constraints is not None:
                raise ValueError("constraints: go with a tasks: list")
            if "compiled" in self.model_fields_set:
                raise ValueError("compiled: chooses how a tasks: list computes its rows")
            return self
        names = [t.name for t in self.tasks]
        for i, name in enumerate(names):
            if name in names[:i]:
                raise ValueError(f"tasks: two tasks named {name!r}")
        on_path = [t for t in self.tasks if t.type == "frame" and t.target == "path"]
        if len(on_path) > 1:
            raise ValueError(
                f"tasks: one frame task follows the path, got {len(on_path)} "
                f"({', '.join(t.name for t in on_path)})"
            )
        if on_path and on_path[0].frame is not None:
            raise ValueError(
                f"tasks.{on_path[0].name}.frame: the task on the path is the tool's (leave "
                "frame out, or give the task a fixed target)"
            )
        rc = self.resolver
        if rc.nullspace is not None:
            raise ValueError(
                "resolver.nullspace: with tasks:, give the objective as a task "
                "{type: objective, objective: NAME, priority: 1}"
            )
        if rc.priority != "strict":
            raise ValueError(
                "resolver.priority: with tasks:, priorities and weights are the tasks' own"
            )
        if rc.name == "inverse" and rc.damping:
            raise ValueError("resolver.damping: 'inverse' is undamped (J^-1); use dls")
        if rc.name != "qp" and self.constraints:
            raise ValueError(
                f"constraints: a closed-form resolver ({rc.name}) keeps no constraint; use "
                "resolver.name: qp"
            )
        if "limits" in rc.model_fields_set and any(
            c.type == "joint_limits" for c in self.constraints or ()
        ):
            raise ValueError(
                "resolver.limits: the stack's limits are its constraints' joint_limits (give "
                "them there, once)"
            )
        wants_rows = any(c.type == "collision" for c in self.constraints or ())
        if wants_rows and self.collision is None:
            raise ValueError("constraints: collision needs a collision: block")
        return self

    @model_validator(mode="after")
    def _adaptive_needs_scaling(self) -> TaskConfig:
        if self.reference is not None and self.reference.timing == "adaptive":
            if self.resolver.scaling != "direction":
                raise ValueError(
                    "reference.timing 'adaptive' needs resolver.scaling 'direction' (the QP's "
                    "alpha is what advances the clock)"
                )
            if self.simulation.script is not None:
                raise ValueError("reference.timing 'adaptive' does not run a switching script")
            if self.simulation.type != "kinematic":
                raise ValueError(
                    "reference.timing 'adaptive' runs on simulation.type 'kinematic' only"
                )
        return self

    @model_validator(mode="after")
    def _first_orientation(self) -> TaskConfig:
        ref = self.reference
        if (
            ref is None
            or ref.type != "waypoints"
            or ref.waypoints[0].euler_zyx
            or ref.waypoints[0].quat
        ):
            return self
        mask = self.path_law().mask
        if mask is None or any(mask[3:]):
            raise ValueError(
                "reference: the first waypoint needs an orientation (euler_zyx or quat), "
                "unless law.mask leaves out every orientation row"
            )
        return self

    @model_validator(mode="after")
    def _one_plant(self) -> TaskConfig:
        if self.robot.interface != "embedded" and "type" in self.simulation.model_fields_set:
            raise ValueError(
                f"simulation.type: robot.interface {self.robot.interface} drives a real arm; "
                "a simulation is for robot.interface embedded"
            )
        return self

    @model_validator(mode="after")
    def _collision_needs_block(self) -> TaskConfig:
        if self.safety.collision and self.collision is None:
            raise ValueError(
                "safety.collision needs a collision: block (the obstacles and the geom pairs)"
            )
        return self

    def path_law(self) -> LawConfig:
        """The law of the tool on the path: the path task's own, else ``law:``."""
        for t in self.tasks or ():
            if t.type == "frame" and t.target == "path" and t.law is not None:
                return t.law
        return self.law

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}", v):
            raise ValueError(
                "must be 1 to 100 letters, digits, '_', '.' or '-', not starting with '.' "
                "(it names the output folder)"
            )
        return v


def set_dotted(data: dict, key: str, value: Any, label: str = "task") -> None:
    """``data[a][b][c] = value`` for the dotted field ``a.b.c`` of a raw task dict (the one
    implementation of the overrides of ``load_task``, ``qpik run``'s flags and service
    files). A missing or null node on the way becomes a mapping. In a list of named
    mappings (``tasks:``), the next part names the item: ``tasks.elbow.weight``.

    Raises:
        ConfigError: A node on the way is a value, not a mapping (naming both), or a list
            has no item of that name (naming those it has).
    """
    node: dict = data
    parts = key.split(".")
    i = 0
    while i < len(parts) - 1:
        part = parts[i]
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        elif isinstance(nxt, list) and i + 2 < len(parts):  # a named item's field
            i += 1
            names = [x.get("name") for x in nxt if isinstance(x, dict)]
            if parts[i] not in names:
                raise ConfigError(
                    f"{key}: {part} has no item named {parts[i]!r} in {label} (it has: "
                    f"{', '.join(str(n) for n in names) or 'none'})"
                )
            nxt = nxt[names.index(parts[i])]
        elif not isinstance(nxt, dict):
            raise ConfigError(f"{key}: {part} is not a mapping in {label}")
        node = nxt
        i += 1
    node[parts[-1]] = value


def change_resolver(data: dict, name: Any) -> None:
    """Set ``data["resolver"]["name"]`` (a raw task dict) to ``name``, dropping the fields
    that the new resolver does not take (a task file's QP options do not follow a switch
    to pinv; the ones it takes, such as damping for dls, stay)."""
    node = data.get("resolver")
    if not isinstance(node, dict):
        node = data["resolver"] = {}
    keep = ResolverConfig.FIELDS.get(name, frozenset()) if isinstance(name, str) else frozenset()
    for field in [f for f in node if f != "name" and f not in keep]:
        del node[field]
    node["name"] = name


#: A reference block, or none (a service file's).
OptionalReference = (
    Annotated[SeedReferenceConfig | WaypointsReferenceConfig, Field(discriminator="type")] | None
)


class ServiceTaskConfig(TaskConfig):
    """A service file's task: the same fields, but its reference path is optional (the
    service follows the paths its requests bring; one given is its start pose's)."""

    # Optional here, required in a run: narrower in the base, as pydantic allows.
    reference: OptionalReference = None  # type: ignore[assignment]
    """The path whose first pose is the start (none: start.q or the model's home)."""


def parse_task_config(
    data: Any, source: str = "task", model: type[TaskConfig] | None = None
) -> TaskConfig:
    """Validate a task dict (as ``model``: :class:`TaskConfig`, or a service file's
    :class:`ServiceTaskConfig`).

    Raises:
        ConfigError: One line naming each offending field.
    """
    if not isinstance(data, dict):
        raise ConfigError(
            f"{source}: a task must be a mapping of fields, got {type(data).__name__}"
        )
    from qpik._json import MAX_DEPTH, deepest_path

    deep = deepest_path(data)
    if deep is not None:
        raise ConfigError(f"{source}: {deep}: nested more than {MAX_DEPTH} levels deep")
    try:
        return (model or TaskConfig).model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"{source}: {format_errors(exc)}") from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a key given twice in one mapping."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep)


def read_task_dict(path: str | Path) -> dict:
    """Read a task YAML file into a dict (not yet validated).

    Raises:
        ConfigError: A missing, oversized, non-text or invalid file (duplicate keys and
            nesting too deep for a task included), or one that is not a mapping.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"task file not found: {path}")
    size = path.stat().st_size
    if size > MAX_TASK_BYTES:
        raise ConfigError(f"{path}: {size:,} bytes; a task file has at most {MAX_TASK_BYTES:,}")
    try:
        data = yaml.load(path.read_text(), Loader=_UniqueKeyLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise ConfigError(f"{path}: invalid YAML{where}: {problem}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file") from None
    except RecursionError:
        from qpik._json import MAX_DEPTH

        raise ConfigError(
            f"{path}: nested more than {MAX_DEPTH} levels deep at line "
            f"{_deep_line(path.read_text(), MAX_DEPTH)}"
        ) from None
    if data is None:
        raise ConfigError(f"{path}: the file is empty")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a task must be a mapping of fields, got {type(data).__name__}")
    return data


def _deep_line(text: str, limit: int) -> int:
    """The line where YAML ``text``'s flow brackets first open more than ``limit`` deep."""
    depth, line = 0, 1
    for c in text:
        if c == "\n":
            line += 1
        elif c in "[{":
            depth += 1
            if depth > limit:
                return line
        elif c in "]}":
            depth -= 1
    return line


def load_task_config(path: str | Path) -> TaskConfig:
    """Read and validate a task YAML file."""
    return parse_task_config(read_task_dict(path), source=str(path))
