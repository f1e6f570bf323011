"""Joints that must not move."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from qpik.config.stack import FrozenJointsConstraintConfig
from qpik.errors import ConfigError
from qpik.model.robot import Robot
from qpik.stack.constraints.base import Constraint
from qpik.stack.context import BuildContext, refield

__all__ = ["FrozenJoints"]


class FrozenJoints(Constraint):
    """``q_dot_j = 0`` for the named joints (``lb = ub = 0``), the others free.

    Args:
        robot: The robot (joint names). joints: The joints held still.
    """

    type = "frozen_joints"
    kind = "box"

    @classmethod
    def from_config(
        cls, cc: FrozenJointsConstraintConfig, ctx: BuildContext, where: str
    ) -> FrozenJoints:
        """A task file's ``{type: frozen_joints, joints: [...]}``."""
        try:
            return cls(ctx.robot, cc.joints)
        except ConfigError as exc:
            raise refield(f"{where}.joints", exc) from None

    def __init__(self, robot: Robot, joints: Sequence[str]) -> None:
        self.name = "frozen_joints"
        unknown = [j for j in joints if j not in robot.joint_names]
        if unknown or not joints:
            raise ConfigError(
                f"frozen_joints: unknown joint {unknown[0]!r}; the robot's joints are "
                f"{', '.join(robot.joint_names)}"
                if unknown
                else "frozen_joints: name at least one joint"
            )
        if set(joints) >= set(robot.joint_names):
            raise ConfigError(
                "frozen_joints: every joint of the robot is frozen, so nothing could move; "
                "name the joints to hold still"
            )
        self.joints = tuple(joints)
        self.index = np.array([robot.joint_names.index(j) for j in joints])
        self.lb = np.full(robot.n, -np.inf)
        self.ub = np.full(robot.n, np.inf)
        self.lb[self.index] = self.ub[self.index] = 0.0

    def update(self, q: np.ndarray, previous: np.ndarray | None) -> None:
        pass
