"""A robot on the network as a plant (``robot.interface: remote``), ros2_control style:
it publishes its joint state on ``qpik/<name>/robot/state``, the service publishes joint
velocity commands on ``qpik/<name>/robot/command``. ``qpik robot-sim`` is such a robot."""

from __future__ import annotations

import time

import numpy as np

from qpik.errors import QpikError
from qpik.run.plant import Measurement
from qpik.service.transport import key

__all__ = ["RemotePlant", "pack_command", "pack_state", "unpack"]


def pack_state(seq: int, stamp: float, q: np.ndarray, qvel: np.ndarray) -> bytes:
    """The robot's state message: little-endian float64 ``[seq, stamp, q (n), qvel (n)]``
    (seq a step counter, stamp [s] the robot's ``time.time()``, q [rad], qvel [rad/s])."""
    return np.concatenate(([seq, stamp], q, qvel)).astype("<f8").tobytes()


def pack_command(seq: int, echo: int, qd: np.ndarray) -> bytes:
    """The service's command message: little-endian float64 ``[seq, echo, qd (n)]`` (echo:
    the seq of the last state it had, for the round trip; qd [rad/s])."""
    return np.concatenate(([seq, echo], qd)).astype("<f8").tobytes()


def unpack(payload: bytes, n: int) -> np.ndarray | None:
    """The float64 vector of a message of ``n`` values (None if it is not one)."""
    if len(payload) != 8 * n:
        return None
    v = np.frombuffer(payload, dtype="<f8")
    return v if np.isfinite(v).all() else None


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
        self._seen = 0.0  # [s] monotonic time of the last state
        self._seq = -1
        self.max_gap = 0.0  # [s] the longest silence seen
        self._measurement = Measurement(self._q, self._qvel, self._q)
        self._pub = None

    def connect(self, session, name: str, wait: float = 10.0) -> None:
        """Subscribe to the robot's state (a ring of one in Zenoh, read by the loop itself:
        no callback thread competes with it) and wait for the first one.

        Raises:
            QpikError: No state within ``wait`` seconds.
        """
        import zenoh

        self._sub = session.declare_subscriber(
            key(name, "robot", "state"), zenoh.handlers.RingChannel(1)
        )
        self._pub = session.declare_publisher(key(name, "robot", "command"))
        deadline = time.monotonic() + wait
        while not self._poll():
            if time.monotonic() > deadline:
                raise QpikError(
                    f"robot.interface: no joint state on {key(name, 'robot', 'state')} within "
                    f"{wait:g} s (start the robot, e.g. qpik robot-sim, connected to this service)"
                )
            time.sleep(0.01)

    def _poll(self) -> bool:
        """Take the newest state Zenoh holds, if a new one came; whether one did."""
        sample = self._sub.try_recv()
        if sample is None:
            return False
        v = unpack(sample.payload.to_bytes(), 2 + 2 * self.n)
        if v is None:
            return False  # a malformed state is ignored (the robot goes stale if it persists)
        n, now = self.n, time.monotonic()
        if self._seen:
            self.max_gap = max(self.max_gap, now - self._seen)
        self._q[:] = v[2 : 2 + n]
        self._qvel[:] = v[2 + n :]
        self._seq = int(v[0])
        self._seen = now
        return True

    def stale(self) -> bool:
        """Whether the robot has been silent for longer than the timeout."""
        return time.monotonic() - self._seen > self.timeout

    def measure(self) -> Measurement:
        self._poll()
        return self._measurement

    def apply(self, qd: np.ndarray, k: int) -> None:
        if self._pub is not None:
            self._pub.put(pack_command(k, self._seq, qd))

    def final_q(self) -> np.ndarray:
        return self._q.copy()

    def record(self) -> None:
        return None
