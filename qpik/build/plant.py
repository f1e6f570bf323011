"""The plant of a task file (kinematic, physics, a real arm) and the start it begins at."""

from __future__ import annotations

from typing import Any

import numpy as np

from qpik.build.robot import (
    joint_vector,
)
from qpik.config import TaskConfig
from qpik.model.robot import Robot
from qpik.reference import Reference
from qpik.run.start import check_start, solve_pose

__all__ = ["build_plant", "build_start"]


def build_plant(
    cfg: TaskConfig,
    robot: Robot,
    q0: np.ndarray,
    dt: float,
    steps: int = 0,
    robot_timeout: float = 0.25,
    online: bool = False,
) -> Any:
    """The plant the task names: a Franka (``robot.interface: franka``), a ros2_control
    robot (``ros2``), else the simulation block's (kinematic or MuJoCo physics from
    ``q0``), at period ``dt`` [s]; ``steps``, a physics run's length (0: unbounded). A
    remote robot's is the service's own (:class:`~qpik.service.robot.remote.RemotePlant`).
    ``online``: for the service's loop, which brakes and holds on late commands and turns
    a silent robot into ``robot_stale`` itself (a batch run ends on either)."""
    rc = cfg.robot
    if rc.interface == "franka":
        from qpik.run.franka import FrankaPlant

        assert rc.address is not None  # the schema asks for it with interface franka
        franka = FrankaPlant(
            robot,
            rc.address,
            dt,
            rc.realtime,
            rc.connect_timeout,
            rc.system_image,
            rc.lost_command,
        )
        franka.brake_on_late = not online
        return franka
    if rc.interface == "ros2":
        from qpik.config.ros2 import Ros2RobotConfig
        from qpik.ros2.plant import Ros2Plant

        r2 = rc.ros2 or Ros2RobotConfig()
        node = "qpik_" + "".join(c if c.isalnum() else "_" for c in cfg.name)
        ros = Ros2Plant(
            robot,
            dt,
            r2.joint_states,
            r2.command,
            r2.command_type,
            r2.joints,
            robot_timeout,
            node=node,
        )
        ros.end_when_stale = not online
        return ros
    sim = cfg.simulation
    if sim.type == "physics":
        from qpik.run.physics import PhysicsPlant

        return PhysicsPlant(robot, sim, q0, dt, steps)
    from qpik.run.kinematic import KinematicPlant

    return KinematicPlant(q0, dt)


def build_start(
    cfg: TaskConfig, robot: Robot, reference: Reference, rows: np.ndarray | None = None
) -> np.ndarray:
    """The start joint vector: given, or IK of the first reference pose from a guess,
    inside the joint limits, in the law's task ``rows`` (None: all six)."""
    sc = cfg.start
    if sc.q is not None:
        return check_start(robot, joint_vector(sc.q, robot, "start.q"))
    guess = (
        robot.q_home()
        if sc.ik_guess is None
        else joint_vector(sc.ik_guess, robot, "start.ik_guess")
    )
    return solve_pose(robot, reference.position[0], reference.quat[0], guess, rows=rows)
