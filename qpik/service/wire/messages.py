"""The messages that cross the service's process boundaries, one frozen dataclass a kind.

Three families, each read with ``match`` by the one object that handles it, after the
loop process's first frame, its :class:`LoopStartup`:

* **requests**, service process -> loop process (pickled on the request pipe as
  ``(rid, request)``: ``rid`` > 0 asks for an :class:`Outcome`), validated by
  :mod:`qpik.service.wire.api` first: :class:`Hold`, :class:`Stop`, :class:`EStop`,
  :class:`Resume`, :class:`Twist`, :class:`PoseGoal`, :class:`TaskGoal`,
  :class:`JointGoal`, :class:`Switch`, :class:`Configure`, :class:`Shutdown`;
* **driver commands**, the loop to its :class:`~qpik.service.loop.driver.ServiceDriver` (in the
  loop process): the requests above that the driver acts on, as they came (a goal's
  request is what its mode runs: the driver builds its goal and reference), a configure's
  :class:`NewController` once built, and the loop's own findings (:class:`Stale`,
  :class:`RobotFault`, :class:`Overrun`);
* **reports**, loop process -> service process (pickled on the event pipe):
  :class:`Ready`, :class:`Failed`, :class:`Summary`, :class:`Reason`, :class:`Event`,
  :class:`GoalUpdate`, :class:`ControllerLabel`, :class:`RobotLink`,
  :class:`CollisionPairs`, :class:`Outcome`.

Arrays travel as numpy arrays; a reference's arrays as the tuple
``(position, quat, linear_velocity, angular_velocity)`` of :class:`~qpik.reference.Reference`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "CollisionPairs",
    "Command",
    "Configure",
    "ControllerLabel",
    "EStop",
    "Event",
    "Failed",
    "GoalUpdate",
    "Hold",
    "Jog",
    "JointGoal",
    "LoopStartup",
    "NewController",
    "Outcome",
    "Overrun",
    "PoseGoal",
    "Ready",
    "Reason",
    "Report",
    "Request",
    "Resume",
    "RobotFault",
    "RobotLink",
    "Shutdown",
    "Stale",
    "Stop",
    "Summary",
    "Switch",
    "TaskGoal",
    "Twist",
]

# -- requests: service process -> loop process -------------------------------------------


@dataclass(frozen=True, slots=True)
class LoopStartup:
    """The loop process's first frame: what it builds its loop from. ``n`` joints, the
    step ring's ``size`` rows, shared-memory ``ring`` name and ``tasks`` (how many tasks
    of a stack it keeps the errors of; 0 for one task); ``data``, the service file as validated; ``base_dir``, where its relative paths
    start; ``listen``, the endpoint a remote robot's bridge listens on, and
    ``service_endpoints``, the service's own, which the bridge connects to."""

    n: int
    size: int
    ring: str
    tasks: int
    data: dict[str, Any]
    base_dir: str | None
    listen: tuple[str, ...]
    service_endpoints: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Hold:
    """Hold the joints where they are."""


@dataclass(frozen=True, slots=True)
class Stop:
    """Decelerate to rest within the limits, then hold."""

    reason: str = "stop requested"


@dataclass(frozen=True, slots=True)
class EStop:
    """Zero command now; only :class:`Resume` leaves it."""


@dataclass(frozen=True, slots=True)
class Resume:
    """Leave estop, robot_stale or overrun: hold where the arm is."""


@dataclass(frozen=True, slots=True)
class Shutdown:
    """Stop the arm and end the loop (SIGTERM, or the service process gone)."""


@dataclass(frozen=True, slots=True)
class Twist:
    """One twist of a stream: ``[linear; angular]`` [m/s, rad/s] in ``frame`` (base or
    tool); ``stamp`` [s] the client's ``time.time()`` at sending, or None."""

    twist: np.ndarray
    frame: str
    stamp: float | None
    task: str | None = None  # a stack's frame task it moves (None: the path task)


@dataclass(frozen=True, slots=True)
class Jog:
    """One joint jog of a stream: ``velocities`` [rad/s] for every joint of the robot (the
    ones not jogged at 0)."""

    velocities: np.ndarray


@dataclass(frozen=True, slots=True)
class PoseGoal:
    """Goal ``goal_id``: the IK law along the reference ``arrays`` (a move)."""

    goal_id: int
    arrays: tuple
    task: str | None = None  # a stack's frame task it moves (None: the path task)


@dataclass(frozen=True, slots=True)
class TaskGoal:
    """Goal ``goal_id``: a task's path ``arrays``, after a joint move to ``q_start`` [rad]
    where the arm is not at the path's start (None: it is)."""

    goal_id: int
    arrays: tuple
    q_start: np.ndarray | None
    task: str | None = None  # a stack's frame task that follows it (None: the path task)


@dataclass(frozen=True, slots=True)
class JointGoal:
    """Goal ``goal_id``: the joint trajectory controller to ``q`` [rad] in ``duration``
    [s] (None: from the joint speeds)."""

    goal_id: int
    q: np.ndarray
    duration: float | None


@dataclass(frozen=True, slots=True)
class Switch:
    """Start and stop controllers by name (``ik``, ``joint_trajectory``)."""

    start: tuple[str, ...]
    stop: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Configure:
    """A new law or resolver: the whole task config, validated; ``bumpless`` [s] the
    transfer's time constant (None: the last one)."""

    task: Any  # qpik.config.TaskConfig (not imported here: this module stays light)
    bumpless: float | None


#: What the service process sends the loop.
Request = (
    Hold
    | Stop
    | EStop
    | Resume
    | Shutdown
    | Twist
    | Jog
    | PoseGoal
    | TaskGoal
    | JointGoal
    | Switch
    | Configure
)

# -- driver commands: the loop to its driver ----------------------------------------------


@dataclass(frozen=True, slots=True)
class NewController:
    """A configured controller, built; ``bumpless`` [s] (None: the last one)."""

    controller: Any  # qpik.stack.StackController
    bumpless: float | None


@dataclass(frozen=True, slots=True)
class Stale:
    """The remote robot has been silent too long: zero command until resume."""

    reason: str


@dataclass(frozen=True, slots=True)
class RobotFault:
    """The robot stopped the motion or its link failed (libfranka's reason): zero command
    until resume, which recovers the robot first."""

    reason: str


@dataclass(frozen=True, slots=True)
class Overrun:
    """Too many steps in a row overran their period: hold until resume."""

    reason: str


#: What the driver acts on.
Command = (
    Hold
    | Stop
    | EStop
    | Resume
    | Twist
    | Jog
    | Switch
    | PoseGoal
    | TaskGoal
    | JointGoal
    | NewController
    | Stale
    | RobotFault
    | Overrun
)

# -- reports: loop process -> service process ---------------------------------------------


@dataclass(frozen=True, slots=True)
class Ready:
    """The loop process built everything and steps."""


@dataclass(frozen=True, slots=True)
class Failed:
    """The loop process could not start (the first line of why)."""

    error: str


@dataclass(frozen=True, slots=True)
class Summary:
    """What the loop knows at its end (counts, latencies, at rest)."""

    summary: dict


@dataclass(frozen=True, slots=True)
class Reason:
    """The driver's reason for its mode changed."""

    reason: str


@dataclass(frozen=True, slots=True)
class Event:
    """One driver event ``{event, message}``."""

    event: dict


@dataclass(frozen=True, slots=True)
class GoalUpdate:
    """Goal ``goal_id`` (of ``kind``) changed status; ``reason`` why."""

    goal_id: int
    kind: str
    reason: str


@dataclass(frozen=True, slots=True)
class ControllerLabel:
    """Controller number ``generation`` (the ring's resolver column) is law/resolver."""

    generation: int
    law: str
    resolver: str


@dataclass(frozen=True, slots=True)
class RobotLink:
    """The remote robot's link: ``{max_gap_ms, stale}``."""

    info: dict


@dataclass(frozen=True, slots=True)
class CollisionPairs:
    """The collision block's pair names and d_min [m]."""

    names: tuple[str, ...]
    minimum_distance: float


@dataclass(frozen=True, slots=True)
class Outcome:
    """What the loop did with request ``rid`` (the number the service process posted it
    under): applied (``ok``) or refused, one line why, and the mode it left the driver in."""

    rid: int
    ok: bool
    message: str
    mode: str


#: What the loop process reports to the service process.
Report = (
    Ready
    | Failed
    | Summary
    | Reason
    | Event
    | GoalUpdate
    | ControllerLabel
    | RobotLink
    | CollisionPairs
    | Outcome
)
