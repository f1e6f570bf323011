"""The service's driver: what the online loop commands, one mode at a time.

A :class:`~qpik.run.stepper.Driver` for the stepper, like the batch run's ``Tracking``
and the switching script's ``ControllerManager``; requests reach it only through
:meth:`ServiceDriver.post` (a thread-safe queue) and are applied at the start of a step,
so a step never sees half of one. The modes (hold, joints, pose, twist, jog, task, stop,
estop, robot_stale, robot_error, overrun) and what leaves each are docs/service.md's
table; each is a controller of :mod:`qpik.service.loop.modes`, run by a
:class:`~qpik.run.switching.ControllerManager` (the one that runs the switching script):
entering a mode activates it, from the measured joints and the last command. The driver
keeps what modes do not: the requests, the goals, the events, and when a mode ends.

Every command passes a last guard: within the velocity limits and never across a
position limit within the step, whatever the law and resolver; a transfer into the IK
law while the arm moves is bumpless (the difference between the old and the new command
decays with time constant ``bumpless``: :class:`~qpik.run.switching.BumplessBlend`).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from qpik._jit import warm_up
from qpik.errors import ControlError, one_line
from qpik.model.robot import Robot
from qpik.reference import Reference, Target
from qpik.run.controller_like import ControllerLike
from qpik.run.switching import ControllerManager
from qpik.service.loop._kernels import guard_command
from qpik.service.loop.configure import Building
from qpik.service.loop.goal_log import GoalLog
from qpik.service.loop.modes import (
    IKCore,
    JogMode,
    JointMode,
    PathMode,
    StopMode,
    TwistMode,
    ZeroMode,
)
from qpik.service.loop.requests import GOALS, apply_request
from qpik.service.loop.twist import TwistTarget
from qpik.service.wire import messages as m
from qpik.service.wire.goals import IK_MODES, JOINT_TOL, LATCHED, Goal, Mode, pose_outcome

__all__ = ["IK_MODES", "LATCHED", "Goal", "Mode", "ServiceDriver"]


class ServiceDriver:
    """The online driver (see the module docstring).

    Args:
        robot: The robot whose limits the guard enforces.
        controller: The IK controller (the task file's stack) for the pose, twist and task modes.
        dt: Control period [s].
        deceleration: [rad/s^2] per joint, for ``stop`` and a twist timeout.
        twist_timeout: [s] of the driver's clock after the last twist, the stream stops.
        goal_timeout: [s] a goal may settle this long after its reference ends.
        hold_gain: [1/s] the hold's position feedback.
    """

    def __init__(
        self,
        robot: Robot,
        controller: ControllerLike,
        dt: float,
        deceleration: np.ndarray,
        twist_timeout: float = 0.1,
        goal_timeout: float = 2.0,
        hold_gain: float = 10.0,
    ) -> None:
        self.robot = robot
        self.dt = float(dt)
        self.decel = np.asarray(deceleration, dtype=float)  # [rad/s^2]
        self.twist_timeout = float(twist_timeout)  # [s]
        self.goal_timeout = float(goal_timeout)  # [s]
        n = robot.n
        self.reason = ""  # why the mode was entered (a timeout, a failure, a request)
        #: The goal in progress and the events (the state stream's).
        self.log = GoalLog()
        #: The one inbox: ``(rid, request, alarm)`` for the next step (appends are atomic), in
        #: the order they came; rid > 0 asks for an
        #: :class:`~qpik.service.wire.messages.Outcome` in :attr:`outcomes`. A configure
        #: still being built (:class:`~qpik.service.loop.configure.Building`) holds the
        #: requests after it; the loop's own alarms (:meth:`alarm`) go past it.
        self.inbox: deque = deque()
        self.outcomes: list[m.Outcome] = []  # what became of the requests (the loop sends)
        self.last = np.zeros(n)  # [rad/s] the last command
        #: [s] the driver's clock: the time its steps have spanned (each one period, or
        #: more after skipped deadlines on a real-time plant), not the wall clock.
        self.now = 0.0
        self.stale = False
        #: The loop is ending: every command from now on is exactly zero (a velocity-
        #: controlled robot holds its last command, so the last one must be zero).
        self.finishing = False
        self._hold_started = False  # the first step starts the hold
        self.pending_ref: Reference | None = None  # a task's path after its approach
        self._q_now, self._t_now = robot.q_home(), 0.0  # the step being computed
        #: The twist stream's moving target (MoveIt Servo's twist command).
        self.twist = TwistTarget(robot, self.dt)
        self.ik = IKCore(controller, n)
        self._joints = JointMode("joints", robot, hold_gain)
        self._paths = {name: PathMode(name, self.ik, self.dt) for name in ("pose", "task")}
        self._twist_mode = TwistMode(self.ik, self.twist, self.dt)
        self.jog = JogMode(n)
        #: One controller a mode, by its name (the ring's MODES), run by the manager.
        self.modes = ControllerManager(
            [
                JointMode("hold", robot, hold_gain),
                self._joints,
                JointMode("overrun", robot, hold_gain),
                *self._paths.values(),
                self._twist_mode,
                self.jog,
                StopMode(self.last, self.decel, self.dt),
                *(ZeroMode(name, n) for name in ("estop", "robot_stale", "robot_error")),
            ],
            [],
        )
        self.modes.active = self.modes.controllers[Mode.HOLD]  # (started by the first step)
        z = np.zeros(n)
        warm_up(guard_command, z, z, robot.q_min, robot.q_max, robot.v_max, self.dt, np.zeros(n))

    @property
    def mode(self) -> Mode:
        """The mode now: the name of the controller the manager runs, the one place the
        mode is held (entering a mode is activating its controller)."""
        return self.modes.active.name

    @property
    def controller(self) -> ControllerLike:
        """The IK law and resolver of the pose, twist and task modes."""
        return self.ik.controller

    # -- the Driver protocol ------------------------------------------------------------

    def reset(self) -> None:
        """Start in ``hold`` at rest."""
        self.controller.reset()
        self.last[:] = 0.0
        self.modes.active = self.modes.controllers[Mode.HOLD]
        self._hold_started = False

    def reference_row(self, k: int, out: np.ndarray) -> bool:
        """Write step ``k``'s reference ``[p (3), quat (4), twist (6)]`` into ``out`` (13);
        whether there is one (a pose or task path, or the twist's target) for the tool
        (a goal for another task's frame: its errors are the task's, in the state)."""
        if self.controller.path_frame is not self.controller.robot:
            return False
        if self.mode in self._paths:
            return self._paths[self.mode].reference_row(k, out)
        if self.mode == "twist":
            t = self.twist.target
            out[:3], out[3:7], out[7:] = t.position, t.quat, t.twist
            return True
        return False

    @property
    def goal(self) -> Goal | None:
        """The latest goal (its status says whether it is still in progress)."""
        return self.log.goal

    @property
    def events(self) -> list[dict]:
        """The last events ``{event, message}``."""
        return self.log.events

    @property
    def event_count(self) -> int:
        """Events so far."""
        return self.log.event_count

    def event(self, kind: str, message: str) -> None:
        """Record an event (for the loop's own: a configure refused, a plant fault)."""
        self.log.event(kind, message)

    @property
    def target(self) -> Target:
        """The twist's target (its pose and twist this step)."""
        return self.twist.target

    @property
    def twist_latency(self) -> list[float]:
        """[s] From a twist's send stamp to the first step that used it (bounded)."""
        return self.twist.latency

    def problem(self):
        """The IK law's problem of this step (None in the joint-space modes)."""
        return self.controller.last_problem if self.ik.ran else None

    def post(self, request: m.Command | Building, rid: int = 0) -> None:
        """Hand a request to the loop (any thread); applied at the next step, in order, its
        outcome in :attr:`outcomes` when ``rid`` > 0."""
        self.inbox.append((rid, request, False))

    def alarm(self, request: m.Command) -> None:
        """The loop's own finding (a stop at shutdown, an overrun, a silent or faulted
        robot): applied at the next step, even while a configure holds the requests (the
        loop's thread only)."""
        self.inbox.append((0, request, True))

    def answer(self, rid: int, ok: bool, message: str = "") -> None:
        """Say what became of request ``rid`` (none asked for: nothing)."""
        if rid > 0:
            self.outcomes.append(m.Outcome(rid, ok, message, self.mode))

    def _apply(self, rid: int, request: m.Command, q: np.ndarray, k: int, t: float) -> None:
        """One request through the handler table; its outcome to :attr:`outcomes`."""
        try:
            refused = apply_request(self, request, q, k, t)
        except Exception as exc:  # a request never ends the loop: refused, said why
            refused = f"{type(request).__name__.lower()}: {one_line(exc)}"
            self.log.event("error", f"refused: {refused}")
            goal = self.log.goal  # the goal this request started, if it got that far
            if (
                isinstance(request, GOALS)
                and goal is not None
                and goal.id == request.goal_id
                and goal.status == "active"
            ):
                self.log.fail(goal, refused)
        self.answer(rid, refused is None, refused or "")

    def _alarms_past(self, q: np.ndarray, k: int, t: float) -> None:
        """Apply the alarms queued behind a configure still being built, the other entries
        kept in their order."""
        inbox = self.inbox
        for _ in range(len(inbox)):
            entry = inbox.popleft()
            if entry[2]:
                self._apply(0, entry[1], q, k, t)
            else:
                inbox.append(entry)

    def update(
        self, q: np.ndarray, qvel: np.ndarray, k: int, t: float, period: float
    ) -> np.ndarray:
        """The guarded command [rad/s] of step ``k`` at ``t`` [s] (a buffer the next step
        overwrites); exactly zero once :attr:`finishing`. ``period`` [s] is the time the
        step spans: one period, or more after deadlines a real-time loop skipped (the
        driver's clock and a twist's target move over it)."""
        self.now += period
        if self.finishing:
            self.ik.ran = False
            self.last[:] = 0.0
            return self.last
        self._q_now, self._t_now = q, t
        if not self._hold_started:  # the first step: hold until told otherwise
            self.start_hold(q, t)
        inbox = self.inbox
        while inbox:
            rid, request, _ = inbox[0]
            if isinstance(request, Building):
                if not request.done:  # the requests after it wait; alarms do not
                    self._alarms_past(q, k, t)
                    break
                if request.failure is not None:
                    inbox.popleft()
                    self.answer(rid, False, request.failure)
                    continue
                request = m.NewController(request.controller, request.bumpless)
            inbox.popleft()
            self._apply(rid, request, q, k, t)
        self.ik.ran = False
        if self.mode == "twist" or self.mode == "jog":  # a stream gone silent: stop
            seen = self.twist.seen if self.mode == "twist" else self.jog.seen
            if self.now - seen > self.twist_timeout:
                self.enter("stop", f"{self.mode} stream silent for {self.twist_timeout:g} s")
        self._twist_mode.elapsed = period
        try:
            qd = self._step(q, qvel, k, t)
        except ControlError as exc:  # the IK law failed: decelerate
            self.log.end("failed", f"the controller failed: {exc}")
            self.enter("stop", f"controller failure: {exc}")
            qd = self._step(q, qvel, k, t)
        except Exception as exc:  # a fault of qpik's own: latched, zero, the loop runs on
            why = f"internal error in {self.mode}: {one_line(exc)}"
            self.log.end("failed", why)
            self.enter("estop", why)
            qd = self._step(q, qvel, k, t)
        return self._guard(q, qd)

    def _step(self, q: np.ndarray, qvel: np.ndarray, k: int, t: float) -> np.ndarray:
        """The active mode's command, and what ends it."""
        if self.mode == "stop" and not self.last.any():  # at rest: hold, saying why
            reason = self.reason
            self.start_hold(q, t)
            self.reason = reason
        qd = self.modes.step(q, qvel, k, t)
        mode = self.mode
        if mode == "joints":
            self._check_joints(q, t)
        elif mode in self._paths and t >= self._paths[mode].t_end:
            self._check_goal(self._paths[mode], t)
        return qd

    # -- modes ----------------------------------------------------------------------------

    def enter(self, mode: str, reason: str) -> None:
        """Enter ``mode`` (its controller activated) and record why."""
        self.reason = reason
        self.modes.activate(mode, self._q_now, self._t_now, self.last)
        self.log.event(mode, reason)

    def start_hold(self, q: np.ndarray, t: float, keep_mode: bool = False) -> None:
        """Hold where the arm is: ``hold``, or (``keep_mode``) ``overrun``'s hold."""
        self._hold_started = True
        name = Mode.OVERRUN if keep_mode else Mode.HOLD
        self.modes.controllers[name].aim(None)
        self.modes.activate(name, q, t, self.last)
        if not keep_mode:
            self.reason = ""

    def start_joints(
        self, q: np.ndarray, t: float, goal: np.ndarray, duration: float | None
    ) -> None:
        if duration is None:  # at half the velocity limits
            v = np.where(np.isfinite(self.robot.v_max), self.robot.v_max, 1.0)
            duration = max(float(np.max(np.abs(goal - q) / (0.5 * v))) * 15 / 8, 0.2)
        self._joints.aim(goal, duration)
        self.modes.activate(Mode.JOINTS, q, t, self.last)
        self.reason = ""

    def _check_joints(self, q: np.ndarray, t: float) -> None:
        jm = self._joints
        if t < jm.end or jm.jtc.target is None:
            return
        err = float(np.max(np.abs(jm.jtc.target - q)))
        if err < JOINT_TOL or t > jm.end + self.goal_timeout:
            if self.pending_ref is not None:  # a task's approach: now its path
                ref, self.pending_ref = self.pending_ref, None
                self.track(ref, q, round(t / self.dt), t, "task")
                return
            if err < JOINT_TOL:
                self.log.end("reached", error=(err, 0.0))
            else:
                self.log.end("failed", f"not reached: max joint error {err:.3g} rad")
            jm.jtc.target = jm.jtc.target.copy()  # keeps holding the goal

    def track(self, ref: Reference, q: np.ndarray, k: int, t: float, mode: str) -> None:
        self._paths[mode].track(ref, k, t)
        self.begin_ik(q, t, mode)

    def begin_ik(self, q: np.ndarray, t: float, mode: str) -> None:
        self.ik.begin(self.last, t, reset=self.mode not in IK_MODES)
        self.reason = ""
        self.modes.activate(mode, q, t, self.last)

    def _check_goal(self, path: PathMode, t: float) -> None:
        g, sample = self.log.goal, path.sample
        if g is None or g.status != "active" or sample is None:
            return
        # Where the law left the frame (at this step's q), on the rows its task keeps.
        e_pos, e_ori = self.controller.goal_error(sample)
        ended = pose_outcome(self.mode, e_pos, e_ori, t - path.t_end, self.goal_timeout)
        if ended is not None:
            self.log.end(ended[0], ended[1], (e_pos, e_ori))

    def _guard(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Within the velocity limits, never across a position limit in one step."""
        r, out = self.robot, self.last
        if not guard_command(q, qd, r.q_min, r.q_max, r.v_max, self.dt, out):
            self.enter("estop", "non-finite command")  # never a NaN command: zero
        return out
