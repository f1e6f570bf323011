"""Task configs: the YAML schema, validated at the edge with pydantic.

A task names a robot, a reference, a law, a resolver and a start. Everything is checked
when the config is read: unknown keys, wrong types, NaN or inf, non-positive durations
and gains all fail with one line that names the field.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

import yaml
from pydantic import BaseModel, Field, ValidationError, field_validator, model_validator

from qpik._schema import (
    LARGE,
    Angle,
    Coordinate,
    Duration,
    JointVector,
    PositiveFloat,
    StrictModel,
    Vec3,
    Vec4,
    format_errors,
)
from qpik.errors import ConfigError
from qpik.names import (
    BackendChoice,
    FailurePolicy,
    LawName,
    ObjectiveName,
    PriorityMode,
    ProfileName,
    ResolverName,
)
from qpik.run.physics_params import PhysicsParams

# The choices below are qpik.names' Literal types (no implementation is loaded to validate a
# file); tests/test_imports.py checks each against its registry.

__all__ = [
    "MAX_STEPS",
    "MAX_TASK_BYTES",
    "CollisionConfig",
    "FrameConfig",
    "FrameTaskConfig",
    "GainConfig",
    "LawConfig",
    "LimitsConfig",
    "NullspaceConfig",
    "ObstacleConfig",
    "ResolverConfig",
    "RobotConfig",
    "SafetyConfig",
    "SeedReferenceConfig",
    "SimulationConfig",
    "StackConstraintConfig",
    "StackTaskConfig",
    "StartConfig",
    "TaskConfig",
    "WaypointConfig",
    "WaypointsReferenceConfig",
    "load_task_config",
    "parse_task_config",
]

PositiveVec3 = Annotated[list[PositiveFloat], Field(min_length=3, max_length=3)]

#: At most this many control steps in a run (1000 s at 1 kHz): its per-step record is
#: allocated before the run.
MAX_STEPS = 1_000_000
#: A task file larger than this is refused before it is parsed.
MAX_TASK_BYTES = 1_000_000

_Strict = StrictModel


class _Orientation(_Strict):
    """An orientation: ``euler_zyx: [z, y, x]`` [rad] (MATLAB eul2quat order) or
    ``quat: [w, x, y, z]`` (normalised on use)."""

    euler_zyx: Annotated[list[Angle], Field(min_length=3, max_length=3)] | None = None
    """[rad] ZYX Euler angles given as [z, y, x], as the seed's eul2quat reads them."""
    quat: Vec4 | None = None
    """Unit quaternion [w, x, y, z] (normalised on use; not zero)."""

    @model_validator(mode="after")
    def _one_orientation(self) -> _Orientation:
        if self.euler_zyx is not None and self.quat is not None:
            raise ValueError("give either euler_zyx or quat, not both")
        if self.quat is not None and math.sqrt(sum(c * c for c in self.quat)) < 1e-9:
            raise ValueError("quat must not be zero")
        return self


class BaseConfig(_Orientation):
    """Pose of the robot's base (the chain's root body) in the world."""

    position: Vec3 = [0.0, 0.0, 0.0]
    """[m] base position in the world frame."""


class FrameConfig(_Strict):
    """An end-effector frame on a body, for models without a site (a URDF)."""

    body: Annotated[str, Field(min_length=1)]
    """The body the tool frame is fixed to."""
    offset: Vec3 = [0.0, 0.0, 0.0]
    """[m] the frame's position in the body's frame."""


class RobotConfig(_Strict):
    """The arm: a shipped robot or a model file, its end effector and base."""

    model: str = "ur10"
    """A shipped robot (ur10, sawyer, fr3, panda) or a path to an MJCF or URDF file (relative to the task file)."""
    site: str | None = None
    """The end-effector site (default: the shipped robot's)."""
    frame: FrameConfig | None = None
    """Instead of a site: a frame on a body (added to the model), e.g. for a URDF."""
    base: BaseConfig = BaseConfig()
    """Pose of the robot's base in the world."""
    velocity_limits: list[PositiveFloat] | dict[str, PositiveFloat] | None = None
    """[rad/s] joint velocity limits, one per joint or by joint name (default: the model's)."""
    interface: Literal["embedded", "remote", "franka"] = "embedded"
    """embedded (the simulation block's plant), remote (qpik serve: a robot over Zenoh) or franka (a Franka arm through libfranka, at address)."""
    address: Annotated[str, Field(min_length=1)] | None = None
    """robot.interface franka: the robot's (or franky-sim's) hostname or IP address."""
    realtime: Literal["enforce", "ignore"] = "enforce"
    """robot.interface franka: libfranka's RealtimeConfig; ignore on a kernel without real-time scheduling (a simulator, never a real arm)."""
    packages: dict[Annotated[str, Field(min_length=1)], str] | None = None
    """A URDF's ROS packages: NAME -> folder (relative to the task file) for package://NAME/... meshes, besides ROS_PACKAGE_PATH and the folders above the URDF."""

    @model_validator(mode="after")
    def _one_tool(self) -> RobotConfig:
        if self.site is not None and self.frame is not None:
            raise ValueError("give either site or frame, not both")
        if self.interface == "franka" and self.address is None:
            raise ValueError("interface franka needs robot.address (the robot's hostname or IP)")
        if self.address is not None and self.interface != "franka":
            raise ValueError("robot.address is for interface franka")
        return self


class _Timing(_Strict):
    """How the reference's clock runs."""

    timing: Literal["fixed", "adaptive"] = "fixed"
    """fixed (one sample a step) or adaptive (a QP with resolver.scaling direction advances it by alpha samples a step)."""
    max_delay: Annotated[float, Field(gt=0, le=1e5)] | None = None
    """[s] adaptive: extra time the run may take to finish the path (default: the path's duration)."""


class SeedReferenceConfig(_Timing):
    """The seed's four-corner closed path (its generateReferenceTrajectory)."""

    type: Literal["seed"]
    """The seed's path."""
    zoffset: Coordinate = 1.0
    """[m] base height above ground, added to the corners' z."""
    tfinal: Duration = 8.0
    """[s] time for the whole closed path."""
    samples_per_segment: Annotated[int, Field(ge=2, le=MAX_STEPS)] = 41
    """Samples per edge of the square (the seed's 41)."""
    substeps: Annotated[int, Field(ge=1, le=10_000)] = 1
    """Control steps per seed sample."""

    @model_validator(mode="after")
    def _size(self) -> SeedReferenceConfig:
        steps = 4 * self.samples_per_segment * self.substeps
        if steps > MAX_STEPS:
            raise ValueError(f"{steps} control steps; at most {MAX_STEPS:,}")
        return self


class WaypointConfig(_Orientation):
    """A waypoint: position [m] and orientation (default: the previous waypoint's)."""

    position: Vec3
    """[m] world frame."""


class WaypointsReferenceConfig(_Timing):
    """Straight segments through waypoints, timed by a velocity profile."""

    type: Literal["waypoints"]
    """Segments through waypoints."""
    waypoints: Annotated[list[WaypointConfig], Field(min_length=1, max_length=10_000)]
    """The waypoints, in order (the first needs an orientation)."""
    duration: Duration | None = None
    """[s] total, split evenly over the segments."""
    durations: list[Duration] | None = None
    """[s] one per segment."""
    profile: ProfileName = "triangular"
    """Velocity profile along each segment (triangular is the seed's)."""
    accel_fraction: Annotated[float, Field(gt=0, le=0.5)] = 0.25
    """Trapezoidal profile: fraction of a segment spent accelerating."""
    closed: bool = False
    """Return from the last waypoint to the first."""
    dt: Annotated[float, Field(ge=1e-5, le=10.0)] = 0.01
    """[s] control step."""

    @model_validator(mode="after")
    def _timing(self) -> WaypointsReferenceConfig:
        if (self.duration is None) == (self.durations is None):
            raise ValueError("give exactly one of duration and durations")
        segments = max(
            1, len(self.waypoints) - 1 + (1 if self.closed and len(self.waypoints) > 1 else 0)
        )
        if self.durations is not None and len(self.durations) != segments:
            raise ValueError(f"durations needs {segments} values, one per segment")
        total = self.duration if self.duration is not None else sum(self.durations or [])
        if self.dt > total:
            raise ValueError(f"dt ({self.dt} s) is longer than the trajectory ({total} s)")
        if total / self.dt > MAX_STEPS:
            raise ValueError(f"{total / self.dt:.3g} control steps; at most {MAX_STEPS:,}")
        return self


class GainConfig(_Strict):
    """Per-part gains K_p, K_o [1/s]: a number or one per axis."""

    position: PositiveFloat | PositiveVec3 = 10.0
    """[1/s] K_p, one value or [kx, ky, kz]."""
    orientation: PositiveFloat | PositiveVec3 = 10.0
    """[1/s] K_o, one value or one per axis."""


class LawConfig(_Strict):
    """The IK law (error representation) and its gain K (a number sets both parts)."""

    name: LawName = "quaternion"
    """The law: open_loop (Eq. 2), euler (Eq. 3-5), angle_axis (Eq. 16-23), quaternion (Eq. 24-27)."""
    gain: PositiveFloat | GainConfig = 10.0
    """[1/s] K: one number for both parts, or {position, orientation}."""
    mask: (
        Annotated[list[Annotated[int, Field(ge=0, le=1)]], Field(min_length=6, max_length=6)] | None
    ) = None
    """Task rows to keep, six 0/1 values for [x, y, z, rx, ry, rz] (e.g. [1, 1, 1, 0, 0, 0]: position only)."""

    @model_validator(mode="after")
    def _some_rows(self) -> LawConfig:
        if self.mask is not None and not any(self.mask):
            raise ValueError("mask keeps no task row")
        return self

    def gains(self) -> GainConfig:
        if isinstance(self.gain, GainConfig):
            return self.gain
        return GainConfig(position=self.gain, orientation=self.gain)


class NullspaceConfig(_Strict):
    """Secondary objective for the nullspace term of Eq. 6 and its gain eta."""

    objective: ObjectiveName
    """manipulability (Eq. 10), condition (Eq. 11) or joint_centering."""
    gain: PositiveFloat = 1.0
    """eta, the objective's gain."""


class LimitsConfig(_Strict):
    """Joint limits the QP resolver enforces as hard bounds."""

    position: bool = True
    """Position limits over the step."""
    velocity: bool = True
    """The model's velocity limits (they always win)."""
    acceleration: PositiveFloat | list[PositiveFloat] | None = None
    """[rad/s^2] acceleration limits, one value or one per joint."""
    margin: Annotated[float, Field(ge=0, le=10.0)] = 0.0
    """[rad] distance kept from the position limits."""
    velocity_scale: Annotated[float, Field(gt=0, le=1)] = 1.0
    """Fraction of the velocity limits to allow."""


class ResolverConfig(_Strict):
    """How the task problem becomes joint velocities: closed form or a QP."""

    name: ResolverName = "pinv"
    """inverse (Eq. 4), pinv (Eq. 6-8), dls (Eq. 12-15) or qp."""
    damping: Annotated[float, Field(ge=0, le=100.0)] | None = None
    """lambda: dls (default 0.05) or the QP's DLS twin (default 0)."""
    rcond: Annotated[float, Field(gt=0, lt=1)] = 1e-10
    """pinv: singular values below rcond sigma_max count as zero."""
    nullspace: NullspaceConfig | None = None
    """pinv or qp: a secondary objective in the nullspace (Eq. 6)."""
    solver: str = "daqp"
    """qp: the QP solver, by qpsolvers' name (qpik solvers lists them)."""
    backend: BackendChoice = "auto"
    """qp: auto, direct, qpsolvers or mink."""
    priority: PriorityMode = "strict"
    """qp with a nullspace objective: strict (Eq. 6 exactly) or weighted."""
    weight: PositiveFloat = 1e-3
    """qp, weighted priority: weight of the secondary cost."""
    limits: LimitsConfig = LimitsConfig()
    """qp: the hard joint bounds."""
    on_failure: FailurePolicy = "fallback"
    """qp: what a step does when the solver finds no solution (hold, fallback, abort)."""
    solver_options: dict[str, float | int | bool | str] = {}
    """qp: solver settings replacing qpik's tuned ones (unknown keys are refused)."""
    scaling: Literal["none", "direction"] = "none"
    """qp: direction scales the feedforward by alpha in [0, 1] (maximised) to keep the path under the limits."""

    #: The fields each resolver takes besides its name: a field given to another one is a
    #: mistake (``--resolver pinv --solver osqp``), not something to ignore.
    FIELDS: ClassVar[dict[str, frozenset[str]]] = {
        "inverse": frozenset(),
        "pinv": frozenset({"rcond", "nullspace"}),
        "dls": frozenset({"damping"}),
        "qp": frozenset({
            "damping", "nullspace", "solver", "backend", "priority", "weight", "limits",
            "on_failure", "solver_options", "scaling",
        }),
    }  # fmt: skip

    @model_validator(mode="after")
    def _consistent(self) -> ResolverConfig:
        given = {f for f in self.model_fields_set if getattr(self, f) is not None}  # None: unset
        extra = sorted(given - self.FIELDS[self.name] - {"name"})
        if extra:
            takers = [r for r, f in self.FIELDS.items() if extra[0] in f]
            raise ValueError(
                f"{extra[0]} is not a field of resolver {self.name!r} (it is "
                f"{' and '.join(takers)}'s)"
            )
        if self.nullspace is not None and self.name not in ("pinv", "qp"):
            raise ValueError("nullspace needs resolver 'pinv' (Eq. 6) or 'qp'")
        if self.name == "dls" and self.damping == 0:
            raise ValueError("dls needs damping > 0")
        if self.scaling == "direction" and (
            self.name != "qp" or (self.damping or 0) > 0 or self.priority != "strict"
        ):
            raise ValueError(
                "scaling 'direction' needs resolver 'qp' with damping 0 and priority 'strict'"
            )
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

    name: Annotated[str, Field(min_length=1, max_length=100)]
    """The controller's name (unique in the script)."""
    type: Literal["ik", "joint_trajectory"]
    """ik (the task's law and resolver) or joint_trajectory."""
    target: Literal["start", "hold"] | JointVector = "hold"
    """joint_trajectory: start (the IK start), hold (where it starts), or joints [rad]."""
    duration: Duration = 1.0
    """[s] joint_trajectory: time to reach the target."""
    gain: PositiveFloat = 10.0
    """[1/s] joint_trajectory: position feedback kp (ki = kp^2 / 4)."""
    bumpless: Annotated[float, Field(ge=0, le=10.0)] = 0.05
    """[s] ik: time constant of the blend out of the previous command."""


class SwitchSpec(_Strict):
    """Start/stop controllers at a time, as ros_control's switch_controller."""

    at: Annotated[float, Field(ge=0, le=1e5)]
    """[s] when the request applies (the first step at or after it)."""
    start: list[str] = []
    """Controllers to start."""
    stop: list[str] = []
    """Controllers to stop."""
    strictness: Literal["strict", "best_effort"] = "strict"
    """strict rejects a request naming an unknown controller; best_effort skips it."""


class ScriptConfig(_Strict):
    """Controllers and the switches between them, for a physics run of ``duration``."""

    duration: Duration
    """[s] length of the scripted run."""
    controllers: Annotated[list[ControllerSpec], Field(min_length=1)]
    """The named controllers."""
    switches: list[SwitchSpec] = []
    """The switch requests, by time."""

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
    """kinematic (q += q_dot dt) or physics (MuJoCo under velocity servos)."""
    initial_q: JointVector | None = None
    """[rad] where a scripted run starts (default: the model's qpos0)."""
    script: ScriptConfig | None = None
    """physics: named controllers and switches between them."""

    @model_validator(mode="after")
    def _script_needs_physics(self) -> SimulationConfig:
        if self.script is not None and self.type != "physics":
            raise ValueError("a switching script needs type 'physics'")
        return self


class SafetyConfig(_Strict):
    """Runtime safety after the resolver, as MoveIt Servo applies it (each feature on its
    own switch; all off by default, all on with Servo's values: qpik run --safety)."""

    singularity: bool = False
    """Slow down near singularities (cond(J) past the lower threshold), halt at the hard stop."""
    lower_singularity_threshold: PositiveFloat = 17.0
    """cond(J) where slowing down starts (Servo: 17)."""
    hard_stop_singularity_threshold: PositiveFloat = 30.0
    """cond(J) where an approach halts (Servo: 30)."""
    leaving_singularity_threshold_multiplier: Annotated[float, Field(ge=1.0, le=100.0)] = 2.0
    """Allowance when the motion leaves the singularity (Servo: 2)."""
    velocity: Literal["off", "scale", "clip"] = "off"
    """A command over a velocity limit: scale (direction kept), clip (per joint) or off."""
    joint_limit_margin: Annotated[float, Field(gt=0, le=10.0)] | None = None
    """[rad] slow down within this of a position limit, halt at it (Servo: 0.1)."""
    collision: bool = False
    """Closed-form resolvers: slow down inside collision.detection_distance, halt at its minimum_distance."""

    @model_validator(mode="after")
    def _thresholds(self) -> SafetyConfig:
        if self.lower_singularity_threshold >= self.hard_stop_singularity_threshold:
            raise ValueError("lower_singularity_threshold must be below the hard stop")
        return self


class ObstacleConfig(_Orientation):
    """A keep-out volume added to the model (MjSpec), in the world frame."""

    name: Annotated[str, Field(min_length=1, max_length=100)]
    """Its geom name (unique in the model; used in collision.pairs)."""
    type: Literal["box", "sphere", "capsule", "cylinder"]
    """box, sphere, capsule or cylinder."""
    size: Annotated[list[PositiveFloat], Field(min_length=1, max_length=3)]
    """[m] MuJoCo's sizes: box [hx, hy, hz] half extents; sphere [r]; capsule, cylinder [r, half_length]."""
    position: Vec3
    """[m] centre in the world frame."""


GeomGroup = Annotated[str, Field(min_length=1)] | Annotated[list[str], Field(min_length=1)]


class CollisionConfig(_Strict):
    """Obstacles and the geom pairs kept apart: a QP resolver gets one velocity-damper
    row per pair in range (hard), closed forms slow down and halt with safety.collision."""

    obstacles: list[ObstacleConfig] = []
    """Keep-out volumes added to the model."""
    pairs: Annotated[
        list[Annotated[list[GeomGroup], Field(min_length=2, max_length=2)]], Field(min_length=1)
    ] = [["robot", "obstacles"]]
    """Pairs of geom groups: robot, obstacles, a geom name or a list of names (default: robot vs obstacles)."""
    minimum_distance: Annotated[float, Field(ge=-0.1, le=1.0)] = 0.01
    """[m] d_min kept between every pair."""
    detection_distance: Annotated[float, Field(gt=0, le=2.0)] = 0.1
    """[m] pairs closer than this are constrained (QP) or slow the command (closed form)."""
    gain: Annotated[float, Field(gt=0, le=1)] = 0.85
    """The damper's gain: d_dot >= -gain (d - d_min) / dt."""
    constraint: bool = True
    """qp: add the rows (false: the QP ignores the obstacles, for comparison)."""

    @model_validator(mode="after")
    def _distances(self) -> CollisionConfig:
        if self.detection_distance <= self.minimum_distance:
            raise ValueError("detection_distance must exceed minimum_distance")
        names = [o.name for o in self.obstacles]
        if len(set(names)) != len(names):
            raise ValueError("obstacle names must be unique")
        return self


class StartConfig(_Strict):
    """Start at ``q`` [rad], or at the IK solution of the first reference pose found
    from ``ik_guess`` (which picks the arm's branch; default: the model's qpos0)."""

    q: JointVector | None = None
    """[rad] start exactly here (inside the limits)."""
    ik_guess: JointVector | None = None
    """[rad] start at the IK solution of the first reference pose found from here."""

    @model_validator(mode="after")
    def _one_start(self) -> StartConfig:
        if self.q is not None and self.ik_guess is not None:
            raise ValueError("give either q or ik_guess, not both")
        return self


# -- several tasks at once (qpik.stack) ---------------------------------------------------

Priority = Annotated[int, Field(ge=0, le=99)]
TaskName = Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.-]+$")]
Mask6 = Annotated[list[Annotated[int, Field(ge=0, le=1)]], Field(min_length=6, max_length=6)]


class TaskFrameConfig(_Strict):
    """A frame of the robot: a site or a body (omitted: the robot's tool)."""

    site: Annotated[str, Field(min_length=1)] | None = None
    """A site of the model."""
    body: Annotated[str, Field(min_length=1)] | None = None
    """A body of the model (its frame's origin)."""

    @model_validator(mode="after")
    def _one(self) -> TaskFrameConfig:
        if (self.site is None) == (self.body is None):
            raise ValueError("give exactly one of site or body")
        return self


class PoseTargetConfig(_Orientation):
    """A fixed pose: position [m], orientation (omitted: the frame's at the start)."""

    position: Vec3 | None = None
    """[m] (omitted: the frame's at the start)."""


class _StackTask(_Strict):
    name: TaskName
    """The task's name (in the summary and the messages)."""
    priority: Priority = 0
    """Its level: 0 is the highest; a lower level acts in the optimal set of those above."""
    weight: PositiveFloat = 1.0
    """Its weight among the tasks of its level."""


class FrameTaskConfig(_StackTask):
    """A frame's pose, with a law's error representation, gains and mask."""

    type: Literal["frame"]
    """The task's kind: frame."""
    frame: TaskFrameConfig | None = None
    """The frame (omitted: the tool)."""
    law: LawConfig | None = None
    """The law on the frame (omitted: the task file's law:)."""
    target: Literal["path", "start"] | PoseTargetConfig = "path"
    """path: the task file's reference (the tool only); start: hold the start pose; or a fixed pose."""


class RelativeFrameTaskConfig(_StackTask):
    """Frame A held at a pose in frame B's coordinates (both may move)."""

    type: Literal["relative_frame"]
    """The task's kind: relative_frame."""
    frame: TaskFrameConfig | None = None
    """A (omitted: the tool)."""
    relative_to: TaskFrameConfig | None = None
    """B (omitted: the tool)."""
    target: Literal["start"] | PoseTargetConfig = "start"
    """A's pose in B: start (as at the start), or a pose (position [m], orientation)."""
    gain: PositiveFloat | GainConfig = 10.0
    """[1/s] K: one number or {position, orientation}."""
    mask: Mask6 | None = None
    """Rows to keep, [x, y, z, rx, ry, rz] in B's axes."""


class PostureTaskConfig(_StackTask):
    """Joint targets with per-joint weights."""

    type: Literal["posture"]
    """The task's kind: posture."""
    target: Literal["home", "start"] | JointVector = "home"
    """home (the model's qpos0), start, or one value per joint [rad]."""
    gain: PositiveFloat = 1.0
    """[1/s] K of v = K (q_t - q)."""
    joint_weights: (
        list[Annotated[float, Field(ge=0, le=LARGE)]]
        | dict[str, Annotated[float, Field(ge=0, le=LARGE)]]
        | None
    ) = None
    """One weight per joint (a list in chain order, or by name; a name left out: 0)."""


class ObjectiveTaskConfig(_StackTask):
    """A nullspace objective (Eq. 10-11, joint centering) as a task."""

    type: Literal["objective"]
    """The task's kind: objective."""
    objective: ObjectiveName
    """manipulability (Eq. 10), condition_number (Eq. 11) or joint_centering."""
    gain: PositiveFloat = 1.0
    """eta of q0_dot = eta grad f."""
    priority: Priority = 1
    """Its level (default 1: below a tool at 0, as Eq. 6 puts it)."""


class DampingTaskConfig(_StackTask):
    """The damping lambda of its level (singularity-robust priority)."""

    type: Literal["damping"]
    """The task's kind: damping."""
    damping: Annotated[float, Field(ge=0, le=100.0)]
    """lambda."""


StackTaskConfig = Annotated[
    FrameTaskConfig
    | RelativeFrameTaskConfig
    | PostureTaskConfig
    | ObjectiveTaskConfig
    | DampingTaskConfig,
    Field(discriminator="type"),
]


class JointLimitsConstraintConfig(LimitsConfig):
    """Joint position, velocity and acceleration limits (the default constraint)."""

    type: Literal["joint_limits"]
    """The constraint's kind: joint_limits."""


class FrozenJointsConstraintConfig(_Strict):
    """Joints that must not move."""

    type: Literal["frozen_joints"]
    """The constraint's kind: frozen_joints."""
    joints: Annotated[list[Annotated[str, Field(min_length=1)]], Field(min_length=1)]
    """The joints' names."""


class LinearConstraintConfig(_Strict):
    """A linear inequality A q_dot <= b over the joints in chain order."""

    type: Literal["linear"]
    """The constraint's kind: linear."""
    name: TaskName = "linear"
    """A name for messages."""
    A: Annotated[list[list[Annotated[float, Field(ge=-LARGE, le=LARGE)]]], Field(min_length=1)]
    """p rows of n values."""
    b: Annotated[list[Annotated[float, Field(ge=0, le=LARGE)]], Field(min_length=1)]
    """[rad/s] p values, each >= 0 (stopping must stay allowed)."""


class CollisionConstraintConfig(_Strict):
    """The collision: block's velocity dampers as a constraint."""

    type: Literal["collision"]
    """The constraint's kind: collision."""


StackConstraintConfig = Annotated[
    JointLimitsConstraintConfig
    | FrozenJointsConstraintConfig
    | LinearConstraintConfig
    | CollisionConstraintConfig,
    Field(discriminator="type"),
]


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

    @model_validator(mode="after")
    def _stack(self) -> TaskConfig:
        if self.tasks is None:
            if self.constraints is not None:
                raise ValueError("constraints: go with a tasks: list")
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
        if rc.priority != "strict" or rc.scaling != "none":
            raise ValueError(
                "resolver.priority and resolver.scaling: with tasks:, priorities and weights "
                "are the tasks' own"
            )
        if rc.name == "inverse":
            raise ValueError("resolver.name: with tasks:, use pinv or dls (closed form) or qp")
        if rc.name != "qp" and self.constraints:
            raise ValueError(
                f"constraints: a closed-form resolver ({rc.name}) keeps no constraint; use "
                "resolver.name: qp"
            )
        if self.reference.timing == "adaptive":
            raise ValueError("reference.timing 'adaptive' runs one task, not tasks:")
        if self.simulation.script is not None:
            raise ValueError("simulation.script runs one IK task, not tasks:")
        wants_rows = any(c.type == "collision" for c in self.constraints or ())
        if wants_rows and self.collision is None:
            raise ValueError("constraints: collision needs a collision: block")
        return self

    @model_validator(mode="after")
    def _adaptive_needs_scaling(self) -> TaskConfig:
        if self.reference.timing == "adaptive":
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
        if ref.type != "waypoints" or ref.waypoints[0].euler_zyx or ref.waypoints[0].quat:
            return self
        mask = self.path_law().mask
        if mask is None or any(mask[3:]):
            raise ValueError(
                "reference: the first waypoint needs an orientation (euler_zyx or quat), "
                "unless law.mask leaves out every orientation row"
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
    files). A missing or null node on the way becomes a mapping.

    Raises:
        ConfigError: A node on the way is a value, not a mapping (naming both).
    """
    node = data
    *parents, last = key.split(".")
    for part in parents:
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        elif not isinstance(nxt, dict):
            raise ConfigError(f"{key}: {part} is not a mapping in {label}")
        node = nxt
    node[last] = value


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
    except RecursionError:
        raise ConfigError(f"{source}: nested too deeply for a task") from None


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
        raise ConfigError(f"{path}: nested too deeply for a task file") from None
    if data is None:
        raise ConfigError(f"{path}: the file is empty")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a task must be a mapping of fields, got {type(data).__name__}")
    return data


def load_task_config(path: str | Path) -> TaskConfig:
    """Read and validate a task YAML file."""
    return parse_task_config(read_task_dict(path), source=str(path))


def _submodels(annotation: Any) -> list[tuple[type[BaseModel], str]]:
    """The models inside a field's type (with ``[]`` for those in a list)."""
    import typing

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [(annotation, "")]
    out = []
    origin = typing.get_origin(annotation)
    for arg in typing.get_args(annotation):
        for model, suffix in _submodels(arg):
            out.append((model, "[]" + suffix if origin is list else suffix))
    return out


def _type_text(annotation: Any) -> str:
    import types
    import typing

    origin = typing.get_origin(annotation)
    if origin is Literal:
        return " \\| ".join(str(a) for a in typing.get_args(annotation))
    if origin is Annotated:
        return _type_text(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        parts = [_type_text(a) for a in typing.get_args(annotation) if a is not type(None)]
        return " or ".join(dict.fromkeys(parts))
    if origin is list:
        return f"list of {_type_text(typing.get_args(annotation)[0])}"
    if origin is dict:
        return "mapping"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "mapping"
    return {float: "number", int: "integer", bool: "true/false", str: "text"}.get(
        annotation, str(annotation)
    )


def field_rows(model: type[BaseModel] = TaskConfig, prefix: str = "") -> list[tuple[str, ...]]:
    """(field path, type, default, description) of every field of a task, depth first;
    the same descriptions the JSON schema carries."""
    rows: list[tuple[str, ...]] = []
    for name, info in model.model_fields.items():
        path = f"{prefix}{name}"
        default = (
            "required" if info.is_required() else repr(info.get_default(call_default_factory=True))
        )
        if isinstance(info.get_default(call_default_factory=True), BaseModel):
            default = "(see below)"
        rows.append((path, _type_text(info.annotation), default, info.description or ""))
        seen = set()
        for sub, suffix in _submodels(info.annotation):
            if sub in seen:
                continue
            seen.add(sub)
            rows += field_rows(sub, f"{path}{suffix}.")
    return rows


def fields_markdown(model: type[BaseModel] = TaskConfig, prefix: str = "") -> str:
    """Every field of ``model`` (default: a task) as a Markdown table (``qpik schema
    --markdown``; the README's field reference is this table)."""
    lines = ["| field | type | default | what |", "|---|---|---|---|"]
    for path, kind, default, text in field_rows(model, prefix):
        cells = [f"`{path}`", kind, f"`{default}`", text]
        lines.append("| " + " | ".join(c.replace("\n", " ") for c in cells) + " |")
    return "\n".join(lines)
