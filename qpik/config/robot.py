"""The robot, its base and tool frame (``robot:``), and the start (``start:``)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from qpik._schema import (
    JointVector,
    PositiveFloat,
    Vec3,
)
from qpik.config.common import _Orientation, _Strict
from qpik.config.ros2 import Ros2RobotConfig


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
    """A shipped robot (ur10, sawyer, fr3, panda, dual_ur10) or a path to an MJCF or URDF file (relative to the task file)."""
    site: str | None = None
    """The end-effector site (default: the shipped robot's)."""
    frame: FrameConfig | None = None
    """Instead of a site: a frame on a body (added to the model), e.g. for a URDF."""
    chains: list[Annotated[str, Field(min_length=1)]] | None = None
    """More frames (sites or bodies) whose chains' joints are controlled too, e.g. a second arm's tool (default: the shipped robot's; dual_ur10: [right_tool0]); every frame a task names is added to them."""
    joints: list[Annotated[str, Field(min_length=1)]] | None = None
    """The controlled joints by name, instead of the union of the chains from the world to the tool and to every frame a task names."""
    base: BaseConfig = BaseConfig()
    """Pose of the robot's base in the world."""
    velocity_limits: list[PositiveFloat] | dict[str, PositiveFloat] | None = None
    """[rad/s] joint velocity limits, one per joint or by joint name (default: the model's)."""
    interface: Literal["embedded", "remote", "franka", "ros2"] = "embedded"
    """embedded (the simulation block's plant), remote (qpik serve: a robot over Zenoh), franka (a Franka arm through libfranka, at address) or ros2 (any ros2_control robot: its joint states and velocity commands on DDS, robot.ros2)."""
    address: Annotated[str, Field(min_length=1)] | None = None
    """robot.interface franka: the robot's (or franky-sim's) hostname or IP address."""
    realtime: Literal["enforce", "ignore"] = "enforce"
    """robot.interface franka: libfranka's RealtimeConfig; ignore on a kernel without real-time scheduling (a simulator, never a real arm)."""
    system_image: Literal["current", "legacy", "strictest"] = "strictest"
    """robot.interface franka: whose braking curves (position-dependent velocity limits) the robot checks: current (system image 5.9.0 and later, the robot's own URDF), legacy (before 5.9.0, libfranka's hard-coded curve) or strictest (both, the stricter at every position)."""
    lost_command: Literal["extrapolate", "hold"] | None = None
    """robot.interface franka: what the robot does at a tick whose command came late: extrapolate it at constant acceleration (a real FR3, as libfranka documents; the commands' acceleration is then capped at half the jerk limit x period, so that the command after an extrapolated tick keeps the jerk limit) or hold it (franky-sim: the cap is the whole jerk limit x period). Default: extrapolate with robot.realtime enforce (a real arm), hold with ignore (a simulator)."""
    connect_timeout: Annotated[float, Field(gt=0, le=300.0)] = 10.0
    """robot.interface franka: [s] how long the robot may take to answer the connection (libfranka's own wait is over a minute)."""
    ros2: Ros2RobotConfig | None = None
    """robot.interface ros2: the robot's topics (default: /joint_states, /forward_velocity_controller/commands)."""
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
        for name in ("realtime", "connect_timeout", "system_image", "lost_command"):
            if name in self.model_fields_set and self.interface != "franka":
                raise ValueError(f"robot.{name} is for interface franka")
        if self.joints is not None and self.chains is not None:
            raise ValueError("give robot.joints or robot.chains, not both")
        if self.ros2 is not None and self.interface != "ros2":
            raise ValueError("robot.ros2 is for interface ros2")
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
