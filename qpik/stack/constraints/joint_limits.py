"""Joint position, velocity and acceleration limits as one box (qpik's JointBox)."""

from __future__ import annotations

import numpy as np

from qpik.config.control import LimitsConfig
from qpik.model.robot import Robot
from qpik.resolvers.qp.bounds import JointBox, QPLimits
from qpik.stack.constraints.base import Constraint
from qpik.stack.context import BuildContext

__all__ = ["JointLimits"]


class JointLimits(Constraint):
    """The box of :class:`~qpik.resolvers.qp.bounds.JointBox`: position limits over the step
    (with margin), velocity limits (which always win: a joint outside its range comes back
    at ``v_max``, :attr:`recovering`) and the acceleration window around the previous
    command. In the stack, where another box leaves none of it, this one wins.

    Args:
        robot: The robot (limits). dt: Control step [s]. limits: Which limits.
    """

    type = "joint_limits"
    kind = "box"

    @classmethod
    def from_config(cls, cc: LimitsConfig, ctx: BuildContext, where: str) -> JointLimits:
        """A task file's ``{type: joint_limits}`` (or the resolver's ``limits:`` block)."""
        from qpik.build import build_limits

        return cls(ctx.robot, ctx.dt, build_limits(cc, ctx.robot, where))

    def __init__(self, robot: Robot, dt: float, limits: QPLimits | None = None) -> None:
        self.name = "joint_limits"
        self.limits = limits or QPLimits()
        self.box = JointBox(robot, self.limits, dt, 0)
        self.lb, self.ub = self.box.lb, self.box.ub

    @property
    def recovering(self) -> bool:
        """Whether a position bound gave way to the velocity limits at the last update."""
        return self.box.recovering

    @property
    def uses_previous(self) -> bool:
        """Whether the box depends on the previous command (acceleration limits)."""
        return self.box.a_step is not None

    def update(self, q: np.ndarray, previous: np.ndarray | None) -> None:
        self.box.update(q, previous)
