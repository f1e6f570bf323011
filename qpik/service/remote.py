"""A robot on the network as a plant (``robot.interface: remote``), ros2_control style:
it publishes its joint state on ``qpik/<name>/robot/state``, the service publishes joint
velocity commands on ``qpik/<name>/robot/command``. ``qpik robot-sim`` is such a robot."""

from __future__ import annotations

import json
import threading
import time

import numpy as np

from qpik.errors import QpikError
from qpik.run.plant import Measurement
from qpik.service.transport import key

__all__ = ["RemotePlant", "RobotStateMsg"]


class RobotStateMsg:
    """The robot's message: ``{"seq": int, "stamp": float [s, time.time()], "q": [rad],
    "qvel": [rad/s]}``; the service's command: ``{"seq": int, "echo": the last state's
    seq, "qd": [rad/s]}``."""


class RemotePlant:
    """The plant whose state arrives over Zenoh (see the module docstring).

    Args:
        n: Joints. dt: Control period [s]. timeout: [s] no state for this long is
        :meth:`stale`.
    """

    exact = False

    def __init__(self, n: int, dt: float, timeout: float = 0.1) -> None:
        self.n, self.dt, self.timeout = n, float(dt), float(timeout)
        self._q, self._qvel = np.zeros(n), np.zeros(n)
        self._rx_q, self._rx_qvel = np.zeros(n), np.zeros(n)
        self._lock = threading.Lock()
        self._seen = 0.0  # [s] monotonic time of the last state
        self._seq = -1
        self._first = threading.Event()
        self._measurement = Measurement(self._q, self._qvel, self._q)
        self._pub = None

    def connect(self, session, name: str, wait: float = 10.0) -> None:
        """Subscribe to the robot's state and wait for the first one.

        Raises:
            QpikError: No state within ``wait`` seconds.
        """
        self._sub = session.declare_subscriber(key(name, "robot", "state"), self._on_state)
        self._pub = session.declare_publisher(key(name, "robot", "command"))
        if not self._first.wait(wait):
            raise QpikError(
                f"robot.interface: no joint state on {key(name, 'robot', 'state')} within "
                f"{wait:g} s (start the robot, e.g. qpik robot-sim, connected to this service)"
            )

    def _on_state(self, sample) -> None:
        try:
            msg = json.loads(sample.payload.to_bytes())
            q = np.asarray(msg["q"], dtype=float)
            qvel = np.asarray(msg.get("qvel", np.zeros(self.n)), dtype=float)
            seq = int(msg.get("seq", 0))
        except (ValueError, KeyError, TypeError):
            return  # a malformed state is ignored (and the robot goes stale if it persists)
        if q.shape != (self.n,) or qvel.shape != (self.n,) or not np.isfinite(q).all():
            return
        with self._lock:
            self._rx_q[:] = q
            self._rx_qvel[:] = qvel
            self._seq = seq
            self._seen = time.monotonic()
        self._first.set()

    def stale(self) -> bool:
        """Whether the robot has been silent for longer than the timeout."""
        return time.monotonic() - self._seen > self.timeout

    def measure(self) -> Measurement:
        with self._lock:
            self._q[:] = self._rx_q
            self._qvel[:] = self._rx_qvel
        return self._measurement

    def apply(self, qd: np.ndarray, k: int) -> None:
        if self._pub is not None:
            body = json.dumps({"seq": k, "echo": self._seq, "qd": qd.tolist()})
            self._pub.put(body.encode())

    def final_q(self) -> np.ndarray:
        return self._q.copy()

    def record(self) -> None:
        return None
