"""Physics in the loop: the arm in a MuJoCo simulation under joint velocity servos.

The robot's own MJCF gets, through ``mujoco.MjSpec``: inertias from its geoms (the file's
stated density, 1000 kg/m^3 for the shipped arms), joint damping, friction loss and
armature, gravity, an optional payload at the tool, and one MuJoCo velocity actuator per
chain joint (``kv`` [N m s/rad], control range = the joint's velocity limit). The
physics steps at its own ``timestep``; the controller runs every control step on the
*measured* joint positions (with optional noise) and its command reaches the servos
``latency`` control steps later. An external force pulse can push the tool.

The physics step is the largest that divides the control step and is at most
``timestep``. The controller is the same :class:`~qpik.stack.StackController` the
kinematic loop drives.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from qpik.errors import ControlError, RobotModelError
from qpik.model.robot import Robot, load_spec
from qpik.record.base import AFTER_JOINTS, StepRecord
from qpik.run.physics_params import PhysicsParams, Pulse
from qpik.run.plant import Measurement, PlantBase

__all__ = ["PhysicsParams", "PhysicsPlant", "PhysicsRecord", "Pulse", "build_physics_model"]


def build_physics_model(robot: Robot, params: PhysicsParams) -> mujoco.MjModel:
    """The robot's model with dynamics and velocity servos (see the module docstring)."""
    if robot.path is None:
        raise RobotModelError("physics needs the robot's model file")
    if robot.repaired_inertias:
        bad = robot.repaired_inertias
        raise RobotModelError(
            f"simulation.type physics: the masses or inertias of {len(bad)} link(s) of "
            f"{robot.path.name} are not physical ({', '.join(bad[:5])}"
            f"{', ...' if len(bad) > 5 else ''}): give them true <inertial> values, or run "
            "the kinematic plant, which does not need them"
        )
    spec = load_spec(robot.path, robot.frame, packages=robot.packages)
    spec.option.timestep = params.timestep
    # Velocity servos are stiff damping terms: the implicit-in-velocity integrator keeps
    # them stable at any gain (explicit Euler needs kv dt / I < 2).
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -9.81 if params.gravity else 0.0]
    kv = params.servo_gains(robot.n)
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
class PhysicsRecord(StepRecord):
    """What a physics run measured, per control step. In steps.csv, after the joints:
    ``qv_<joint>``, ``tau_<joint>``, ``qm_<joint>`` (and ``controller`` with a switching
    script); on the Rerun timeline: ``physics/qv/<joint>``, ``physics/tau/<joint>`` (and
    ``physics/active_controller``)."""

    key = "physics"
    place = AFTER_JOINTS

    q_measured: np.ndarray  # [rad] what the controller saw (with noise)
    qvel: np.ndarray  # [rad/s] joint velocities measured in the simulation
    actuator_force: np.ndarray  # [N m] servo torques
    params: PhysicsParams = field(repr=False, default_factory=lambda: PhysicsParams())
    timestep: float = 0.0  # [s] the physics step used (divides the control step)
    controllers: list[str] | None = None  # with a switching script: the controller names
    active: np.ndarray | None = None  # index into controllers per step (-1: none)
    events: list = field(default_factory=list)  # SwitchEvent per request

    def csv_columns(self, results: Any) -> list[tuple[str, np.ndarray]]:
        names = results.robot.joint_names
        cols = [(f"qv_{j}", self.qvel[:, i]) for i, j in enumerate(names)]
        cols += [(f"tau_{j}", self.actuator_force[:, i]) for i, j in enumerate(names)]
        cols += [(f"qm_{j}", self.q_measured[:, i]) for i, j in enumerate(names)]
        if self.controllers is not None and self.active is not None:
            labels = [*self.controllers, "none"]
            cols.append(("controller", np.array([labels[i] for i in self.active])))
        return cols

    def rerun_series(self, results: Any) -> dict[str, np.ndarray]:
        series = {}
        for i, joint in enumerate(results.robot.joint_names):
            series[f"physics/qv/{joint}"] = self.qvel[:, i]
            series[f"physics/tau/{joint}"] = self.actuator_force[:, i]
        if self.controllers is not None and self.active is not None:
            series["physics/active_controller"] = self.active.astype(float)
        return series

    def report(self, results: Any) -> dict:
        return self.summary(results.qd)

    def summary(self, qd_command: np.ndarray) -> dict:
        track = np.abs(self.qvel - qd_command)
        out: dict[str, Any] = {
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


class PhysicsPlant(PlantBase):
    """The arm in MuJoCo under joint velocity servos (see the module docstring).

    Each :meth:`apply` holds the command (delayed by ``latency`` control steps) on the
    servos for one control period of physics substeps, with the force pulse where it is
    due. :meth:`measure` reports the true joints plus Gaussian noise, the simulated joint
    velocities and the true joints for the record.

    Args:
        robot: The kinematic robot (its model file, base pose and chain).
        params: Dynamics and disturbances.
        q0: Start joint positions [rad].
        dt: Control period [s].
        steps: Control steps to record (per-step arrays are preallocated).

    Raises:
        RobotModelError: The physics model cannot be built from the robot's file.
    """

    def __init__(
        self, robot: Robot, params: PhysicsParams, q0: np.ndarray, dt: float, steps: int
    ) -> None:
        model = build_physics_model(robot, params)
        if model.nv != robot.model.nv:
            raise RobotModelError("physics model and kinematic model differ in their joints")
        # Place the base as the kinematic robot has it (the root body's pose).
        root = int(robot.model.body_rootid[robot.model.site_bodyid[robot.site_id]])
        model.body_pos[root] = robot.model.body_pos[root]
        model.body_quat[root] = robot.model.body_quat[root]
        self.model, self.data = model, mujoco.MjData(model)
        self.params = params
        self.dt = float(dt)
        self.exact = params.noise == 0.0
        self._idx, self._dof = robot.qpos_idx, robot.dof_idx
        self.data.qpos[self._idx] = q0
        mujoco.mj_forward(model, self.data)
        # The largest physics step that divides the control step and is at most `timestep`.
        self.substeps = max(1, math.ceil(dt / params.timestep - 1e-9))
        model.opt.timestep = dt / self.substeps
        n = robot.n
        self._n = n
        self._rng = np.random.default_rng(params.seed)
        self._tool_body = int(robot.model.site_bodyid[robot.site_id])
        pulse = params.pulse
        self._force = np.zeros(3) if pulse is None else np.asarray(pulse.force, dtype=float)
        self._pulse = (0.0, 0.0) if pulse is None else (pulse.start, pulse.start + pulse.duration)
        self._pending: deque[np.ndarray] = deque([np.zeros(n)] * params.latency)
        self._record = PhysicsRecord(
            np.empty((steps, n)),
            np.empty((steps, n)),
            np.empty((steps, n)),
            params,
            timestep=float(model.opt.timestep),
        )
        self._k = 0

    def measure(self) -> Measurement:
        q_true = self.data.qpos[self._idx]
        qvel = self.data.qvel[self._dof]
        noise = self.params.noise
        measured = q_true + (self._rng.normal(scale=noise, size=self._n) if noise else 0.0)
        rec, k = self._record, self._k
        if k < len(rec.qvel):
            rec.qvel[k] = qvel
            rec.q_measured[k] = measured
        return Measurement(measured, qvel, q_true)

    def apply(self, qd: np.ndarray, k: int) -> None:
        data = self.data
        self._pending.append(qd.copy())
        data.ctrl[: self._n] = self._pending.popleft()
        start, end = self._pulse
        comp = self.params.gravity_compensation
        for _ in range(self.substeps):
            if comp:  # the bias forces (gravity, Coriolis) of the last physics step
                data.qfrc_applied[self._dof] = data.qfrc_bias[self._dof]
            pushing = start <= data.time < end
            data.xfrc_applied[self._tool_body, :3] = self._force if pushing else 0.0
            mujoco.mj_step(self.model, data)
        if k < len(self._record.actuator_force):
            self._record.actuator_force[k] = data.actuator_force[: self._n]
        self._k = k + 1
        if (
            data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
            or not np.isfinite(data.qpos).all()
        ):
            raise ControlError(
                "the simulation diverged (MuJoCo reports unstable accelerations); lower "
                "simulation.kv or simulation.timestep"
            )

    def final_q(self) -> np.ndarray:
        return self.data.qpos[self._idx].copy()

    def record(self) -> PhysicsRecord:
        return self._record
