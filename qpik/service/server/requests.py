"""The goal requests' checks in the service process: each request that moves the arm is
checked on a robot model of its own (IK reachability from the last recorded joints, the
joint limits, a configure that can be built), numbered, and posted to the loop as a typed
message (:mod:`qpik.service.wire.messages`). A refused request changes nothing."""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from qpik.errors import QpikError, StartError
from qpik.model.robot import Robot
from qpik.model.rotations import eul2quat, quat_angle
from qpik.reference import Reference, waypoint_reference
from qpik.run.switching import CONTROLLER_KINDS
from qpik.service.spec import ServiceSpec, build_controller
from qpik.service.wire import api, messages
from qpik.service.wire.goals import ORI_TOL, POSE_TOL, Goal

__all__ = ["PLAN_SHARE", "GoalChecks"]

#: The share of a joint's velocity limit a timed goal may plan to use: the rest is the
#: feedback's, which corrects on the way (a plan at the limit itself lags and fails).
PLAN_SHARE = 0.9


def _peak(profile: str) -> float:
    """A velocity profile's peak ``ds/du`` (quintic 1.875, triangular 2)."""
    from qpik.reference.profiles import PROFILES

    return float(np.max(PROFILES[profile](np.linspace(0.0, 1.0, 2001))[1]))


class GoalChecks:
    """The goal requests (move, joints, task, servo, switch, configure), checked and posted.

    Args:
        spec: The service file. checker: The request threads' own robot (never the loop's).
        post: Hands a message to the loop (a twist of a stream: no reply waits for it).
        latest: The last recorded step's joints and mode. ask: Hands a message to the loop
            and returns its :class:`~qpik.service.wire.messages.Outcome` (raising its
            refusal), so that the reply says what the loop did.
    """

    def __init__(
        self,
        spec: ServiceSpec,
        checker: Robot,
        post: Callable[[messages.Request], None],
        latest: Callable[[], tuple[np.ndarray, str]],
        ask: Callable[[messages.Request, str], messages.Outcome],
    ) -> None:
        self.spec = spec
        self.dt = spec.dt
        self.checker = checker
        self.post, self.latest, self.ask = post, latest, ask
        self._check_lock = threading.Lock()  # one request at a time on the checker
        self._goal_ids = 0
        self._data = spec.data  # the task fields configure edits (a copy per request)
        #: [rad/s^2] what the joints can accelerate at: the model's limits (a Franka's
        #: capped as its plant sends them, qpik.run.franka_limits; none: unbounded).
        a = np.where(np.isfinite(checker.a_max), checker.a_max, np.inf)
        rc = spec.task.robot
        if rc.interface == "franka":
            from qpik.run.franka_limits import acceleration_cap, lost_default

            lost = lost_default(rc.lost_command, rc.realtime)
            a = acceleration_cap(a, checker.j_max, spec.dt, lost)
        self._accel_limit = a

    def new_goal(self, kind: str) -> Goal:
        with self._check_lock:
            self._goal_ids += 1
            return Goal(self._goal_ids, kind)

    def servo(self, msg: api.TwistCommand) -> dict:
        twist = np.array([*msg.linear, *msg.angular])
        self.frame_of(msg.frame_task, "servo.frame_task")
        self.post(messages.Twist(twist, msg.frame, msg.stamp, msg.frame_task))
        return {"ok": True}

    def timed(
        self, field: str, dq: np.ndarray, duration: float | None, peak: float, retime: bool
    ) -> float | None:
        """The duration [s] a goal moving the joints by ``dq`` [rad] along a profile of peak
        ``ds/du`` may take: ``duration``, or the shortest that keeps every joint within
        :data:`PLAN_SHARE` of its velocity limit where it is shorter and ``retime`` (or
        no duration was asked for: None stays None unless stretched).

        Raises:
            QpikError: ``duration`` too short without ``retime``, naming the joint.
        """
        r = self.checker
        v = np.where(np.isfinite(r.v_max), r.v_max, np.inf)
        a = self._accel_limit
        need_v = peak * np.abs(dq) / (PLAN_SHARE * v)
        # A quintic's acceleration peaks at 5.77 d / T^2 (the other profiles' less).
        need_a = np.sqrt(5.774 * np.abs(dq) / (PLAN_SHARE * a))
        need = np.maximum(need_v, need_a)
        i = int(np.argmax(need))
        shortest = float(need[i])
        if duration is None or duration >= shortest:
            return duration
        if not retime:
            which = (
                f"velocity limit {r.v_max[i]:g} rad/s"
                if need_v[i] >= need_a[i]
                else f"acceleration limit {a[i]:g} rad/s^2"
            )
            raise QpikError(
                f"{field}.duration: {duration:g} s is too short: {r.joint_names[i]} must move "
                f"{abs(dq[i]):.3g} rad, which takes at least {shortest:.3g} s at "
                f"{PLAN_SHARE:.0%} of its {which} (give a longer duration, none, or retime: "
                "true)"
            )
        return shortest

    def jog(self, msg: api.JointJogCommand) -> dict:
        """A joint jog of a stream: the named joints' velocities, the others at 0."""
        r = self.checker
        unknown = [j for j in msg.joints if j not in r.joint_names]
        if unknown:
            raise QpikError(
                f"jog.joints: no joint {unknown[0]!r} (the robot's: {', '.join(r.joint_names)})"
            )
        v = np.zeros(r.n)
        for name, value in zip(msg.joints, msg.velocities, strict=True):
            v[r.joint_names.index(name)] = value
        self.post(messages.Jog(v))
        return {"ok": True}

    def frame_of(self, task: str | None, field: str) -> Any:
        """The frame a request moves: the tool's (None, or the task on the path), or a
        stack's frame task's frame (on the checking robot).

        Raises:
            QpikError: Not a frame task of the service's stack, naming those it has.
        """
        frames = self.spec.frame_tasks  # (built on the checker by spec.check)
        if task is None or task == self.spec.path_task:
            return self.checker
        if task not in frames:
            names = ", ".join(frames) or "none: the service runs one task"
            raise QpikError(f"{field}: no frame task {task!r} (the frame tasks: {names})")
        return frames[task]

    def move(self, msg: api.PoseGoal) -> dict:
        q, _ = self.latest()
        with self._check_lock:
            r = self.checker
            frame = self.frame_of(msg.frame_task, "move.frame_task")
            r.update(q)
            p0, quat0 = frame.position.copy(), frame.quat()  # copies: the IK below moves r
            if msg.quat is not None:
                quat = np.asarray(msg.quat, dtype=float)
                quat /= np.linalg.norm(quat)
            elif msg.euler_zyx is not None:
                quat = eul2quat(np.asarray(msg.euler_zyx, dtype=float))
            else:
                quat = quat0
            p1 = np.asarray(msg.position, dtype=float)
            q_goal = None
            if frame is r:  # (another frame's goal is reached as far as its level allows)
                q_goal = self.reachable(p1, quat, q, "move")
        dist = float(np.linalg.norm(p1 - p0))
        angle = float(quat_angle(quat, quat0))
        duration: float | None = msg.duration or max(
            dist / msg.speed, angle / msg.angular_speed, 0.1
        )
        if q_goal is not None:  # the joints' way to the IK goal, at their velocity limits
            duration = self.timed(
                "move",
                q_goal - q,
                duration,
                _peak(msg.profile),
                msg.retime or msg.duration is None,
            )
        assert duration is not None
        if duration / self.dt > 1e6:
            raise QpikError(f"move.duration: {duration:g} s is over 1e6 control steps")
        ref = waypoint_reference(
            np.array([p0, p1]), np.array([quat0, quat]), np.array([duration]), self.dt, msg.profile
        )
        goal = self.new_goal("move")
        task = None if frame is r else msg.frame_task
        done = self.ask(messages.PoseGoal(goal.id, _arrays(ref), task), "move")
        return {"ok": True, "goal": goal.id, "duration": duration, "mode": done.mode}

    def reachable(self, p: np.ndarray, quat: np.ndarray, q: np.ndarray, field: str) -> np.ndarray:
        from qpik.run.start import solve_pose

        try:
            return solve_pose(self.checker, p, quat, q, tol=1e-8, max_iter=200, retries=0)
        except StartError as exc:
            why = "outside the joint limits" if "limit" in str(exc) else "out of reach"
            raise QpikError(
                f"{field}: the pose {np.round(p, 4).tolist()} is {why} from the current "
                "configuration"
            ) from None

    def joints(self, msg: api.JointGoal) -> dict:
        r = self.checker
        if len(msg.q) != r.n:
            raise QpikError(
                f"joints.q: needs {r.n} values, one per joint of {r.name}, got {len(msg.q)}"
            )
        q = np.asarray(msg.q, dtype=float)
        bad = r.outside_limits(q)
        if bad:
            raise QpikError(f"joints.q: {bad}")
        now, _ = self.latest()
        duration = self.timed("joints", q - now, msg.duration, _peak("quintic"), msg.retime)
        goal = self.new_goal("joints")
        done = self.ask(messages.JointGoal(goal.id, q, duration), "joints")
        return {"ok": True, "goal": goal.id, "duration": duration, "mode": done.mode}

    def task(self, msg: api.TaskRequest) -> dict:
        # Only the reference is built here (numpy): a whole task (a robot, a controller)
        # would hold the interpreter long enough to delay the loop.
        from qpik.build import build_reference
        from qpik.config import parse_task_config, read_task_dict
        from qpik.paths import resolve_task

        source = msg.task
        if isinstance(source, str):
            if "/" in source or source.startswith("."):
                raise QpikError(
                    "task.task: a shipped task's name or the task's content, not a path"
                )
            source = read_task_dict(resolve_task(source))
        cfg = parse_task_config(source, "task")
        mine = self.spec.task.robot
        if cfg.robot.model != mine.model or cfg.robot.base != mine.base:
            raise QpikError(
                f"task.robot: the task's robot ({cfg.robot.model}, base "
                f"{cfg.robot.base.position}) is not the service's ({mine.model}, base "
                f"{mine.base.position})"
            )
        ref = _resampled(build_reference(cfg), self.dt)
        q, _ = self.latest()
        with self._check_lock:
            r = self.checker
            frame = self.frame_of(msg.frame_task, "task.frame_task")
            r.update(q)
            d = float(np.linalg.norm(ref.position[0] - frame.position))
            near = d < POSE_TOL and float(quat_angle(ref.quat[0], frame.quat())) < ORI_TOL
            if not near and frame is not r:  # the approach is a tool IK: none for a frame
                raise QpikError(
                    f"task.frame_task: the path starts {d * 1e3:.3g} mm (or its orientation "
                    f"off) from {msg.frame_task}'s frame; move it there first"
                )
            q_start = None if near else self.reachable(ref.position[0], ref.quat[0], q, "task")
        goal = self.new_goal("task")
        task = None if frame is r else msg.frame_task
        done = self.ask(messages.TaskGoal(goal.id, _arrays(ref), q_start, task), "task")
        return {
            "ok": True,
            "goal": goal.id,
            "duration": (len(ref) - 1) * self.dt,
            "approach": not near,
            "mode": done.mode,
        }

    def switch(self, msg: api.SwitchRequestMsg) -> dict:
        known = CONTROLLER_KINDS
        unknown = [n for n in (*msg.start, *msg.stop) if n not in known]
        if unknown and msg.strictness == "strict":
            raise QpikError(
                f"switch: unknown controller(s) {', '.join(unknown)} (the service has "
                f"{', '.join(known)}): nothing switched"
            )
        if len([n for n in msg.start if n in known]) > 1:
            raise QpikError("switch.start: one controller at a time (each claims every joint)")
        start = tuple(n for n in msg.start if n in known)
        stop = tuple(n for n in msg.stop if n in known)
        done = self.ask(messages.Switch(start, stop), "switch")
        reply: dict[str, Any] = {"ok": True, "mode": done.mode}
        if unknown:
            reply["skipped"] = unknown
        return reply

    def configure(self, msg: api.ConfigureRequest) -> dict:
        import copy

        from qpik.config import ServiceTaskConfig, change_resolver, parse_task_config, set_dotted

        data = copy.deepcopy(self._data)
        if msg.resolver and "name" in msg.resolver:  # the old resolver's own fields go
            change_resolver(data, msg.resolver["name"])
        for part in ("law", "resolver"):
            change = getattr(msg, part)
            if change:
                node = data.setdefault(part, {})
                if not isinstance(node, dict):
                    node = data[part] = {}
                node.update(change)
        for name, fields in (msg.tasks or {}).items():  # a stack's task, by name
            if not data.get("tasks"):
                raise QpikError("configure.tasks: the service runs one task (no tasks: list)")
            for field, value in fields.items():
                set_dotted(data, f"tasks.{name}.{field}", value, "the service's tasks")
        task = parse_task_config(data, "configure", ServiceTaskConfig)
        if task.law.mask != self.spec.task.law.mask:
            raise QpikError("configure.law.mask: the task rows are fixed while the service runs")
        with self._check_lock:  # built here to refuse what cannot be built (a solver)
            controller = build_controller(task, self.checker, self.dt)
        done = self.ask(messages.Configure(task, msg.bumpless), "configure")  # it is parsed
        self._data = data
        return {
            "ok": True,
            "law": controller.law.name,
            "resolver": controller.resolver.name,
            "mode": done.mode,
        }


def _arrays(ref: Reference) -> tuple:
    """A reference as the arrays the loop rebuilds it from."""
    return (ref.position, ref.quat, ref.linear_velocity, ref.angular_velocity)


def _resampled(ref: Reference, dt: float) -> Reference:
    """``ref`` at the service's period (its path evaluated every ``dt``)."""
    if abs(ref.dt - dt) <= 1e-12 * dt:
        return ref
    if ref.path is None:
        raise QpikError(f"task.reference: its dt {ref.dt:g} s is not the service's {dt:g} s")
    steps = math.floor(ref.path.duration / dt + 1e-9) + 1
    if steps > 1_000_000:
        raise QpikError("task.reference: over 1e6 control steps at the service's rate")
    tau = np.arange(steps) * dt
    p, q, v, w = ref.path.evaluate(tau)
    return Reference(dt, p, q, v, w, path=ref.path)
