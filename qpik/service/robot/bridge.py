"""The remote robot's Zenoh link in a process of its own (``python -m qpik.service.robot.bridge``,
started by the loop process for ``robot.interface: remote``), so that the loop makes no
Zenoh call and no system call for the robot at all.

Why: on the 2-core machine a Zenoh ``put`` from the loop took 25 us median and up to a
few milliseconds (it wakes Zenoh's transmit thread on the other core), taking a sample
from a ring channel 4 us and up to 0.4 ms (a lock shared with Zenoh's receive thread);
even a pipe write that wakes a reader on the other core costs 20 us. The loop and the
bridge share one small block of memory instead (:class:`RobotLink`):

* the robot's state: the bridge's subscriber callback writes it (seq, stamp, q, qvel, its
  arrival time) under a sequence counter that is odd while it writes; the loop copies it
  at each step and keeps the last one if the counter moved meanwhile (a seqlock);
* the command: the loop writes (k, echo, qd, its write time) the same way; the bridge
  wakes once a period, a period plus :data:`MARGIN_NS` after the loop's last write
  (phase-locked to the loop, polling every :data:`POLL_NS` if it is not there yet), and
  publishes it.

The bridge ends when the loop asks (the stop flag, after its last command is sent) or
when the loop process is gone (a robot without commands then stops on its own watchdog).
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import threading
import time

import numpy as np

from qpik.errors import QpikError
from qpik.service.wire.ring import shared_block
from qpik.service.wire.transport import key, open_session, pack_command, unpack

__all__ = ["MARGIN_NS", "POLL_NS", "RobotLink", "main"]

#: The bridge looks for the next command this long after one period from the last.
MARGIN_NS = 60_000
#: ... and then every this long until it comes.
POLL_NS = 50_000

# The block: [stop, states, max_gap] + state [version, seq, stamp, arrival, q, qvel]
# + command [version, k, echo, written, qd].
_HEAD = 3
_STATE = 4  # version, seq, stamp [s, robot's time.time()], arrival [s, monotonic]
_COMMAND = 4  # version, k, echo, written [ns, monotonic]


class RobotLink:
    """The shared block between the loop and the bridge (see the module docstring).

    Args:
        n: Joints. name: Attach to the block of this name (the bridge); None creates
        one (the loop).
    """

    def __init__(self, n: int, name: str | None = None) -> None:
        self.n = n
        size = _HEAD + (_STATE + 2 * n) + (_COMMAND + n)
        self.shm, self.owner = shared_block(8 * size, name)
        buf = np.ndarray((size,), dtype=np.float64, buffer=self.shm.buf)
        if self.owner:
            buf[:] = 0.0
            buf[_HEAD + 1] = -1.0  # no state yet
        self._head = buf[:_HEAD]
        self._state = buf[_HEAD : _HEAD + _STATE + 2 * n]
        self._command = buf[_HEAD + _STATE + 2 * n :]
        self._state_copy = np.zeros(_STATE + 2 * n)
        self._command_copy = np.zeros(_COMMAND + n)
        self._state_seen = 0.0  # the version of the last state read
        self._command_seen = 0.0
        self.seq = -1  # the last state's robot seq
        self.arrival = 0.0  # [s] monotonic time the bridge received it
        self._last_arrival = 0.0

    @property
    def name(self) -> str:
        return self.shm.name

    # -- the loop's side ------------------------------------------------------------------

    def read_state(self, q: np.ndarray, qvel: np.ndarray) -> bool:
        """Copy a state that came since the last call into ``q``, ``qvel`` (and
        :attr:`seq`, :attr:`arrival`); False when none did or the bridge was writing it
        (the last one stays: the next step reads it)."""
        c = self._state_copy
        v = _read_whole(self._state, c, self._state_seen)
        if v is None:
            return False
        self._state_seen = v
        n = self.n
        self.seq, self.arrival = int(c[1]), float(c[3])
        q[:] = c[_STATE : _STATE + n]
        qvel[:] = c[_STATE + n :]
        return True

    def write_command(self, k: int, echo: int, qd: np.ndarray) -> None:
        """The step's command for the bridge to publish (a few stores, no system call)."""
        c = self._command
        c[0] += 1.0  # odd: being written
        c[1], c[2], c[3] = k, echo, time.monotonic_ns()
        c[_COMMAND:] = qd
        c[0] += 1.0

    def stop(self) -> None:
        """Ask the bridge to send the last command and end."""
        self._head[0] = 1.0

    @property
    def max_gap(self) -> float:
        """[s] The longest time between two robot states the bridge received."""
        return float(self._head[2])

    # -- the bridge's side ----------------------------------------------------------------

    def write_state(self, seq: int, stamp: float, q: np.ndarray, qvel: np.ndarray) -> None:
        """A robot state as received (its arrival time is now)."""
        now = time.monotonic()
        h, s, n = self._head, self._state, self.n
        if self._last_arrival:
            h[2] = max(h[2], now - self._last_arrival)
        self._last_arrival = now
        h[1] += 1.0
        s[0] += 1.0
        s[1], s[2], s[3] = seq, stamp, now
        s[_STATE : _STATE + n] = q
        s[_STATE + n :] = qvel
        s[0] += 1.0

    def read_command(self) -> np.ndarray | None:
        """``[version, k, echo, written, qd]`` of a command that came since the last
        call, or None."""
        out = self._command_copy
        v = _read_whole(self._command, out, self._command_seen)
        if v is None:
            return None
        self._command_seen = v
        return out

    @property
    def stopping(self) -> bool:
        return bool(self._head[0])

    def unlink(self) -> None:
        """Remove the block's name (once the bridge has it mapped)."""
        if self.owner:
            with contextlib.suppress(FileNotFoundError):
                self.shm.unlink()

    def close(self) -> None:
        self._head = self._state = self._command = None  # type: ignore[assignment]
        self.shm.close()


def _read_whole(block: np.ndarray, copy: np.ndarray, seen: float) -> float | None:
    """Copy ``block`` (its version first) into ``copy`` if its version moved from ``seen``
    and no write was under way (odd) or began meanwhile; that version, else None."""
    v = block[0]
    if v == seen or v % 2:
        return None
    copy[:] = block
    return None if block[0] != v else float(v)


def serve_link(link: RobotLink, pub, period_ns: int, parent: int) -> int:
    """Publish the loop's commands until it stops or is gone; how many were sent."""
    sent = 0
    wake = time.monotonic_ns()
    while True:
        stopping = link.stopping  # read first: a command written before it is still sent
        c = link.read_command()
        now = time.monotonic_ns()
        if c is not None:
            pub.put(pack_command(int(c[1]), int(c[2]), c[_COMMAND:]))
            sent += 1
            wake = int(c[3]) + period_ns + MARGIN_NS
            if wake <= now:  # the loop is behind: look again soon
                wake = now + POLL_NS
        else:
            wake = now + POLL_NS
        if stopping or os.getppid() != parent:
            return sent
        time.sleep(max(0, wake - time.monotonic_ns()) / 1e9)


def main() -> None:
    """``python -m qpik.service.robot.bridge``: its config as JSON on standard input (the
    block's name, joints, period, service name, Zenoh endpoints and credentials); prints
    ``ready`` or ``error: <one line>``."""
    import signal

    for sig in (signal.SIGINT, signal.SIGTERM):  # the loop process tells it to stop
        signal.signal(sig, signal.SIG_IGN)
    cfg = json.loads(sys.stdin.read())
    parent = os.getppid()
    link = RobotLink(cfg["n"], cfg["link"])
    try:
        session = open_session(
            cfg["listen"], cfg["connect"], cfg["zenoh_config"], cfg["user"], cfg["password"]
        )
    except QpikError as exc:
        print(f"error: {exc}", flush=True)
        link.close()
        sys.exit(2)
    n, name = link.n, cfg["name"]
    writing = threading.Lock()  # one writer at a time, whichever Zenoh thread calls

    def on_state(sample) -> None:
        v = unpack(sample.payload.to_bytes(), 2 + 2 * n)
        if v is not None:  # a malformed state is ignored (the robot goes stale)
            with writing:
                link.write_state(int(v[0]), float(v[1]), v[2 : 2 + n], v[2 + n :])

    try:
        pub = session.declare_publisher(key(name, "robot", "command"))
        session.declare_subscriber(key(name, "robot", "state"), on_state)
        print("ready", flush=True)
        serve_link(link, pub, round(cfg["period"] * 1e9), parent)
    finally:
        session.close()
        link.close()


if __name__ == "__main__":
    main()
