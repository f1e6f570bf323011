"""Constraints of the stack: each gives a box or rows ``G q_dot <= h`` for the step."""

from qpik.stack.constraints.base import Constraint
from qpik.stack.constraints.collision import CollisionAvoidance
from qpik.stack.constraints.frozen_joints import FrozenJoints
from qpik.stack.constraints.joint_limits import JointLimits
from qpik.stack.constraints.linear_inequality import LinearInequality

__all__ = [
    "CONSTRAINTS",
    "CollisionAvoidance",
    "Constraint",
    "FrozenJoints",
    "JointLimits",
    "LinearInequality",
]

#: Constraint types by their ``type:`` in a task file.
CONSTRAINTS: dict[str, type[Constraint]] = {
    cls.type: cls for cls in (JointLimits, FrozenJoints, LinearInequality, CollisionAvoidance)
}
