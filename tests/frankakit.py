"""franky-sim for the Franka tests: a simulator of libfranka's network protocol on
MuJoCo (PyPI ``franky-sim``, in qpik's dev extra), started by the tests as a real process.

libfranka reaches a robot on fixed TCP ports (1337 for the arm, 1338 for the gripper), so
the simulator cannot take a port chosen free: it binds 127.0.0.1, the tests that use it
run one after another (:func:`machine_lock`: also across pytest's workers, and across two
test runs on one machine), and a port already taken fails the start with a line that says
so.
Every wait is bounded and the process group is killed when the fixture ends, also when a
test fails.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ADDRESS = "127.0.0.1"
#: libfranka's ports: the arm's command port and the gripper's.
PORTS = (1337, 1338)
#: [s] how long franky-sim may take to listen (MuJoCo, pinocchio and numba imports).
START_TIMEOUT = 120.0


#: [s] how long a module waits for another's franky-sim to be done with the ports.
LOCK_TIMEOUT = 900.0


@contextlib.contextmanager
def machine_lock(name: str, timeout: float = LOCK_TIMEOUT):
    """Hold the machine-wide lock ``name`` (an flock on a file in the temporary folder)
    while the block runs, waiting at most ``timeout`` [s] for whoever holds it; released
    when the block ends or its process dies."""
    path = Path(tempfile.gettempdir()) / f"qpik-tests-{name}.lock"
    with path.open("a") as f:
        deadline = time.monotonic() + timeout
        while True:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"{path} still held after {timeout:g} s") from None
                time.sleep(0.1)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _port_taken(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex((ADDRESS, port)) == 0


class FrankySim:
    """One franky-sim process on 127.0.0.1 (MuJoCo, headless), with its output kept."""

    def __init__(self) -> None:
        self.popen: subprocess.Popen | None = None
        self.lines: list[str] = []

    def start(self) -> None:
        deadline = time.monotonic() + 10.0  # (a simulator just stopped lets its ports go)
        while any(_port_taken(p) for p in PORTS) and time.monotonic() < deadline:
            time.sleep(0.05)
        for port in PORTS:
            if _port_taken(port):
                raise RuntimeError(
                    f"{ADDRESS}:{port} is taken (another franky-sim or robot server): "
                    "libfranka's ports are fixed, stop it first"
                )
        exe = shutil.which("franky-sim", path=str(Path(sys.executable).parent)) or "franky-sim"
        self.lines = []
        self.popen = subprocess.Popen(
            [exe, "-s", "mujoco", "--hostname", ADDRESS],
            stdin=subprocess.DEVNULL,  # (never the test runner's: an xdist worker's channel)
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
            start_new_session=True,
        )
        threading.Thread(target=self._read, daemon=True).start()
        deadline = time.monotonic() + START_TIMEOUT
        while time.monotonic() < deadline:
            if any("Connect to the server" in line for line in self.lines) and _port_taken(
                PORTS[0]
            ):
                return
            if self.popen.poll() is not None:
                break
            time.sleep(0.05)
        output = "\n".join(self.lines)
        self.stop()
        raise RuntimeError(f"franky-sim did not start within {START_TIMEOUT:g} s:\n{output}")

    def _read(self) -> None:
        assert self.popen is not None and self.popen.stdout is not None
        for line in self.popen.stdout:
            self.lines.append(line.rstrip("\n"))

    def kill(self) -> None:
        """Kill it now (a robot that vanishes)."""
        if self.popen is not None and self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait(10)

    def stop(self) -> None:
        if self.popen is None:
            return
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGTERM)
            try:
                self.popen.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait(10)
        self.popen = None

    def restart(self) -> None:
        self.stop()
        self.start()
