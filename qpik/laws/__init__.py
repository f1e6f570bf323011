"""IK laws, one per error representation; each returns a task :class:`Problem`."""

from .angle_axis import AngleAxisLaw
from .base import Gains, Law, Problem
from .euler import EulerLaw
from .open_loop import OpenLoopLaw
from .quaternion import QuaternionLaw

__all__ = [
    "LAWS",
    "AngleAxisLaw",
    "EulerLaw",
    "Gains",
    "Law",
    "OpenLoopLaw",
    "Problem",
    "QuaternionLaw",
]

#: Laws by config name.
LAWS: dict[str, type[Law]] = {
    law.name: law for law in (OpenLoopLaw, EulerLaw, AngleAxisLaw, QuaternionLaw)
}
