"""The robot model: MuJoCo kinematics and Jacobians, rotations, nullspace objectives."""

from qpik.model.objectives import (
    OBJECTIVES,
    ConditionNumber,
    JointCentering,
    Manipulability,
    NullspaceObjective,
)
from qpik.model.robot import BUILTIN_ROBOTS, Robot, builtin_robot_path

__all__ = [
    "BUILTIN_ROBOTS",
    "OBJECTIVES",
    "ConditionNumber",
    "JointCentering",
    "Manipulability",
    "NullspaceObjective",
    "Robot",
    "builtin_robot_path",
]
