"""Reference trajectories: samples of position, orientation and their velocities."""

from qpik.reference.path import WaypointPath
from qpik.reference.profiles import PROFILES, quintic, trapezoidal, triangular
from qpik.reference.reference import (
    SEED_CORNER_EULER_ZYX,
    SEED_CORNERS,
    Reference,
    Sample,
    seed_path,
    seed_reference,
    waypoint_reference,
)
from qpik.reference.target import Target

__all__ = [
    "PROFILES",
    "SEED_CORNERS",
    "SEED_CORNER_EULER_ZYX",
    "Reference",
    "Sample",
    "Target",
    "WaypointPath",
    "quintic",
    "seed_path",
    "seed_reference",
    "trapezoidal",
    "triangular",
    "waypoint_reference",
]
