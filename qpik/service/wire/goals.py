"""Goals and modes as both processes read them: a goal's progress, when a pose counts as
reached, which modes move the arm with the IK law and which only ``resume`` leaves."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["IK_MODES", "LATCHED", "ORI_TOL", "POSE_TOL", "Goal"]

#: Modes in which the IK law commands the arm.
IK_MODES = ("pose", "twist", "task")
#: Modes a request other than resume cannot leave.
LATCHED = ("estop", "robot_stale", "robot_error", "overrun")
#: A pose goal is reached within these of its pose.
POSE_TOL = 1e-3  # [m]
ORI_TOL = math.radians(0.5)  # [rad]


@dataclass
class Goal:
    """A goal's progress, as the state stream reports it."""

    id: int
    kind: str
    status: str = "active"  # active | reached | done | failed | preempted
    reason: str = ""
    error: tuple[float, float] | None = None  # (e_pos [m], e_ori [rad]) when it ended
