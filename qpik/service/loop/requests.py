"""What each request does to the service's driver: which mode it enters, which goal it
starts or ends, and why a request is refused (one line). Applied by
:meth:`~qpik.service.loop.driver.ServiceDriver.update` at the start of a step, one
request at a time, so a step never sees half of one."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from qpik.reference import Reference
from qpik.run.switching import IK, JOINT_TRAJECTORY
from qpik.service.wire import messages as m
from qpik.service.wire.goals import IK_MODES, LATCHED, Goal, Mode

if TYPE_CHECKING:
    from qpik.service.loop.driver import ServiceDriver

__all__ = ["GOALS", "HANDLERS", "apply_request", "goal_of"]

#: The requests that start a goal, and the goal's kind (the state stream's).
GOALS = (m.PoseGoal, m.TaskGoal, m.JointGoal)
_KINDS = {m.PoseGoal: "move", m.TaskGoal: "task", m.JointGoal: "joints"}


def goal_of(request: m.PoseGoal | m.TaskGoal | m.JointGoal) -> Goal:
    """The goal a goal request starts (active), with its id and kind."""
    return Goal(request.goal_id, _KINDS[type(request)])


Handler = Callable[["ServiceDriver", Any, np.ndarray, int, float], "str | None"]


def _resume(d: ServiceDriver, r: m.Resume, q: np.ndarray, k: int, t: float) -> None:
    if d.mode in LATCHED:
        d.log.event("resume", f"resumed from {d.mode}")
        d.stale = False
        d.start_hold(q, t)


def _estop(d: ServiceDriver, r: m.EStop, q: np.ndarray, k: int, t: float) -> None:
    d.log.end("preempted", "e-stop")
    d.enter(Mode.ESTOP, "e-stop requested")


def _stale(d: ServiceDriver, r: m.Stale, q: np.ndarray, k: int, t: float) -> None:
    d.log.end("failed", r.reason)
    d.enter(Mode.ROBOT_STALE, r.reason)
    d.stale = True


def _fault(d: ServiceDriver, r: m.RobotFault, q: np.ndarray, k: int, t: float) -> None:
    d.log.end("failed", r.reason)
    d.enter(Mode.ROBOT_ERROR, r.reason)


def _overrun(d: ServiceDriver, r: m.Overrun, q: np.ndarray, k: int, t: float) -> None:
    d.log.end("failed", r.reason)
    d.enter(Mode.OVERRUN, r.reason)
    d.start_hold(q, t, keep_mode=True)


def _stop(d: ServiceDriver, r: m.Stop, q: np.ndarray, k: int, t: float) -> None:
    d.log.end("preempted", "stop requested")
    d.enter(Mode.STOP, r.reason)


def _hold(d: ServiceDriver, r: m.Hold, q: np.ndarray, k: int, t: float) -> None:
    d.log.end("preempted", "hold requested")
    d.start_hold(q, t)


def _pose_goal(d: ServiceDriver, r: m.PoseGoal, q: np.ndarray, k: int, t: float) -> None:
    d.log.start(goal_of(r))
    d.controller.address(r.task)
    d.track(Reference(d.dt, *r.arrays), q, k, t, "pose")


def _task_goal(d: ServiceDriver, r: m.TaskGoal, q: np.ndarray, k: int, t: float) -> None:
    d.log.start(goal_of(r))
    d.controller.address(r.task)
    ref = Reference(d.dt, *r.arrays)
    if r.q_start is None:
        d.track(ref, q, k, t, "task")
    else:  # the start first, then the path
        d.pending_ref = ref
        d.start_joints(q, t, r.q_start, None)


def _joint_goal(d: ServiceDriver, r: m.JointGoal, q: np.ndarray, k: int, t: float) -> None:
    d.log.start(goal_of(r))
    d.start_joints(q, t, r.q, r.duration)


def _jog(d: ServiceDriver, r: m.Jog, q: np.ndarray, k: int, t: float) -> None:
    d.jog.take(r.velocities, d.now)
    if d.mode != Mode.JOG:
        d.log.end("preempted", "joint jog")
        d.enter(Mode.JOG, "")


def _new_controller(d: ServiceDriver, r: m.NewController, q: np.ndarray, k: int, t: float) -> None:
    d.ik.controller = r.controller  # configure: bumpless
    r.controller.reset(d.last)  # its acceleration window around what was sent
    if d.mode in IK_MODES:
        d.ik.begin(d.last, t, reset=False, tau=r.bumpless)
        d.reason = ""
    d.log.event("configure", repr(r.controller))


def _twist(d: ServiceDriver, r: m.Twist, q: np.ndarray, k: int, t: float) -> None:
    d.twist.take(r.twist, r.frame, r.stamp, d.now)
    moved = d.controller.address(r.task)  # another frame task: its target anew
    if d.mode != Mode.TWIST:
        d.log.end("preempted", "twist stream")
        d.twist.begin(d.controller.path_frame, q)
        d.begin_ik(q, t, Mode.TWIST)
    elif moved:
        d.twist.begin(d.controller.path_frame, q)


def _switch(d: ServiceDriver, r: m.Switch, q: np.ndarray, k: int, t: float) -> None:
    start, stop = r.start, r.stop
    if (IK in stop and d.mode in IK_MODES) or (
        JOINT_TRAJECTORY in stop and (d.mode in ("hold", "joints"))
    ):
        d.log.end("preempted", "controller stopped")
        d.enter("stop", "controller stopped")
    if JOINT_TRAJECTORY in start:
        d.log.end("preempted", "switched to joint_trajectory")
        d.start_hold(q, t)
    if IK in start:  # the IK law holding the current pose
        d.log.end("preempted", "switched to ik")
        d.controller.address(None)  # the tool holds its pose
        robot = d.controller.robot
        robot.update(q)
        ref = Reference.constant(robot.position, robot.quat(), 2, d.dt)
        d.track(ref, q, k, t, "pose")


#: What each request does, by its type: its handler, and whether it runs in a latched mode
#: (LATCHED: estop, robot_stale, robot_error, overrun), which refuses every other request
#: until a resume. The state machine's transitions are the handlers' ``enter``,
#: ``start_hold``, ``start_joints`` and ``track`` (docs/service.md's table).
HANDLERS: dict[type, tuple[Handler, bool]] = {
    m.Resume: (_resume, True),
    m.EStop: (_estop, True),
    m.Stale: (_stale, True),
    m.RobotFault: (_fault, True),
    m.Overrun: (_overrun, True),
    m.Stop: (_stop, False),
    m.Hold: (_hold, False),
    m.PoseGoal: (_pose_goal, False),
    m.TaskGoal: (_task_goal, False),
    m.JointGoal: (_joint_goal, False),
    m.Twist: (_twist, False),
    m.Jog: (_jog, False),
    m.NewController: (_new_controller, False),
    m.Switch: (_switch, False),
}


def apply_request(
    d: ServiceDriver, request: m.Command, q: np.ndarray, k: int, t: float
) -> str | None:
    """Apply one request through :data:`HANDLERS`; None, or why it was refused (one line)."""
    handler, in_latched = HANDLERS[type(request)]
    if d.mode in LATCHED and not in_latched:  # refused at the request already; a race
        why = f"refused during {d.mode}: send resume first"
        if isinstance(request, GOALS):
            d.log.fail(goal_of(request), why)
        return why
    return handler(d, request, q, k, t)
