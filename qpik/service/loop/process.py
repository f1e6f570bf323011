"""The service's loop process (``python -m qpik.service.loop``): the stepper, the plant and
the controller, one step per period, nothing else.

It owns its interpreter alone (no Zenoh session: a remote robot's link is the bridge
process, :mod:`qpik.service.robot.bridge`; no request parsing, no telemetry, no files), so
nothing competes with it for the GIL. Absolute deadlines ``t_k = t_0 + k T``: it sleeps
until ``SPIN_NS`` before one and spins the rest (``service.spin``: the whole period); a
step that starts more than ``T / 10`` after its deadline is *late*, one that ends after the
next deadline an *overrun*; a loop more than a period behind skips the missed deadlines
(counted); ``max_overruns`` in a row: hold, report ``overrun``. Each step's row and reports:
:class:`~qpik.service.loop.report.StepReport`; the start: :mod:`qpik.service.loop.start`.

Requests arrive validated from the service process as frames on a pipe that the loop
reads itself, non-blocking, at each step boundary (one ``read`` syscall when none came).
The process has no other Python thread: a reader thread woken by a frame would take the
GIL from the loop (in ``service.spin``, from a thread that never releases it on its own)
at a moment the loop does not choose. Each step is recorded in the shared-memory ring
(the stepper writes straight into it); strings go back on a second pipe, written
non-blocking at the step boundary, only when they change. A ``configure`` is built in
pieces, one in the idle time after each step (:meth:`Loop._configure`), and start-up's
objects are frozen out of the garbage collector, so neither takes a deadline.
"""

from __future__ import annotations

import contextlib
import math
import os
import pickle
import threading
import time
from collections import deque
from collections.abc import Iterator
from typing import Any

import numpy as np

from qpik.build import build_collision, build_controller, build_plant
from qpik.errors import RobotError
from qpik.run.controller_like import warm_up_steps
from qpik.run.plant import PlantBase
from qpik.run.stepper import Stepper
from qpik.service.loop.driver import ServiceDriver
from qpik.service.loop.intake import LoopIntake
from qpik.service.loop.report import StepReport
from qpik.service.spec import ServiceSpec
from qpik.service.wire import messages
from qpik.service.wire.channel import Channel
from qpik.service.wire.ring import StepRing

__all__ = ["Loop"]

_ns = time.perf_counter_ns
#: The loop sleeps until this long before a deadline and spins the rest.
SPIN_NS = 150_000
#: [rad/s] at rest: every joint's *measured* speed below this (a zero command is not
#: enough: a physics or remote arm coasts on after it).
AT_REST_QVEL = 1e-3
#: What a Franka's link reports of what the robot received (the summary's robot_received).
RECEIVED = (
    "on_time",
    "late",
    "dropped",
    "success_rate",
    "success_rate_min",
    "longest_late_run",
    "longest_delay",
    "robot_success_rate_min",
    "received_peak",
    "overshoot",
)
#: [s] of loop time that the shutdown waits, after the stop, for the arm to come to rest.
SETTLE_S = 2.0


class Loop(LoopIntake):
    """The control loop of a service (see the module docstring).

    Args:
        spec: The validated service file.
        ring: The shared step ring (created by the service process).
        requests: Where request frames come from (None: :meth:`post` only, in-process).
        events: Where strings go back (None: kept in :attr:`outbox`).
    """

    def __init__(
        self,
        spec: ServiceSpec,
        ring: StepRing,
        requests: Channel | None = None,
        events: Channel | None = None,
    ) -> None:
        self.spec = spec
        self.cfg = spec.service
        self.dt = spec.dt
        robot = spec.robot()
        self.robot = robot
        q0 = spec.start(robot)
        controller = build_controller(spec.task, robot, self.dt)
        for _ in warm_up_steps(controller, q0):  # compiled and ready before a deadline
            pass
        self.driver = ServiceDriver(
            robot,
            controller,
            self.dt,
            spec.deceleration(robot),
            self.cfg.twist_timeout,
            self.cfg.goal_timeout,
        )
        self.plant = self._build_plant(q0)
        from qpik.build import build_safety

        self.stepper = Stepper(
            robot,
            self.driver,
            self.plant,
            None,
            build_safety(spec.task, controller, self.dt),
            build_collision(spec.task, robot),
        )
        self.ring = ring
        self.report = StepReport(ring, self.dt, self._send)  # each step's row, the reports
        self._requests, self._events = requests, events
        self._parent = os.getppid()
        self.outbox: deque = deque(maxlen=100_000)  # in-process use (no events channel)
        self._stop = threading.Event()
        self._failed: str | None = None
        self.k = 0
        self.late = self.overruns = self.skipped = 0
        #: [s] the time the next step spans: one period, or more after deadlines skipped on
        #: a real-time plant (the driver's clock and a twist move over it).
        self.span = self.dt
        self._max_late = 0
        self._builds: deque[Iterator[None]] = deque()  # the configures being built

    def _build_plant(self, q0: np.ndarray) -> PlantBase:
        """The service file's plant (:func:`~qpik.build.build_plant`, online), or a remote
        robot's (a bridge process connects it in main(), before the loop starts)."""
        if self.spec.task.robot.interface == "remote":
            from qpik.service.robot.remote import RemotePlant

            return RemotePlant(self.robot.n, self.dt, self.cfg.robot_timeout)
        return build_plant(
            self.spec.task, self.robot, q0, self.dt, 0, self.cfg.robot_timeout, online=True
        )

    def _send(self, msg: messages.Report) -> None:
        """A message for the service process: written now, as far as the pipe takes it
        (never blocks the loop); kept in :attr:`outbox` without an events channel."""
        if self._events is None:
            self.outbox.append(msg)
            return
        with contextlib.suppress(OSError):  # the service process is gone
            self._events.send_nowait(pickle.dumps(msg))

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
        if self.plant.remote:
            s["robot_max_gap_ms"] = self.plant.max_gap * 1e3
        if self.plant.paced:  # robot states, and those no command answered
            link = self.plant.link_status()
            s["robot_states"], s["robot_missed"] = link["states"], link["missed"]
            if "peak" in link:  # a Franka's: its commands' peaks as sent, and as received
                s["robot_command_peak"] = link["peak"]
                s["robot_received"] = {k: link[k] for k in RECEIVED if k in link}
            if "warning" in link:
                s["robot_warning"] = link["warning"]
        if self._failed:
            s["failed"] = self._failed
        m = self.stepper.measurement
        s["final_qvel_max"] = float(np.max(np.abs(m.qvel), initial=0.0)) if m else 0.0
        s["at_rest"] = self._resting()
        return s

    def run(self) -> None:
        """Run until stopped (``shutdown``, or the service process gone), then report."""
        for channel in (self._requests, self._events):
            if channel is not None:
                channel.nonblocking()
        self._loop()
        self._send(messages.Summary(self.summary()))
        if self._events is not None:
            with contextlib.suppress(OSError):
                self._events.flush(block=True)
        self.ring.set("done", 1)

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
        ring.col("min_distance")[:] = math.nan  # no collision block: none measured
        if stepper.monitor is not None:  # the closest pair at the true joints, every step
            mon = stepper.monitor
            names = [mon.pairs.name(i) for i in range(len(mon.pairs))]
            stepper.log.collision = ring.collision_record(names, mon.d_min)
            self._send(messages.CollisionPairs(tuple(names), mon.d_min))
        deadline = _ns() + period
        k = 0
        stopping, give_up = False, 0
        settle_until = -1  # [steps] the last step of the wait for rest, once stopped
        consecutive = 0
        realtime = self.plant.realtime
        plant = self.plant
        try:
            while True:
                paced = plant.paced and plant.controlling
                if paced:  # the robot's state is the deadline (its clock paces the loop)
                    start, lateness = self._wait_robot(period)
                    deadline = start
                else:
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
                if not paced:  # (a paced robot's state is answered first: intake after)
                    stopping, give_up = self._intake(k, stopping, give_up, paced)
                self.k = k
                stepper.log_offset = k - k % ring.size
                try:
                    stepper.step(k, self.span)
                except RobotError as exc:  # the robot ended the motion: latched, zero
                    driver.alarm(messages.RobotFault(str(exc)))
                if paced:  # the command is written: now what came in meanwhile
                    stopping, give_up = self._intake(k, stopping, give_up, paced)
                end = _ns()
                m = self.stepper.measurement
                assert m is not None  # a row is written after its step
                self.report.write(
                    k,
                    self.driver,
                    m,
                    self.plant,
                    start,
                    end - start,
                    lateness,
                    self.late,
                    self.overruns,
                    self.skipped,
                    self._max_late,
                )
                if driver.outcomes:  # what became of the requests this step applied
                    for outcome in driver.outcomes:
                        self._send(outcome)
                    driver.outcomes.clear()
                if end > deadline + period:
                    self.overruns += 1
                    consecutive += 1
                    if consecutive == self.cfg.max_overruns:
                        driver.alarm(messages.Overrun(f"{consecutive} overruns in a row"))
                else:
                    consecutive = 0
                if self._build is not None:  # a configure's next piece, in the idle time
                    self._advance_build()
                deadline += period
                behind = _ns() - deadline
                if paced:  # the next wait is for the robot's state
                    deadline = _ns() + period  # should control end: its own clock from now
                    behind = 0
                else:
                    self.span = self.dt
                if behind > period:
                    missed = behind // period
                    self.skipped += missed
                    deadline += missed * period
                    if realtime:  # the robot moved on through them: so does a twist
                        self.span = self.dt * (1 + missed)
                k += 1
                if stopping and settle_until < 0 and (driver.mode != "stop" or _ns() > give_up):
                    settle_until = k + round(SETTLE_S / self.dt)  # stopped: wait for rest
                if settle_until >= 0 and (self._resting() or k > settle_until):
                    if driver.finishing:
                        break  # the last step commanded exactly zero
                    driver.finishing = True  # at rest, or not within SETTLE_S: a zero step
        except Exception as exc:  # the loop must never die silently
            self._failed = f"the control loop stopped: {type(exc).__name__}: {exc}"
            driver.last[:] = 0.0
            with contextlib.suppress(Exception):  # the robot's last command: zero
                plant.apply(driver.last, self.k + 1)

    def _intake(self, k: int, stopping: bool, give_up: int, paced: bool) -> tuple[bool, int]:
        """What the step boundary takes in: the requests that came, the events the pipe
        would not take before, the service process gone, a stop, the robot's alarms.
        Returns ``(stopping, give_up)`` (the shutdown's stop, and when it gives up
        waiting [ns])."""
        driver, plant = self.driver, self.plant
        self._take_requests()
        if self._events is not None and self._events.pending:
            with contextlib.suppress(OSError):
                self._events.flush()  # what the pipe would not take before
        if (k & 127) == 0 and os.getppid() != self._parent:
            self._stop.set()  # the service process is gone: stop the arm, exit
        if self._stop.is_set() and not stopping:
            stopping = True
            give_up = _ns() + 30_000_000_000
            driver.alarm(messages.Stop("shutting down"))
        if paced and driver.mode != "overrun":
            alarm = plant.late_alarm  # commands arriving late: brake and hold
            if alarm is not None:
                driver.alarm(messages.Overrun(alarm))
        if plant.stale() and not driver.stale:
            driver.stale = True
            driver.alarm(messages.Stale(f"no robot state for {self.cfg.robot_timeout:g} s"))
        return stopping, give_up

    def _wait_robot(self, period: int) -> tuple[int, int]:
        """The robot's next state (a paced plant): ``(start, lateness)`` [ns], lateness
        being the periods the loop missed; the states missed also count as skipped, and
        a twist moves on through them. A fault ends control: latched ``robot_error``."""
        driver = self.driver
        try:
            missed = self.plant.wait()
        except RobotError as exc:
            driver.alarm(messages.RobotFault(str(exc)))
            missed = 0
        self.skipped += missed
        self.span = self.dt * (1 + missed)
        return _ns(), missed * period

    def _resting(self) -> bool:
        """Whether the arm is at rest: every measured joint speed [rad/s], and every joint's
        command, under AT_REST_QVEL."""
        m = self.stepper.measurement
        moving = 0.0 if m is None else float(np.max(np.abs(m.qvel), initial=0.0))
        commanded = float(np.max(np.abs(self.driver.last), initial=0.0))
        return moving < max(AT_REST_QVEL, self.plant.rest_speed) and commanded < AT_REST_QVEL
