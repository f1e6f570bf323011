"""IK laws, one per error representation; each returns a task :class:`Problem`."""

from qpik.laws.angle_axis import AngleAxisLaw
from qpik.laws.base import Gains, Law, Problem
from qpik.laws.euler import EulerLaw
from qpik.laws.open_loop import OpenLoopLaw
from qpik.laws.quaternion import QuaternionLaw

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
