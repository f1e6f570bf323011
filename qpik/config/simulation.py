"""The plant (``simulation:``), its switching script, and the safety filter (``safety:``)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from qpik._schema import (
    Duration,
    JointVector,
    PositiveFloat,
)
from qpik.config.common import _Strict
from qpik.run.physics_params import PhysicsParams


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

    @classmethod
    def servo_defaults(cls) -> SafetyConfig:
        """Every feature on, with MoveIt Servo's defaults (``qpik run --safety``)."""
        return cls(singularity=True, velocity="scale", joint_limit_margin=0.1, collision=True)

    @property
    def enabled(self) -> bool:
        """Whether any feature runs."""
        return (
            self.singularity
            or self.velocity != "off"
            or self.joint_limit_margin is not None
            or self.collision
        )

    @model_validator(mode="after")
    def _thresholds(self) -> SafetyConfig:
        if self.lower_singularity_threshold >= self.hard_stop_singularity_threshold:
            raise ValueError("lower_singularity_threshold must be below the hard stop")
        return self
