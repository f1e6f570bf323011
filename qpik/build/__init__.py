"""From a validated :class:`~qpik.config.TaskConfig` to the objects of a run: the robot
(:mod:`~qpik.build.robot`), the reference (:mod:`~qpik.build.reference`), the law, the
resolver or the stack, the collision rows and the safety filter
(:mod:`~qpik.build.control`), the plant and the start (:mod:`~qpik.build.plant`). The batch
run (:mod:`qpik.task`) and the service (:mod:`qpik.service`) build with these same
functions."""

from qpik.build.control import (
    build_collision,
    build_controller,
    build_law,
    build_limits,
    build_safety,
    check_rows,
    controller_pieces,
)
from qpik.build.plant import build_plant, build_start
from qpik.build.reference import build_reference, build_waypoints
from qpik.build.robot import build_obstacles, build_robot, joint_vector, orientation, task_frames

__all__ = [
    "build_collision",
    "build_controller",
    "build_law",
    "build_limits",
    "build_obstacles",
    "build_plant",
    "build_reference",
    "build_robot",
    "build_safety",
    "build_start",
    "build_waypoints",
    "check_rows",
    "controller_pieces",
    "joint_vector",
    "orientation",
    "task_frames",
]
