"""Physics in the loop: the arm in a MuJoCo simulation under joint velocity servos.

The robot's own MJCF gets, through ``mujoco.MjSpec``: inertias from its geoms (the file's
stated density, 1000 kg/m^3 for the shipped arms), joint damping, friction loss and
armature, gravity, an optional payload at the tool, and one MuJoCo velocity actuator per
chain joint (``kv`` [N m s/rad], control range = the joint's velocity limit). The
physics steps at its own ``timestep``; the controller runs every control step on the
*measured* joint positions (with optional noise) and its command reaches the servos
``latency`` control steps later. An external force pulse can push the tool.

The physics step is the largest that divides the control step and is at most
``timestep``. The controller is the same :class:`~qpik.run.controller.Controller` the
kinematic loop drives.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field

import mujoco
import numpy as np

from qpik.errors import ConfigError, ControlError, RobotModelError
from qpik.model.robot import Robot
from qpik.record.results import Results, StepLog
from qpik.reference import Reference
from qpik.resolvers import QPResolver
from qpik.run.controller import Controller
from qpik.run.switching import ControllerManager, IKVelocityController

__all__ = ["PhysicsParams", "PhysicsRecord", "build_physics_model", "simulate"]


@dataclass(frozen=True)
class PhysicsParams:
    """The simulated arm and its disturbances (SI units).

    Attributes:
        timestep: Physics step [s].
        kv: Velocity servo gain [N m s/rad], one value or one per joint.
        damping: Joint viscous damping [N m s/rad].
        frictionloss: Joint dry friction [N m] (a disturbance the feedback must beat).
        armature: Rotor inertia reflected at each joint [kg m^2].
        gravity: Gravity on (9.81 m/s^2 down) or off.
        payload: Mass at the tool site [kg].
        noise: Standard deviation of the joint position measurement noise [rad].
        latency: Control steps between computing a command and the servos receiving it.
        pulse_force: External force on the tool's body during the pulse [N] (world frame).
        pulse_start: Start of the pulse [s]. pulse_duration: its length [s].
        seed: Seed of the measurement noise.
    """

    timestep: float = 0.001
    kv: float | tuple[float, ...] = 200.0
    damping: float = 0.5
    frictionloss: float = 0.0
    armature: float = 0.05
    gravity: bool = True
    payload: float = 0.0
    noise: float = 0.0
    latency: int = 0
    pulse_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pulse_start: float = 0.0
    pulse_duration: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        checks = {
            "timestep": self.timestep > 0,
            "damping": self.damping >= 0,
            "frictionloss": self.frictionloss >= 0,
            "armature": self.armature >= 0,
            "payload": self.payload >= 0,
            "noise": self.noise >= 0,
            "latency": self.latency >= 0,
            "pulse_duration": self.pulse_duration >= 0,
        }
        for name, ok in checks.items():
            value = getattr(self, name)
            if not ok or not np.isfinite(value):
                raise ConfigError(f"simulation.{name}: invalid value {value}")
        kv = np.atleast_1d(np.asarray(self.kv, dtype=float))
        if not np.all(np.isfinite(kv)) or np.any(kv <= 0):
            raise ConfigError(f"simulation.kv: servo gains must be positive, got {self.kv}")


def build_physics_model(robot: Robot, params: PhysicsParams) -> mujoco.MjModel:
    """The robot's model with dynamics and velocity servos (see the module docstring)."""
    if robot.path is None:
        raise RobotModelError("physics needs the robot's model file")
    spec = mujoco.MjSpec.from_file(str(robot.path))
    spec.option.timestep = params.timestep
    # Velocity servos are stiff damping terms: the implicit-in-velocity integrator keeps
    # them stable at any gain (explicit Euler needs kv dt / I < 2).
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -9.81 if params.gravity else 0.0]
    kv = np.broadcast_to(np.asarray(params.kv, dtype=float), (robot.n,))
    for i, name in enumerate(robot.joint_names):
        joint = spec.joint(name)
        joint.damping = [
            params.damping,
            0.0,
            0.0,
        ]  # MuJoCo 4: damping polynomial, linear term first
        joint.frictionloss = params.frictionloss
        joint.armature = params.armature
        act = spec.add_actuator(
            name=f"servo_{name}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        act.set_to_velocity(kv=float(kv[i]))
        v = robot.v_max[i]
        if np.isfinite(v):
            act.ctrllimited = 1
            act.ctrlrange = [-v, v]
    if params.payload > 0:
        site = spec.site(robot.site_name)
        body = site.parent
        load = body.add_body(name="qpik_payload", pos=list(site.pos))
        load.mass = params.payload
        load.inertia = [1e-4, 1e-4, 1e-4]
        load.explicitinertial = True
    try:
        model = spec.compile()
    except ValueError as exc:
        raise RobotModelError(
            f"cannot build the physics model: {str(exc).strip().splitlines()[0]}"
        ) from None
    return model


@dataclass
class PhysicsRecord:
    """What a physics run measured, per control step."""

    q_measured: np.ndarray  # [rad] what the controller saw (with noise)
    qvel: np.ndarray  # [rad/s] joint velocities measured in the simulation
    actuator_force: np.ndarray  # [N m] servo torques
    params: PhysicsParams = field(repr=False, default_factory=PhysicsParams)
    timestep: float = 0.0  # [s] the physics step used (divides the control step)
    controllers: list[str] | None = None  # with a switching script: the controller names
    active: np.ndarray | None = None  # index into controllers per step (-1: none)
    events: list = field(default_factory=list)  # SwitchEvent per request

    def summary(self, qd_command: np.ndarray) -> dict:
        track = np.abs(self.qvel - qd_command)
        out = {
            "max_velocity_tracking_error": float(track.max()),
            "median_velocity_tracking_error": float(np.median(track)),
            "max_actuator_force": float(np.abs(self.actuator_force).max()),
            "timestep": self.timestep,
            "latency_steps": self.params.latency,
        }
        if self.controllers is not None:
            out["switches"] = [
                {
                    "step": e.step,
                    "t": e.t,
                    "started": e.started,
                    "stopped": e.stopped,
                    "ok": e.ok,
                    "message": e.message,
                }
                for e in self.events
            ]
        return out


def simulate(
    controller: Controller,
    reference: Reference,
    q0: np.ndarray,
    params: PhysicsParams,
    meta: dict | None = None,
    manager: ControllerManager | None = None,
) -> Results:
    """Close the IK loop through the simulated servos; one row per control step.

    Results hold the *true* joint positions and end-effector poses (from the
    simulation), the commanded velocities, and a :class:`PhysicsRecord`. With a
    ``manager`` the command comes from its active controller (switching by its script);
    ``reference`` then spans the whole script (for the errors) and ``q0`` is where the
    arm starts.
    """
    robot = controller.robot
    model = build_physics_model(robot, params)
    if model.nv != robot.model.nv:
        raise RobotModelError("physics model and kinematic model differ in their joints")
    # Place the base as the kinematic robot has it (the root body's pose).
    root = int(robot.model.body_rootid[robot.model.site_bodyid[robot.site_id]])
    model.body_pos[root] = robot.model.body_pos[root]
    model.body_quat[root] = robot.model.body_quat[root]
    data = mujoco.MjData(model)
    idx, dof = robot.qpos_idx, robot.dof_idx
    data.qpos[idx] = q0
    mujoco.mj_forward(model, data)
    dt = reference.dt
    # The largest physics step that divides the control step and is at most `timestep`.
    substeps = max(1, math.ceil(dt / params.timestep - 1e-9))
    model.opt.timestep = dt / substeps
    N, n = len(reference), robot.n
    rng = np.random.default_rng(params.seed)
    tool_body = int(robot.model.site_bodyid[robot.site_id])
    force = np.asarray(params.pulse_force, dtype=float)
    pending: deque[np.ndarray] = deque([np.zeros(n)] * params.latency)

    resolver = controller.resolver
    log = StepLog(N, n, qp=isinstance(resolver, QPResolver) and manager is None)
    if log.qp is not None:
        resolver.reset()
    q_meas, qvel, tau = np.empty((N, n)), np.empty((N, n)), np.empty((N, n))
    active = np.full(N, -1, dtype=np.int64)
    clock = time.perf_counter_ns
    for k in range(N):
        q_true = data.qpos[idx]
        qvel[k] = data.qvel[dof]
        measured = q_true + (rng.normal(scale=params.noise, size=n) if params.noise else 0.0)
        q_meas[k] = measured
        t0 = clock()
        try:
            if manager is None:
                qd = controller.step(measured, reference.sample(k))
            else:
                qd = manager.step(measured, qvel[k], k, k * dt)
        except ControlError as exc:
            raise type(exc)(str(exc), step=k, t=k * dt) from None
        log.step_ns[k] = clock() - t0
        if manager is None:
            error = controller.last_problem.error
        else:
            active[k] = manager.active_index()
            ik = (
                isinstance(manager.active, IKVelocityController)
                and controller.last_problem is not None
            )
            error = controller.last_problem.error if ik else np.zeros(6)
        if log.qp is not None:
            log.qp.record(k, qd, controller.last_problem, resolver)
        # Record the pose the arm really has (the controller saw the noisy one).
        robot.update(q_true)
        log.record(k, q_true, qd, robot, error)
        pending.append(qd.copy())
        data.ctrl[:n] = pending.popleft()
        t = k * dt
        for _ in range(substeps):
            pushing = (
                params.pulse_duration > 0
                and params.pulse_start <= data.time < params.pulse_start + params.pulse_duration
            )
            data.xfrc_applied[tool_body, :3] = force if pushing else 0.0
            mujoco.mj_step(model, data)
        tau[k] = data.actuator_force[:n]
        if (
            data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
            or not np.isfinite(data.qpos).all()
        ):
            raise ControlError(
                "the simulation diverged (MuJoCo reports unstable accelerations); lower "
                "simulation.kv or simulation.timestep",
                step=k,
                t=t,
            )
    physics = PhysicsRecord(q_meas, qvel, tau, params, timestep=float(model.opt.timestep))
    if manager is not None:
        physics.controllers = manager.names
        physics.active = active
        physics.events = manager.events
    meta = {**(meta or {}), "simulation": "physics"}
    return log.results(robot, reference, data.qpos[idx].copy(), meta, physics=physics)
