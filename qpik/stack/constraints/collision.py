"""Collision velocity dampers as a constraint (qpik.model.collision's rows)."""

from __future__ import annotations

import numpy as np

from qpik.config.stack import CollisionConstraintConfig
from qpik.errors import ConfigError
from qpik.model.collision import DistanceRows
from qpik.stack.constraints.base import Constraint
from qpik.stack.context import BuildContext

__all__ = ["CollisionAvoidance"]


class CollisionAvoidance(Constraint):
    """One row ``-j_d q_dot <= gain (d - d_min) / dt`` per geom pair within the detection
    distance (:class:`~qpik.model.collision.DistanceRows`); none when no pair is in range.

    Args:
        rows: The pairs and their damper rows. dt: Control step [s].
    """

    type = "collision"
    kind = "rows"

    @classmethod
    def from_config(
        cls, cc: CollisionConstraintConfig, ctx: BuildContext, where: str
    ) -> CollisionAvoidance:
        """A task file's ``{type: collision}``: the ``collision:`` block's rows."""
        if ctx.collision is None:
            raise ConfigError(f"{where}: a collision constraint needs the collision: block")
        return cls(ctx.collision, ctx.dt)

    def __init__(self, rows: DistanceRows, dt: float) -> None:
        self.name = "collision"
        self.rows = rows
        self.dt = float(dt)
        self.G, self.h = rows.G, rows.h

    def update(self, q: np.ndarray, previous: np.ndarray | None) -> None:
        # The robot is at q already (the controller updated it): the pairs' distances there.
        self.count = self.rows.update(self.dt)
