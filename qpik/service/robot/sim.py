"""``qpik robot-sim``: a simulated robot on the network, for a service with
``robot.interface: remote``: MuJoCo physics (the service file's simulation block, its
disturbances included) at its own fixed rate, publishing its joint state and applying the
latest joint velocity command, with its own watchdog (no command for ``watchdog``
seconds: zero velocity)."""

from __future__ import annotations

import threading
import time

import numpy as np

from qpik.run.physics import PhysicsParams, PhysicsPlant
from qpik.service.spec import ServiceSpec
from qpik.service.wire.transport import key, open_session, pack_state, unpack

__all__ = ["RobotSim"]

_ns = time.perf_counter_ns
#: The loop sleeps until this long before a deadline and spins the rest.
SPIN_NS = 150_000


class RobotSim:
    """The simulated remote robot (see the module docstring).

    Args:
        spec: The service file (robot, start, simulation; its rate is the robot's).
        watchdog: [s] a command older than this is replaced by zero velocity.
    """

    def __init__(self, spec: ServiceSpec, watchdog: float = 0.05) -> None:
        self.spec = spec
        self.name = spec.service.name
        self.dt = spec.dt
        robot = spec.robot()
        sim = spec.task.simulation
        params = PhysicsParams(**sim.model_dump(include=set(PhysicsParams.model_fields)))
        self.plant = PhysicsPlant(robot, params, spec.start(robot), self.dt, 0)
        self.n = robot.n
        self.watchdog = float(watchdog)
        self._cmd = np.zeros(self.n)
        self._cmd_seen = 0.0
        self._echo = -1
        self._sent: dict[int, int] = {}  # state seq -> send time [ns]
        self.round_trips: list[float] = []  # [ms] state sent to the command answering it
        self.watchdog_trips = 0
        self._stop = threading.Event()

    def start(self, listen: list[str], connect: list[str], user=None, password=None) -> None:
        self.session = open_session(listen, connect, None, user, password)
        self._pub = self.session.declare_publisher(key(self.name, "robot", "state"))
        import zenoh

        # Read by the loop itself (a ring of one): no callback thread competes with it.
        self._sub = self.session.declare_subscriber(
            key(self.name, "robot", "command"), zenoh.handlers.RingChannel(1)
        )
        self._thread = threading.Thread(target=self._loop, name="qpik-robot-sim", daemon=True)
        self._thread.start()

    def _on_cmd(self, sample) -> None:
        """A command taken by the loop (the only thread that touches this state)."""
        v = unpack(sample.payload.to_bytes(), 2 + self.n)
        if v is None:
            return
        qd, echo = v[2:], int(v[1])
        now = _ns()
        self._cmd[:] = qd
        self._cmd_seen = time.monotonic()
        sent = self._sent.pop(echo, None)
        if sent is not None and echo > self._echo and len(self.round_trips) < 1_000_000:
            self.round_trips.append((now - sent) / 1e6)
        self._echo = max(self._echo, echo)

    def _loop(self) -> None:
        period = round(self.dt * 1e9)
        deadline = _ns()
        k = 0
        tripped = False
        cmd = np.zeros(self.n)
        while not self._stop.is_set():
            wait = deadline - _ns()
            if wait > SPIN_NS:
                time.sleep((wait - SPIN_NS) / 1e9)
            while _ns() < deadline:
                pass
            sample = self._sub.try_recv()
            if sample is not None:
                self._on_cmd(sample)
            m = self.plant.measure()
            fresh = time.monotonic() - self._cmd_seen <= self.watchdog
            cmd[:] = self._cmd if fresh else 0.0
            self._sent[k] = _ns()
            if len(self._sent) > 1000:
                for old in sorted(self._sent)[:500]:
                    del self._sent[old]
            if not fresh and not tripped and self._cmd_seen > 0:
                self.watchdog_trips += 1
            tripped = not fresh
            self._pub.put(pack_state(k, time.time(), m.q, m.qvel))
            self.plant.apply(cmd, k)
            k += 1
            deadline += period
            if _ns() - deadline > period:
                deadline = _ns()

    def close(self) -> dict:
        """Stop and report the round trips [ms] and watchdog trips."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.session.close()
        rt = np.asarray(self.round_trips)
        out: dict = {"watchdog_trips": self.watchdog_trips}
        if len(rt):
            out["state_to_command_ms"] = {
                "p50": float(np.median(rt)),
                "p99": float(np.percentile(rt, 99)),
                "count": len(rt),
            }
        return out
