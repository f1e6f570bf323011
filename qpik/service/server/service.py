"""The controller service: the stepper run online at a fixed period, requests over Zenoh.

Two processes:

* **the loop process** (:mod:`qpik.service.loop.process`) owns the stepper, the plant and the
  controller and does nothing else: absolute deadlines, a step per period, every step
  recorded into a shared-memory ring (:mod:`qpik.service.wire.ring`).
* **this process** holds the Zenoh session. Zenoh's callback threads validate each
  request (pydantic, then the checks that need kinematics: IK reachability, limits, on a
  robot model of their own, at the last recorded joints) and hand it to the loop as a
  frame on a pipe; the loop applies it at its next step boundary. A bad request gets ``{"ok": false, "error": ...}`` and changes nothing. A
  publisher thread formats the ring's rows into the state stream and the recording.

No transport call, callback, telemetry publication or file write runs in the loop's
interpreter, so none of them can delay a step.
"""

from __future__ import annotations

import contextlib
import math
import os
import pickle
import subprocess
import threading
import time
from typing import Any, NamedTuple

import numpy as np

from qpik.errors import ConfigError, QpikError, StartError
from qpik.model.rotations import eul2quat, quat_angle
from qpik.reference import Reference, waypoint_reference
from qpik.run.switching import CONTROLLER_KINDS
from qpik.service.loop.driver import LATCHED, ORI_TOL, POSE_TOL, Goal
from qpik.service.server.publisher import MODES, Channel, Publisher, StateFormatter
from qpik.service.spec import ServiceSpec, build_controller
from qpik.service.wire import api, messages
from qpik.service.wire.ring import StepRing
from qpik.service.wire.transport import ServiceUnavailable, dumps, key, open_session

__all__ = ["Service", "ServiceUnavailable", "find_services"]

#: [s] how long the loop process may take to build its robot and controller.
#: The requests without a payload, by kind.
_PLAIN = {
    "hold": messages.Hold, "stop": messages.Stop, "estop": messages.EStop,
    "resume": messages.Resume,
}  # fmt: skip
START_TIMEOUT = 180.0  # [s] for the loop process (and a remote robot's bridge, 120 s of it)


class Service:
    """A controller service (see the module docstring): :meth:`start`, then
    :meth:`shutdown`.

    Args:
        spec: The validated service file.
    """

    def __init__(self, spec: ServiceSpec, prestarted: Any = None) -> None:
        #: A :class:`~qpik.service.server.prestart.LoopStart` begun before the controller loaded
        #: (``qpik serve`` starts one first), or None: the loop process starts in start().
        self.prestarted = prestarted
        self.spec = spec
        self.cfg = spec.service
        self.name = self.cfg.name
        self.dt = spec.dt
        self.checker = spec.robot()  # the request threads' own robot
        self.q0 = spec.start(self.checker)  # refuses a bad start before any process starts
        spec.check(self.checker)  # and what the loop process would refuse
        self._check_lock = threading.Lock()
        self._post_lock = threading.Lock()
        self._goal_ids = 0
        self._data = spec.data  # the task fields configure edits (a copy per request)
        if self.cfg.record:
            from qpik.service.server.recording import check_folder

            check_folder(self.cfg.record)
        self.ring = StepRing(self.checker.n)
        self.ring.rows[:, self.ring.cols["mode"][0]] = 0
        self._formatter = StateFormatter(
            self.ring, self.name, spec.task.robot.interface in ("remote", "franka")
        )
        self._session = None
        self._latency_fd: int | None = None  # service.low_latency: the PM QoS request
        self._loop_proc: subprocess.Popen | None = None
        self._publisher_thread: Publisher | None = None
        self._stopping = False
        self._gripper: Any = None  # a Franka's hand (qpik.service.robot.gripper.GripperLink)
        self._gripper_error = "the service's robot has no gripper (robot.interface franka)"

    # -- set-up ---------------------------------------------------------------------------

    def start(self) -> None:
        """Open the Zenoh session, refuse to start beside a service of the same name,
        start the loop process, declare the requests and the state stream.

        Raises:
            TransportError: Zenoh cannot listen or connect as configured.
            ConfigError: A service of this name is already running, or the loop process
                cannot build what the file describes.
        """
        cfg = self.cfg
        auth = cfg.auth
        try:
            if cfg.rerun != "off":
                from qpik.service.server.live import check_viewer

                check_viewer(cfg.rerun)  # before anything opens
            if cfg.low_latency:
                self._latency_fd = hold_cpu_latency(0)
            if cfg.cpu is not None:
                _keep_off(cfg.cpu)  # before Zenoh starts its threads: they inherit the mask
            self._session = session = open_session(
                cfg.listen,
                cfg.connect,
                cfg.zenoh_config,
                auth.user if auth else None,
                auth.password if auth else None,
                require_auth=auth is not None,
            )
        except QpikError:
            self.ring.close()  # nothing left in /dev/shm
            self._release_latency()
            raise
        try:
            time.sleep(0.3 if cfg.connect else 0.0)  # let the links come up
            for reply in session.liveliness().get(key(self.name, "alive"), timeout=1.0):
                if reply.ok is not None:
                    raise ConfigError(
                        f"service.name: a service named {self.name!r} is already running "
                        "(qpik client list shows the running services)"
                    )
            self._state_pub = session.declare_publisher(key(self.name, "state"))
            self._start_loop()
            self._connect_gripper()
            self._token = session.liveliness().declare_token(key(self.name, "alive"))
            self._queryable = session.declare_queryable(
                key(self.name, "request", "*"), self._on_query
            )
        except BaseException:
            self._kill_loop()
            session.close()
            self._session = None
            self.ring.close()
            self._release_latency()
            raise

    def _start_loop(self) -> None:
        """The loop process (the one started early, :attr:`prestarted`, if given), and the
        publisher thread reading what it writes."""
        from qpik.service.server.prestart import LoopStart

        start = self.prestarted if self.prestarted is not None else LoopStart()
        self._loop_proc, w1, r2 = start.take()
        self._requests, events = Channel(None, w1), Channel(r2, None)
        host = (
            self.cfg.listen[0].split("/", 1)[1].rsplit(":", 1)[0]
            if self.cfg.listen
            else "127.0.0.1"
        )
        proto = self.cfg.listen[0].split("/", 1)[0] if self.cfg.listen else "tcp"
        self._requests.send_bytes(
            pickle.dumps(
                {
                    "n": self.checker.n,
                    "size": self.ring.size,
                    "ring": self.ring.name,
                    "data": {**self.spec.data, "service": self.cfg.model_dump()},
                    "base_dir": None if self.spec.base_dir is None else str(self.spec.base_dir),
                    "listen": [f"{proto}/{host}:0"],
                    "service_endpoints": list(self.cfg.listen),
                }
            )
        )
        recorder = None
        if self.cfg.record:
            from qpik.service.server.recording import RowRecorder

            recorder = RowRecorder(
                self.cfg.record, {**self.spec.data, "service": {"name": self.name}},
                self.spec.base_dir, self.ring, self.dt,
                controller_of=self._formatter.controller_of,
                pairs=lambda: (self._formatter.pairs, self._formatter.minimum_distance),
            )  # fmt: skip
        hz = self.cfg.telemetry_hz
        assert hz is not None  # the spec sets it (qpik.service.spec)
        every = max(1, round(1.0 / (hz * self.dt)))
        live = None
        if self.cfg.rerun != "off":
            from qpik.service.server.live import LiveRerun

            try:
                live = LiveRerun(
                    self.cfg.rerun, self.spec.robot(), self.name, self.cfg.rerun_web_port
                )
            except Exception as exc:
                raise ConfigError(f"service.rerun: {str(exc).splitlines()[0]}") from None
            self.viewer = live.where
        proc = self._loop_proc
        self._publisher_thread = pub = Publisher(
            self.ring, self._formatter, events, every, self._state_pub.put, recorder,
            alive=lambda: proc.poll() is None, live=live,
        )  # fmt: skip
        pub.start()
        if not pub.ready.wait(START_TIMEOUT) or pub.error:
            raise ConfigError(
                pub.error
                or f"the service's loop process did not start: timed out after {START_TIMEOUT:g} s"
            )
        self.ring.unlink()  # both processes have it mapped: no name left behind

    def _post(self, msg: messages.Request) -> None:
        """Hand a validated request to the loop (one frame on its pipe)."""
        with self._post_lock:
            self._requests.send_bytes(pickle.dumps(msg))

    def _latest(self) -> tuple[np.ndarray, str]:
        """The last recorded step's true joints and mode."""
        head = int(self.ring.get("head"))
        if head < 0:
            return self.q0.copy(), "hold"
        row = self.ring.rows[head % self.ring.size]
        a, b = self.ring.cols["q"]
        return row[a:b].copy(), MODES[int(row[self.ring.cols["mode"][0]])]

    def where(self) -> str:
        """One line: where the service listens and its key prefix."""
        listen = ", ".join(self.cfg.listen) or "no endpoint"
        viewer = f", Rerun web viewer {self.viewer}" if getattr(self, "viewer", "") else ""
        return (
            f"qpik service {self.name!r} listening on {listen}, keys qpik/{self.name}/**, "
            f"{1 / self.dt:g} Hz{viewer}"
        )

    @property
    def running(self) -> bool:
        """Whether the loop process still runs."""
        return self._loop_proc is not None and self._loop_proc.poll() is None

    @property
    def failed(self) -> str | None:
        """Why the loop stopped on its own, if it did."""
        pub = self._publisher_thread
        return None if pub is None else pub.summary.get("failed")

    def shutdown(self, timeout: float = 60.0) -> bool:
        """Decelerate to rest within the limits, publish the final state, write the
        recording, close. Returns whether the arm came to rest."""
        self._stopping = True
        proc = self._loop_proc
        if proc is not None and proc.poll() is None:
            with contextlib.suppress(OSError):
                self._post(messages.Shutdown())
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self._kill_loop()
        pub = self._publisher_thread
        if pub is not None:
            pub.join(timeout=30.0)
        if self._gripper is not None:
            self._gripper.close()
            self._gripper = None
        at_rest = bool(pub is not None and pub.summary.get("at_rest"))
        if self._session is not None:
            self._session.close()
            self._session = None
        self.ring.close()
        self._release_latency()
        return at_rest

    def _release_latency(self) -> None:
        """Let the CPUs sleep again (``service.low_latency``)."""
        fd, self._latency_fd = self._latency_fd, None
        if fd is not None:
            with contextlib.suppress(OSError):
                os.close(fd)

    def _kill_loop(self) -> None:
        p = self._loop_proc
        if p is not None and p.poll() is None:
            p.kill()
            p.wait(timeout=10)

    @property
    def recording_error(self) -> str | None:
        """Why the recording stopped early (it could not write its files), if it did."""
        pub = self._publisher_thread
        return None if pub is None or pub.recorder is None else pub.recorder.error

    def summary(self) -> dict:
        """What the loop reported at its end (empty while it runs)."""
        pub = self._publisher_thread
        return {} if pub is None else dict(pub.summary)

    # -- requests -------------------------------------------------------------------------

    def _on_query(self, query) -> None:
        kind = str(query.key_expr).rsplit("/", 1)[-1]
        payload = query.payload.to_bytes() if query.payload is not None else b""
        try:
            reply = self.handle(kind, payload)
        except QpikError as exc:
            reply = {"ok": False, "error": str(exc).splitlines()[0]}
        except Exception as exc:  # a bug must not take the service down
            reply = {"ok": False, "error": f"{kind}: internal error: {type(exc).__name__}: {exc}"}
        body = reply.data if isinstance(reply, RawReply) else dumps(reply)
        with contextlib.suppress(Exception):  # the querier may be gone
            query.reply(query.key_expr, body)

    def handle(self, kind: str, payload: bytes) -> dict | RawReply:
        """Validate one request and hand it to the loop; the reply.

        Raises:
            QpikError: The request is refused (the message names the field or cause).
        """
        polled = kind == "status" and payload in (b"", b"{}")  # nothing to validate
        msg = None if polled else api.parse_request(kind, payload)
        if kind == "status":
            pub = self._publisher_thread
            assert pub is not None  # requests are served once the service has started
            if pub.latest is None:
                pub.got_state.wait(2.0)
            if pub.latest is None:
                raise QpikError("status: no state yet (the service is starting)")
            return RawReply(b'{"ok":true,"state":' + pub.latest + b"}")
        if self._stopping:
            raise QpikError(f"{kind}: the service is shutting down")
        _, mode = self._latest()
        if mode in LATCHED and kind not in ("resume", "estop"):
            reason = self._formatter.reason  # may not have come yet, the mode just changed
            why = f" ({reason})" if reason else ""
            raise QpikError(f"{kind}: refused during {mode}{why}: send resume first")
        if kind in _PLAIN:
            self._post(_PLAIN[kind]())
            return {"ok": True}
        handler = getattr(self, f"_request_{kind}")
        return handler(msg)

    def _connect_gripper(self) -> None:
        """A Franka's hand, when it answers (an arm without one runs on: the gripper
        requests then say why)."""
        rc = self.spec.task.robot
        if rc.interface != "franka":
            return
        from qpik.service.robot.gripper import GripperLink

        assert rc.address is not None  # the schema asks for it with interface franka
        try:
            self._gripper = GripperLink(rc.address)
        except QpikError as exc:
            self._gripper_error = str(exc)
            return
        self._formatter.gripper = self._gripper.state

    def _request_gripper(self, msg: api.GripperRequest) -> dict:
        hand = self._gripper
        if hand is None:
            raise QpikError(f"gripper: {self._gripper_error}")
        done = hand.command(
            msg.action, width=msg.width, speed=msg.speed, force=msg.force,
            epsilon_inner=msg.epsilon_inner, epsilon_outer=msg.epsilon_outer,
        )  # fmt: skip
        if not msg.wait:
            return {"ok": True}
        try:
            result = done.result(timeout=msg.timeout)
        except TimeoutError:
            raise QpikError(f"gripper {msg.action}: not done within {msg.timeout:g} s") from None
        if result.get("error"):
            raise QpikError(f"gripper {msg.action}: {result['error']}")
        return {"ok": True, "result": bool(result["ok"])}

    def _new_goal(self, kind: str) -> Goal:
        with self._check_lock:
            self._goal_ids += 1
            return Goal(self._goal_ids, kind)

    def _request_servo(self, msg: api.TwistCommand) -> dict:
        twist = np.array([*msg.linear, *msg.angular])
        self._post(messages.Twist(twist, msg.frame, msg.stamp))
        return {"ok": True}

    def _request_move(self, msg: api.PoseGoal) -> dict:
        q, _ = self._latest()
        with self._check_lock:
            r = self.checker
            r.update(q)
            p0, quat0 = r.position.copy(), r.quat()  # copies: the IK below moves r
            if msg.quat is not None:
                quat = np.asarray(msg.quat, dtype=float)
                quat /= np.linalg.norm(quat)
            elif msg.euler_zyx is not None:
                quat = eul2quat(np.asarray(msg.euler_zyx, dtype=float))
            else:
                quat = quat0
            p1 = np.asarray(msg.position, dtype=float)
            self._reachable(p1, quat, q, "move")
        dist = float(np.linalg.norm(p1 - p0))
        angle = float(quat_angle(quat, quat0))
        duration = msg.duration or max(dist / msg.speed, angle / msg.angular_speed, 0.1)
        if duration / self.dt > 1e6:
            raise QpikError(f"move.duration: {duration:g} s is over 1e6 control steps")
        ref = waypoint_reference(
            np.array([p0, p1]), np.array([quat0, quat]), np.array([duration]), self.dt, msg.profile
        )
        goal = self._new_goal("move")
        self._post(messages.PoseGoal(goal.id, _arrays(ref)))
        return {"ok": True, "goal": goal.id, "duration": duration}

    def _reachable(self, p: np.ndarray, quat: np.ndarray, q: np.ndarray, field: str) -> np.ndarray:
        from qpik.run.start import solve_pose

        try:
            return solve_pose(self.checker, p, quat, q, tol=1e-8, max_iter=200, retries=0)
        except StartError as exc:
            why = "outside the joint limits" if "limit" in str(exc) else "out of reach"
            raise QpikError(
                f"{field}: the pose {np.round(p, 4).tolist()} is {why} from the current "
                "configuration"
            ) from None

    def _request_joints(self, msg: api.JointGoal) -> dict:
        r = self.checker
        if len(msg.q) != r.n:
            raise QpikError(
                f"joints.q: needs {r.n} values, one per joint of {r.name}, got {len(msg.q)}"
            )
        q = np.asarray(msg.q, dtype=float)
        bad = r.outside_limits(q)
        if bad:
            raise QpikError(f"joints.q: {bad}")
        goal = self._new_goal("joints")
        self._post(messages.JointGoal(goal.id, q, msg.duration))
        return {"ok": True, "goal": goal.id}

    def _request_task(self, msg: api.TaskRequest) -> dict:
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
        q, _ = self._latest()
        with self._check_lock:
            r = self.checker
            r.update(q)
            near = (
                float(np.linalg.norm(ref.position[0] - r.position)) < POSE_TOL
                and float(quat_angle(ref.quat[0], r.quat())) < ORI_TOL
            )
            q_start = None if near else self._reachable(ref.position[0], ref.quat[0], q, "task")
        goal = self._new_goal("task")
        self._post(messages.TaskGoal(goal.id, _arrays(ref), q_start))
        return {
            "ok": True,
            "goal": goal.id,
            "duration": (len(ref) - 1) * self.dt,
            "approach": not near,
        }

    def _request_switch(self, msg: api.SwitchRequestMsg) -> dict:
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
        self._post(messages.Switch(start, stop))
        reply: dict[str, Any] = {"ok": True}
        if unknown:
            reply["skipped"] = unknown
        return reply

    def _request_configure(self, msg: api.ConfigureRequest) -> dict:
        import copy

        from qpik.config import change_resolver, parse_task_config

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
        if not self.spec.has_reference:
            data["reference"] = self.spec.task.reference.model_dump()
        task = parse_task_config(data, "configure")
        if task.law.mask != self.spec.task.law.mask:
            raise QpikError("configure.law.mask: the task rows are fixed while the service runs")
        with self._check_lock:  # built here to refuse what cannot be built (a solver)
            controller = build_controller(task, self.checker, self.dt)
        self._post(messages.Configure(task, msg.bumpless))  # the loop gets it parsed
        if not self.spec.has_reference:
            data = {k: v for k, v in data.items() if k != "reference"}
        self._data = data
        return {"ok": True, "law": controller.law.name, "resolver": controller.resolver.name}


#: The Linux PM QoS device: while a process holds it open with a value written, no CPU
#: enters an idle state whose exit takes longer than that many microseconds.
CPU_LATENCY_DEVICE = "/dev/cpu_dma_latency"


def hold_cpu_latency(us: int = 0) -> int:
    """Ask Linux to keep every CPU's wake-up latency at most ``us`` microseconds (0: idle
    CPUs poll) for as long as the returned descriptor stays open (``service.low_latency``).

    Raises:
        ConfigError: The device is missing or not writable here (one line, naming the
            field and what to do).
    """
    import struct

    try:
        fd = os.open(CPU_LATENCY_DEVICE, os.O_WRONLY)
    except OSError as exc:
        raise ConfigError(
            f"service.low_latency: cannot open {CPU_LATENCY_DEVICE} ({exc.strerror}): run as "
            "root or grant write access to it, or leave low_latency off"
        ) from None
    try:
        os.write(fd, struct.pack("i", int(us)))
    except OSError as exc:
        os.close(fd)
        raise ConfigError(
            f"service.low_latency: cannot write {CPU_LATENCY_DEVICE} ({exc.strerror})"
        ) from None
    return fd


def _keep_off(cpu: int) -> None:
    """Keep every thread of this process (Zenoh's, the requests', the state stream's) and
    those it starts later, the loop process among them until it pins itself, off CPU
    ``cpu``, which the loop process takes (``service.cpu``).

    Raises:
        ConfigError: This machine has no CPU ``cpu``.
    """
    if not hasattr(os, "sched_setaffinity"):
        return
    count = os.cpu_count() or 1
    if not 0 <= cpu < count:
        raise ConfigError(f"service.cpu: this machine has CPUs 0 to {count - 1}")
    others = set(range(count)) - {cpu}
    if not others:
        return
    tids = os.listdir("/proc/self/task") if os.path.isdir("/proc/self/task") else ["0"]
    for tid in tids:
        with contextlib.suppress(OSError):  # a thread that ended meanwhile
            os.sched_setaffinity(int(tid), others)


class RawReply(NamedTuple):
    """A reply already encoded (the status reply embeds the latest state's JSON)."""

    data: bytes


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


def find_services(session, timeout: float = 1.0) -> list[str]:
    """The names of the services this session can reach (their liveliness tokens)."""
    names = []
    for reply in session.liveliness().get("qpik/*/alive", timeout=timeout):
        if reply.ok is not None:
            names.append(str(reply.ok.key_expr).split("/")[1])
    return sorted(set(names))
