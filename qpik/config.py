"""Task configs: the YAML schema, validated at the edge with pydantic.

A task names a robot, a reference, a law, a resolver and a start. Everything is checked
when the config is read: unknown keys, wrong types, NaN or inf, non-positive durations
and gains all fail with one line that names the field.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import Field, ValidationError, field_validator, model_validator

from qpik._schema import PositiveFloat, StrictModel, Vec3, Vec4, format_errors
from qpik.errors import ConfigError
from qpik.laws import LAWS
from qpik.model.objectives import OBJECTIVES
from qpik.reference import PROFILES
from qpik.resolvers import RESOLVERS
from qpik.resolvers.qp.backends import BACKEND_CHOICES
from qpik.resolvers.qp.resolver import FAILURE_POLICIES, PRIORITIES
from qpik.run.physics import PhysicsParams

# The choices below come from the registries, so a new law, resolver, objective, profile
# or backend is a valid config value as soon as it is registered.
LAW_NAMES = tuple(LAWS)
RESOLVER_NAMES = tuple(RESOLVERS)
OBJECTIVE_NAMES = tuple(OBJECTIVES)
PROFILE_NAMES = tuple(PROFILES)

__all__ = [
    "GainConfig",
    "LawConfig",
    "LimitsConfig",
    "NullspaceConfig",
    "ResolverConfig",
    "RobotConfig",
    "SeedReferenceConfig",
    "SimulationConfig",
    "StartConfig",
    "TaskConfig",
    "WaypointConfig",
    "WaypointsReferenceConfig",
    "load_task_config",
    "parse_task_config",
]

PositiveVec3 = Annotated[list[PositiveFloat], Field(min_length=3, max_length=3)]


_Strict = StrictModel


class _Orientation(_Strict):
    """An orientation: ``euler_zyx: [z, y, x]`` [rad] (MATLAB eul2quat order) or
    ``quat: [w, x, y, z]`` (normalised on use)."""

    euler_zyx: Vec3 | None = None
    quat: Vec4 | None = None

    @model_validator(mode="after")
    def _one_orientation(self) -> _Orientation:
        if self.euler_zyx is not None and self.quat is not None:
            raise ValueError("give either euler_zyx or quat, not both")
        if self.quat is not None and math.sqrt(sum(c * c for c in self.quat)) < 1e-9:
            raise ValueError("quat must not be zero")
        return self


class BaseConfig(_Orientation):
    """Pose of the robot's base (the chain's root body) in the world."""

    position: Vec3 = [0.0, 0.0, 0.0]  # [m]


class RobotConfig(_Strict):
    """``model``: a shipped robot (``ur10``, ``sawyer``) or a path to an MJCF file
    (relative to the task file); ``site``: the end-effector site (default: the shipped
    robot's)."""

    model: str = "ur10"
    site: str | None = None
    base: BaseConfig = BaseConfig()


class SeedReferenceConfig(_Strict):
    """The seed's four-corner closed path (its generateReferenceTrajectory)."""

    type: Literal["seed"]
    zoffset: float = 1.0  # [m] base height above ground, added to the corners' z
    tfinal: PositiveFloat = 8.0  # [s]
    samples_per_segment: Annotated[int, Field(ge=2)] = 41
    substeps: Annotated[int, Field(ge=1)] = 1  # control steps per seed sample


class WaypointConfig(_Orientation):
    """A waypoint: position [m] and orientation (default: the previous waypoint's)."""

    position: Vec3


class WaypointsReferenceConfig(_Strict):
    """Straight segments through waypoints, timed by a velocity profile."""

    type: Literal["waypoints"]
    waypoints: Annotated[list[WaypointConfig], Field(min_length=1)]
    duration: PositiveFloat | None = None  # [s] total, split evenly over the segments
    durations: list[PositiveFloat] | None = None  # [s] per segment
    profile: Literal[PROFILE_NAMES] = "triangular"
    accel_fraction: Annotated[float, Field(gt=0, le=0.5)] = 0.25  # trapezoidal only
    closed: bool = False
    dt: PositiveFloat = 0.01  # [s] control step

    @model_validator(mode="after")
    def _timing(self) -> WaypointsReferenceConfig:
        if (self.duration is None) == (self.durations is None):
            raise ValueError("give exactly one of duration and durations")
        segments = max(
            1, len(self.waypoints) - 1 + (1 if self.closed and len(self.waypoints) > 1 else 0)
        )
        if self.durations is not None and len(self.durations) != segments:
            raise ValueError(f"durations needs {segments} values, one per segment")
        if self.waypoints[0].euler_zyx is None and self.waypoints[0].quat is None:
            raise ValueError("the first waypoint needs an orientation (euler_zyx or quat)")
        total = self.duration if self.duration is not None else sum(self.durations or [])
        if self.dt > total:
            raise ValueError(f"dt ({self.dt} s) is longer than the trajectory ({total} s)")
        return self


class GainConfig(_Strict):
    """Per-part gains K_p, K_o [1/s]: a number or one per axis."""

    position: PositiveFloat | PositiveVec3 = 10.0
    orientation: PositiveFloat | PositiveVec3 = 10.0


class LawConfig(_Strict):
    """The IK law (error representation) and its gain K (a number sets both parts)."""

    name: Literal[LAW_NAMES] = "quaternion"
    gain: PositiveFloat | GainConfig = 10.0

    def gains(self) -> GainConfig:
        if isinstance(self.gain, GainConfig):
            return self.gain
        return GainConfig(position=self.gain, orientation=self.gain)


class NullspaceConfig(_Strict):
    """Secondary objective for the nullspace term of Eq. 6 and its gain eta."""

    objective: Literal[OBJECTIVE_NAMES]
    gain: PositiveFloat = 1.0


class LimitsConfig(_Strict):
    """Joint limits the QP resolver enforces as hard bounds."""

    position: bool = True
    velocity: bool = True
    acceleration: PositiveFloat | list[PositiveFloat] | None = None  # [rad/s^2]
    margin: Annotated[float, Field(ge=0)] = 0.0  # [rad] kept from the position limits
    velocity_scale: Annotated[float, Field(gt=0, le=1)] = 1.0


class ResolverConfig(_Strict):
    """How the task problem becomes joint velocities: closed form or a QP."""

    name: Literal[RESOLVER_NAMES] = "pinv"
    damping: Annotated[float, Field(ge=0)] | None = None  # lambda: dls 0.05, qp 0 by default
    rcond: Annotated[float, Field(gt=0, lt=1)] = 1e-10  # pinv cut-off
    nullspace: NullspaceConfig | None = None
    # QP resolver only:
    solver: str = "daqp"
    backend: Literal[BACKEND_CHOICES] = "auto"
    priority: Literal[PRIORITIES] = "strict"
    weight: PositiveFloat = 1e-3  # weighted priority: weight of ||q_dot - q0_dot||^2
    limits: LimitsConfig = LimitsConfig()
    on_failure: Literal[FAILURE_POLICIES] = "fallback"
    solver_options: dict[str, float | int | bool | str] = {}

    @model_validator(mode="after")
    def _consistent(self) -> ResolverConfig:
        if self.nullspace is not None and self.name not in ("pinv", "qp"):
            raise ValueError("nullspace needs resolver 'pinv' (Eq. 6) or 'qp'")
        if self.name == "dls" and self.damping == 0:
            raise ValueError("dls needs damping > 0")
        if (
            self.name == "qp"
            and self.priority == "strict"
            and self.nullspace is not None
            and (self.damping or 0) > 0
        ):
            raise ValueError(
                "priority 'strict' needs damping 0 (a damped task has one optimum, leaving "
                "nothing for the nullspace objective); use priority 'weighted'"
            )
        return self

    def lambda_(self) -> float:
        """The damping in force: the given one, or 0.05 (dls) / 0 (qp)."""
        if self.damping is not None:
            return self.damping
        return 0.05 if self.name == "dls" else 0.0


class ControllerSpec(_Strict):
    """A named controller for a switching script."""

    name: Annotated[str, Field(min_length=1)]
    type: Literal["ik", "joint_trajectory"]
    # joint_trajectory: "start" (the IK task's start), "hold" (where it starts), or joints
    target: Literal["start", "hold"] | list[float] = "hold"
    duration: PositiveFloat = 1.0  # [s] to reach the target
    gain: PositiveFloat = 10.0  # [1/s] position feedback kp (ki = kp^2 / 4)
    bumpless: Annotated[float, Field(ge=0)] = 0.05  # [s] ik: blend-out of the last command


class SwitchSpec(_Strict):
    """Start/stop controllers at a time, as ros_control's switch_controller."""

    at: Annotated[float, Field(ge=0)]  # [s]
    start: list[str] = []
    stop: list[str] = []
    strictness: Literal["strict", "best_effort"] = "strict"


class ScriptConfig(_Strict):
    """Controllers and the switches between them, for a physics run of ``duration``."""

    duration: PositiveFloat  # [s]
    controllers: Annotated[list[ControllerSpec], Field(min_length=1)]
    switches: list[SwitchSpec] = []

    @model_validator(mode="after")
    def _unique(self) -> ScriptConfig:
        names = [c.name for c in self.controllers]
        if len(set(names)) != len(names):
            raise ValueError("controller names must be unique")
        return self


class SimulationConfig(PhysicsParams):
    """``kinematic`` (q += q_dot dt) or ``physics`` (MuJoCo, velocity servos: the fields
    of :class:`~qpik.run.physics.PhysicsParams`)."""

    type: Literal["kinematic", "physics"] = "kinematic"
    initial_q: list[float] | None = None  # [rad] where a scripted run starts (default qpos0)
    script: ScriptConfig | None = None

    @model_validator(mode="after")
    def _script_needs_physics(self) -> SimulationConfig:
        if self.script is not None and self.type != "physics":
            raise ValueError("a switching script needs type 'physics'")
        return self


class StartConfig(_Strict):
    """Start at ``q`` [rad], or at the IK solution of the first reference pose found
    from ``ik_guess`` (which picks the arm's branch; default: the model's qpos0)."""

    q: list[float] | None = None
    ik_guess: list[float] | None = None

    @model_validator(mode="after")
    def _one_start(self) -> StartConfig:
        if self.q is not None and self.ik_guess is not None:
            raise ValueError("give either q or ik_guess, not both")
        return self


class TaskConfig(_Strict):
    """A whole task: what runs when you call ``qpik run TASK.yaml``."""

    name: str = "task"
    description: str = ""
    robot: RobotConfig = RobotConfig()
    reference: Annotated[
        SeedReferenceConfig | WaypointsReferenceConfig, Field(discriminator="type")
    ]
    law: LawConfig = LawConfig()
    resolver: ResolverConfig = ResolverConfig()
    start: StartConfig = StartConfig()
    simulation: SimulationConfig = SimulationConfig()

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not v or any(c in v for c in "/\\\0"):
            raise ValueError("must be a non-empty name without slashes")
        return v


def _clean_loc(loc: tuple) -> str:
    parts = list(loc)
    # The discriminated reference union puts its tag after "reference".
    if len(parts) > 1 and parts[0] == "reference" and parts[1] in ("seed", "waypoints"):
        del parts[1]
    # Other unions (number | list | model) put the member's type name in the path.
    keep = [
        str(p) for p in parts if not (isinstance(p, str) and (p[:1].isupper() or p in _TYPE_TAGS))
    ]
    return ".".join(keep) or "task"


_TYPE_TAGS = {"float", "int", "str", "constrained-float", "list[float]", "list[constrained-float]"}
_MISMATCH = ("_type", "_parsing")


def _format_errors(exc: ValidationError) -> str:
    """One line naming each offending field; of a union's alternatives, the one that
    fits the input's shape."""
    errors = [(_clean_loc(e["loc"]), e) for e in exc.errors()]
    messages: list[str] = []
    for loc, err in errors:
        if err["type"].endswith(_MISMATCH):
            # A union member of the wrong shape: skip it when another member says more.
            others = [
                e
                for other, e in errors
                if e is not err
                and (other == loc or other.startswith(loc + "."))
                and not e["type"].endswith(_MISMATCH)
            ]
            if others:
                continue
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown field"
        elif err["type"] == "missing":
            msg = "missing field"
        line = f"{loc}: {msg}"
        if line not in messages:
            messages.append(line)
    extra = f" (and {len(messages) - 3} more)" if len(messages) > 3 else ""
    return "; ".join(messages[:3]) + extra


def parse_task_config(data: Any, source: str = "task") -> TaskConfig:
    """Validate a task dict.

    Raises:
        ConfigError: One line naming each offending field.
    """
    if not isinstance(data, dict):
        raise ConfigError(
            f"{source}: a task must be a mapping of fields, got {type(data).__name__}"
        )
    try:
        return TaskConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"{source}: {format_errors(exc)}") from None


def read_task_dict(path: str | Path) -> dict:
    """Read a task YAML file into a dict (not yet validated)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"task file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise ConfigError(f"{path}: invalid YAML{where}: {problem}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file") from None
    if data is None:
        raise ConfigError(f"{path}: the file is empty")
    return data


def load_task_config(path: str | Path) -> TaskConfig:
    """Read and validate a task YAML file."""
    return parse_task_config(read_task_dict(path), source=str(path))
