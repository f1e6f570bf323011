"""The controller service: the stepper run online at a fixed period, requests over Zenoh.

Threads:

* **the loop** (one thread owns the stepper, the plant and the controller): absolute
  deadlines ``t_k = t_0 + k T``, sleeping to just before each one and spinning the rest;
  a step that starts more than ``T / 10`` after its deadline is *late*, one that ends
  after the next deadline an *overrun*; a loop more than a period behind skips the
  missed deadlines (counted) instead of running steps back to back. ``max_overruns`` in
  a row: hold, report ``overrun``.
* **Zenoh's callbacks** validate each request (pydantic, then the checks that need the
  robot: IK reachability, limits, on a second :class:`~qpik.model.robot.Robot` of their
  own) and hand it to the driver's queue; the loop applies it at its next step boundary.
  A bad request gets ``{"ok": false, "error": ...}`` and changes nothing.
* **telemetry**: the loop leaves a snapshot every ``1 / telemetry_hz``; this thread
  computes the pose and errors from it and publishes it. The loop never waits on it, on
  the network or on the recorder.
"""

from __future__ import annotations

import contextlib
import math
import sys
import threading
import time
from collections import deque
from typing import Any, NamedTuple

import numpy as np

from qpik.errors import ConfigError, QpikError, StartError
from qpik.model.rotations import eul2quat, quat_angle
from qpik.reference import Reference, waypoint_reference
from qpik.run.stepper import Stepper
from qpik.service import api
from qpik.service.driver import LATCHED, ORI_TOL, POSE_TOL, Goal, ServiceDriver
from qpik.service.publisher import GOAL_STATUS, MODES
from qpik.service.ring import HEADER, StepRing
from qpik.service.spec import ServiceSpec, build_controller
from qpik.service.transport import ServiceUnavailable, dumps, key, open_session

__all__ = ["Service"]

_ns = time.perf_counter_ns
MODE_CODES = {m: i for i, m in enumerate(MODES)}
GOAL_CODES = {s: i for i, s in enumerate(GOAL_STATUS)}
H_HEAD, H_LATE, H_OVERRUNS, H_SKIPPED, H_STEPS, H_DONE, H_MAX_LATE = range(len(HEADER))
#: The loop sleeps until this long before a deadline and spins the rest.
SPIN_NS = 150_000
#: [s] how long another thread may hold the interpreter before the loop gets it back.
SWITCH_INTERVAL = 1e-4


class Service:
    """A running controller service (see the module docstring).

    Args:
        spec: The validated service file.
        plant: The plant to drive (default: the file's simulation: kinematic or physics;
            :class:`~qpik.service.remote.RemotePlant` for ``robot.interface: remote``).
    """

    def __init__(self, spec: ServiceSpec, plant: Any = None) -> None:
        self.spec = spec
        self.cfg = spec.service
        self.name = self.cfg.name
        self.dt = spec.dt
        robot = spec.robot()
        self.robot = robot
        q0 = spec.start(robot)
        self.q0 = q0
        controller = build_controller(spec.task, robot, self.dt)
        _warm_up(controller, q0)
        self.checker = spec.robot()  # the request threads' own robot
        self._check_lock = threading.Lock()
        self._goal_ids = 0
        self._data = spec.data  # the task fields configure edits (a copy per request)
        decel = self._deceleration(robot)
        self.driver = ServiceDriver(
            robot, controller, self.dt, decel, self.cfg.twist_timeout, self.cfg.goal_timeout
        )
        self.plant = plant if plant is not None else self._build_plant(q0)
        from qpik.task import build_safety

        self.stepper = Stepper(
            robot, self.driver, self.plant, None, build_safety(spec.task, controller, self.dt)
        )
        if self.cfg.record:
            from qpik.service.recording import check_folder

            check_folder(self.cfg.record)
        # The step ring the io process reads (the stepper records straight into it).
        self.ring = StepRing(robot.n)
        self._row_cols = {k: a for k, (a, _) in self.ring.cols.items()}
        self._latest_q = q0.copy()  # [rad] the last step's true joints
        self._state: bytes | None = None  # the latest formatted state (JSON)
        self._state_event = threading.Event()
        self._stop = threading.Event()  # finish: decelerate, then exit the loop
        self._done = threading.Event()
        self._failed: str | None = None
        self._session = None
        self._threads: list[threading.Thread] = []
        self._io = None
        # Messages to the io process go through a thread: a full pipe never blocks the loop.
        self._outbox: deque = deque(maxlen=100_000)
        self._outbox_event = threading.Event()
        self.k = 0
        self.late = self.overruns = self.skipped = 0
        self._max_late = 0

    # -- set-up ---------------------------------------------------------------------------

    def _deceleration(self, robot) -> np.ndarray:
        d = self.cfg.deceleration
        if d is None:
            accel = self.spec.task.resolver.limits.acceleration
            d = accel if self.spec.task.resolver.name == "qp" and accel is not None else 5.0
        if isinstance(d, list):
            if len(d) != robot.n:
                raise ConfigError(f"service.deceleration: needs {robot.n} values, got {len(d)}")
            return np.asarray(d, dtype=float)
        return np.full(robot.n, float(d))

    def _build_plant(self, q0: np.ndarray):
        if self.spec.task.robot.interface == "remote":
            from qpik.service.remote import RemotePlant

            return RemotePlant(self.robot.n, self.dt, self.cfg.robot_timeout)
        sim = self.spec.task.simulation
        if sim.script is not None:
            raise ConfigError(
                "simulation.script: a service switches on request (switch), not by script"
            )
        if sim.type == "physics":
            from qpik.run.physics import PhysicsPlant

            return PhysicsPlant(self.robot, sim, q0, self.dt, 0)
        from qpik.run.kinematic import KinematicPlant

        return KinematicPlant(q0, self.dt)

    def start(self) -> None:
        """Open the Zenoh session, refuse to start beside a service of the same name,
        declare the requests and the state stream, start the io process and the loop.

        Raises:
            TransportError: Zenoh cannot listen or connect as configured.
            ConfigError: A service of this name is already running.
        """
        cfg = self.cfg
        auth = cfg.auth
        self._session = session = open_session(
            cfg.listen,
            cfg.connect,
            cfg.zenoh_config,
            auth.user if auth else None,
            auth.password if auth else None,
            require_auth=auth is not None,
        )
        try:
            time.sleep(0.3 if cfg.connect else 0.0)  # let the links come up
            for reply in session.liveliness().get(key(self.name, "alive"), timeout=1.0):
                if reply.ok is not None:
                    raise ConfigError(
                        f"service.name: a service named {self.name!r} is already running "
                        "(qpik client list shows the running services)"
                    )
            self._start_io()
            self._token = session.liveliness().declare_token(key(self.name, "alive"))
            self._queryable = session.declare_queryable(
                key(self.name, "request", "*"), self._on_query
            )
            self._publisher = session.declare_publisher(key(self.name, "state"))
            if hasattr(self.plant, "connect"):
                self.plant.connect(session, self.name)
        except BaseException:
            self._stop_io()
            session.close()
            self._session = None
            raise
        sys.setswitchinterval(SWITCH_INTERVAL)  # a request thread never holds the GIL for long
        self._threads = [
            threading.Thread(target=self._loop, name="qpik-loop", daemon=True),
            threading.Thread(target=self._forward, name="qpik-states", daemon=True),
        ]
        for t in self._threads:
            t.start()

    def _start_io(self) -> None:
        """The io process (``python -m qpik.service.publisher``), ready before the loop."""
        import os
        import subprocess

        from qpik.service.publisher import Channel

        r1, w1 = os.pipe()  # loop -> io
        r2, w2 = os.pipe()  # io -> loop
        self._io = subprocess.Popen(
            [sys.executable, "-m", "qpik.service.publisher", str(r1), str(w2)], pass_fds=(r1, w2)
        )
        os.close(r1)
        os.close(w2)
        self._to_io, self._from_io = Channel(None, w1), Channel(r2, None)
        every = max(1, round(1.0 / (self.cfg.telemetry_hz * self.dt)))
        self._to_io.send(
            {
                "n": self.robot.n,
                "size": self.ring.size,
                "ring": self.ring.name,
                "service": self.name,
                "remote": self.spec.task.robot.interface == "remote",
                "record": self.cfg.record,
                "task": {**self.spec.data, "service": {"name": self.name}},
                "base_dir": None if self.spec.base_dir is None else str(self.spec.base_dir),
                "dt": self.dt,
                "every": every,
            }
        )
        if not self._from_io.poll(120.0) or self._from_io.recv_bytes() != b"ready":
            raise QpikError("the service's io process did not start")
        self._sender = threading.Thread(target=self._send_out, name="qpik-io-send", daemon=True)
        self._sender.start()
        c = self.driver.controller
        self._send(("controller", c.law.name, c.resolver.name))

    def _send(self, msg: tuple) -> None:
        """Queue a message for the io process (never blocks)."""
        self._outbox.append(msg)
        self._outbox_event.set()

    def _send_out(self) -> None:
        while True:
            self._outbox_event.wait(0.5)
            self._outbox_event.clear()
            while self._outbox:
                msg = self._outbox.popleft()
                if msg is None:
                    return
                try:
                    self._to_io.send(list(msg))
                except (OSError, ValueError):
                    return  # the io process is gone: the loop goes on

    def _stop_io(self) -> None:
        if self._io is not None and self._io.poll() is None:
            self._io.terminate()
            try:
                self._io.wait(timeout=5)
            except Exception:
                self._io.kill()

    def where(self) -> str:
        """One line: where the service listens and its key prefix."""
        listen = ", ".join(self.cfg.listen) or "no endpoint"
        return (
            f"qpik service {self.name!r} listening on {listen}, keys qpik/{self.name}/**, "
            f"{1 / self.dt:g} Hz"
        )

    def shutdown(self, timeout: float = 10.0) -> bool:
        """Decelerate to rest within the limits, publish the final state, write the
        recording, close. Returns whether the arm came to rest."""
        self._stop.set()
        self._done.wait(timeout + 30.0)
        at_rest = not self.driver.last.any()
        if self._io is not None:
            self._send(("summary", self.summary()))
            self._send(None)
            self._sender.join(timeout=10.0)
        self.ring.set("done", 1)
        for t in self._threads:
            t.join(timeout=30.0)
        if self._io is not None:
            try:
                self._io.wait(timeout=30.0)
            except Exception:
                self._stop_io()
        if self._session is not None:
            self._session.close()
            self._session = None
        self.ring.close()
        return at_rest

    def summary(self) -> dict:
        """What the loop process knows of the run: counts, the twist latency."""
        s: dict[str, Any] = {}
        lat = np.asarray(self.driver.twist_latency) * 1e3
        if len(lat):
            s["twist_to_command_ms"] = {
                "p50": float(np.median(lat)),
                "p99": float(np.percentile(lat, 99)),
                "count": len(lat),
            }
        if hasattr(self.plant, "max_gap"):
            s["robot_max_gap_ms"] = self.plant.max_gap * 1e3
        if self._failed:
            s["failed"] = self._failed
        return s

    # -- the loop -------------------------------------------------------------------------

    def _loop(self) -> None:
        period = round(self.dt * 1e9)
        stepper, driver, ring = self.stepper, self.driver, self.ring
        late_ns = period // 10
        spin_ns = period if self.cfg.spin else SPIN_NS
        stepper.log = ring.steplog()
        stepper.reset()
        stepper.log.diagnostics = None  # the resolver may change at run time
        if stepper.safety is not None:
            stepper.log.safety = ring.safety_record()
        else:
            ring.col("safety")[:] = -1
        deadline = _ns() + period
        k = 0
        stopping = False
        consecutive = 0
        try:
            while True:
                wait = deadline - _ns()
                if wait > spin_ns:
                    time.sleep((wait - spin_ns) / 1e9)
                while _ns() < deadline:
                    pass
                start = _ns()
                lateness = start - deadline
                if lateness > late_ns:
                    self.late += 1
                self._max_late = max(self._max_late, lateness)
                if self._stop.is_set() and not stopping:
                    stopping = True
                    give_up = _ns() + 30_000_000_000
                    driver.post(("stop", "shutting down"))
                if hasattr(self.plant, "stale") and self.plant.stale() and not driver.stale:
                    driver.stale = True
                    driver.post(("stale", f"no robot state for {self.cfg.robot_timeout:g} s"))
                self.k = k
                if stepper.robot is not driver.controller.robot:  # configured anew
                    stepper.robot = driver.controller.robot
                stepper.log_offset = k - k % ring.size
                stepper.step(k)
                end = _ns()
                self._write_row(k, start, end - start, lateness)
                if end > deadline + period:
                    self.overruns += 1
                    consecutive += 1
                    if consecutive == self.cfg.max_overruns:
                        driver.post(("overrun", f"{consecutive} overruns in a row"))
                else:
                    consecutive = 0
                deadline += period
                behind = _ns() - deadline
                if behind > period:
                    missed = behind // period
                    self.skipped += missed
                    deadline += missed * period
                k += 1
                if stopping and (driver.mode != "stop" or _ns() > give_up):
                    break  # at rest (hold, or a latched zero command), or stuck
        except Exception as exc:  # the loop must never die silently
            self._failed = f"the control loop stopped: {type(exc).__name__}: {exc}"
            driver.last[:] = 0.0
        finally:
            self._done.set()

    def _write_row(self, k: int, start: int, busy: int, lateness: int) -> None:
        """Step ``k``'s row of the ring beside what the stepper wrote (a few stores), and
        the strings the io process needs when they change."""
        d, c, ring = self.driver, self._row_cols, self.ring
        row = ring.rows[k % ring.size]
        m = self.stepper.measurement
        self._latest_q[:] = m.q_true
        row[c["k"]] = k
        row[c["t"]] = k * self.dt
        row[c["mode"]] = MODE_CODES.get(d.mode, 0)
        row[c["qvel"] : c["qvel"] + len(m.qvel)] = m.qvel
        g = d.goal
        if g is None:
            row[c["goal_id"]] = -1
        else:
            row[c["goal_id"]] = g.id
            row[c["goal_status"]] = GOAL_CODES[g.status]
            e = g.error
            row[c["goal_e_pos"]], row[c["goal_e_ori"]] = (math.nan, math.nan) if e is None else e
        ref = row[c["ref"] : c["ref"] + 13]
        if d.mode in ("pose", "task") and d._ref is not None:
            j = min(k - d._k0, len(d._ref) - 1)
            ref[:3], ref[3:7], ref[7:] = d._ref.position[j], d._ref.quat[j], d._ref.twist[j]
            row[c["has_ref"]] = 1
        elif d.mode == "twist":
            ref[:3], ref[3:7], ref[7:] = d.target.position, d.target.quat, d.target.twist
            row[c["has_ref"]] = 1
        else:
            row[c["has_ref"]] = 0
        res = d.controller.resolver
        if d.problem() is not None and hasattr(res, "n_active"):
            row[c["qp_status"]] = int(res.status)
            row[c["qp_n_active"]] = res.n_active
        else:
            row[c["qp_status"]] = -1
        row[c["start_ns"]], row[c["busy_ns"]], row[c["late_ns"]] = start, busy, lateness
        # Strings, only on change (rare): the reason, events, goals, the controller.
        if d.reason is not self._sent_reason:
            self._sent_reason = d.reason
            self._send(("reason", d.reason))
        if d.event_count != self._sent_events:
            for event in d.events[
                len(d.events) - min(d.event_count - self._sent_events, len(d.events)) :
            ]:
                self._send(("event", event))
            self._sent_events = d.event_count
        if g is not None and (g.id, g.status) != self._sent_goal:
            self._sent_goal = (g.id, g.status)
            self._send(("goal", g.id, g.kind, g.reason))
        if d.controller is not self._sent_controller:
            self._sent_controller = d.controller
            self._send(("controller", d.controller.law.name, res.name))
        if hasattr(self.plant, "max_gap") and k % 100 == 0:
            self._send(("robot", {"max_gap_ms": self.plant.max_gap * 1e3, "stale": d.stale}))
        header = ring.header
        header[H_LATE], header[H_OVERRUNS], header[H_SKIPPED] = (
            self.late,
            self.overruns,
            self.skipped,
        )
        header[H_STEPS], header[H_MAX_LATE] = k + 1, self._max_late
        header[H_HEAD] = k  # last: the row is complete

    _sent_reason: Any = None
    _sent_events = 0
    _sent_goal: Any = None
    _sent_controller: Any = None

    # -- states ---------------------------------------------------------------------------

    def _forward(self) -> None:
        """Publish what the io process formats (one Zenoh call per state)."""
        while True:
            try:
                data = self._from_io.recv_bytes()
            except (EOFError, OSError):
                return
            if not data:
                return
            self._state = data
            self._state_event.set()
            try:
                self._publisher.put(data)
            except Exception:
                return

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

    def handle(self, kind: str, payload: bytes) -> dict:
        """Validate one request and hand it to the loop; the reply.

        Raises:
            QpikError: The request is refused (the message names the field or cause).
        """
        msg = api.parse_request(kind, payload)
        d = self.driver
        if kind == "status":
            if self._state is None:
                self._state_event.wait(2.0)
            if self._state is None:
                raise QpikError("status: no state yet (the service is starting)")
            return RawReply(b'{"ok":true,"state":' + self._state + b"}")
        if self._stop.is_set() or self._done.is_set():
            raise QpikError(f"{kind}: the service is shutting down")
        if d.mode in LATCHED and kind not in ("resume", "estop"):
            raise QpikError(f"{kind}: refused during {d.mode} ({d.reason}): send resume first")
        if kind in ("hold", "stop", "estop", "resume"):
            d.post((kind,))
            return {"ok": True}
        handler = getattr(self, f"_request_{kind}")
        return handler(msg)

    def _new_goal(self, kind: str) -> Goal:
        with self._check_lock:
            self._goal_ids += 1
            return Goal(self._goal_ids, kind)

    def _request_servo(self, msg: api.TwistCommand) -> dict:
        twist = np.array([*msg.linear, *msg.angular])
        self.driver.post(("twist", twist, msg.frame, msg.stamp))
        return {"ok": True}

    def _request_move(self, msg: api.PoseGoal) -> dict:
        q = self._latest_q.copy()
        with self._check_lock:
            r = self.checker
            r.update(q)
            p0, quat0 = r.position.copy(), r.quat()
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
        self.driver.post(("pose", goal, ref))
        return {"ok": True, "goal": goal.id, "duration": duration}

    def _reachable(self, p: np.ndarray, quat: np.ndarray, q: np.ndarray, field: str) -> np.ndarray:
        from qpik.run.start import solve_pose

        try:
            return solve_pose(self.checker, p, quat, q, tol=1e-8, max_iter=200)
        except StartError as exc:
            why = "outside the joint limits" if "limit" in str(exc) else "out of reach"
            raise QpikError(
                f"{field}: the pose {np.round(p, 4).tolist()} is {why} from the current "
                "configuration"
            ) from None

    def _request_joints(self, msg: api.JointGoal) -> dict:
        r = self.robot
        if len(msg.q) != r.n:
            raise QpikError(
                f"joints.q: needs {r.n} values, one per joint of {r.name}, got {len(msg.q)}"
            )
        q = np.asarray(msg.q, dtype=float)
        bad = r.outside_limits(q)
        if bad:
            raise QpikError(f"joints.q: {bad}")
        goal = self._new_goal("joints")
        self.driver.post(("joints", goal, q, msg.duration))
        return {"ok": True, "goal": goal.id}

    def _request_task(self, msg: api.TaskRequest) -> dict:
        # Only the reference is built here (numpy): a whole task (a robot, a controller)
        # would hold the interpreter long enough to delay the loop.
        from qpik.config import parse_task_config, read_task_dict
        from qpik.paths import resolve_task
        from qpik.task import build_reference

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
        q = self._latest_q.copy()
        with self._check_lock:
            r = self.checker
            r.update(q)
            near = (
                float(np.linalg.norm(ref.position[0] - r.position)) < POSE_TOL
                and float(quat_angle(ref.quat[0], r.quat())) < ORI_TOL
            )
            q_start = None if near else self._reachable(ref.position[0], ref.quat[0], q, "task")
        goal = self._new_goal("task")
        self.driver.post(("task", goal, ref, q_start, None))
        return {
            "ok": True,
            "goal": goal.id,
            "duration": (len(ref) - 1) * self.dt,
            "approach": not near,
        }

    def _request_switch(self, msg: api.SwitchRequestMsg) -> dict:
        known = ("ik", "joint_trajectory")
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
        self.driver.post(("switch", start, stop))
        reply: dict[str, Any] = {"ok": True}
        if unknown:
            reply["skipped"] = unknown
        return reply

    def _request_configure(self, msg: api.ConfigureRequest) -> dict:
        import copy

        from qpik.config import parse_task_config

        data = copy.deepcopy(self._data)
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
        robot = self.spec.robot()
        controller = build_controller(task, robot, self.dt)
        _warm_up(controller, self._latest_q.copy())
        self.driver.post(("controller", controller, msg.bumpless))
        data.pop("reference", None) if not self.spec.has_reference else None
        self._data = data
        return {"ok": True, "law": controller.law.name, "resolver": controller.resolver.name}


class RawReply(NamedTuple):
    """A reply already encoded (the status reply embeds the latest state's JSON)."""

    data: bytes


def _warm_up(controller, q0: np.ndarray) -> None:
    """One step off the loop: compiled kernels and solver workspaces ready before the
    first deadline."""
    from qpik.reference import Sample

    r = controller.robot
    r.update(q0)
    for _ in range(3):
        controller.step(q0, Sample.from_pose(r.position.copy(), r.quat()))
    controller.reset()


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


__all__ += ["ServiceUnavailable", "find_services"]
