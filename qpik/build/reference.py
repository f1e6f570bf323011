"""The reference of a task file: the seed's path, or waypoints timed by a profile."""

from __future__ import annotations

import numpy as np

from qpik.build.robot import (
    joint_vector,
    orientation,
)
from qpik.config import TaskConfig, WaypointsReferenceConfig
from qpik.model.robot import Robot
from qpik.reference import Reference, seed_reference, waypoint_reference

__all__ = ["build_reference", "build_waypoints"]


def build_reference(cfg: TaskConfig, robot: Robot | None = None) -> Reference:
    """The task's sampled reference. Waypoints without an orientation keep the one
    before; where the first has none (a law masked to positions), they take the tool's
    orientation at the start guess of ``robot`` (without one: the identity; the masked law
    reads no orientation)."""
    rc = cfg.reference
    if rc.type == "seed":
        return seed_reference(rc.zoffset, rc.tfinal, rc.samples_per_segment, rc.substeps)
    first = np.array([1.0, 0.0, 0.0, 0.0])
    if orientation(rc.waypoints[0]) is None and robot is not None:
        guess = cfg.start.ik_guess if cfg.start.ik_guess is not None else cfg.start.q
        q = robot.q_home() if guess is None else joint_vector(guess, robot, "start")
        first = robot.fk(q)[1]
    return build_waypoints(rc, first)


def build_waypoints(rc: WaypointsReferenceConfig, first_quat: np.ndarray) -> Reference:
    """The sampled reference of a ``type: waypoints`` block (the task file's, or a stack
    task's own path); a first waypoint without an orientation takes ``first_quat``."""
    positions = np.array([w.position for w in rc.waypoints], dtype=float)
    quats = []
    last: np.ndarray | None = None
    if orientation(rc.waypoints[0]) is None:
        last = first_quat
    for w in rc.waypoints:
        qw = orientation(w)
        last = qw if qw is not None else last
        quats.append(last)
    m = len(rc.waypoints)
    segments = 1 if m == 1 else m - 1 + int(rc.closed)
    if rc.durations is not None:
        durations = rc.durations
    else:
        assert rc.duration is not None  # the schema asks for one of the two
        durations = [rc.duration / segments] * segments
    return waypoint_reference(
        positions,
        np.array(quats),
        np.array(durations),
        rc.dt,
        rc.profile,
        rc.closed,
        rc.accel_fraction,
    )
