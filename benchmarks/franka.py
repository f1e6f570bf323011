"""The service driving a Franka through libfranka, on franky-sim: steps, states missed,
and the time from a robot state read to its command written (median, p99).

``python benchmarks/franka.py [ROUNDS]`` starts franky-sim (MuJoCo, headless, on
127.0.0.1: libfranka's fixed ports), then ``qpik serve fr3_square --plant franka
--record DIR``, and drives it with the Python client: per round two pose goals and a
one-second twist stream. Then SIGTERM, and the figures from the recording: the loop's
step time (``step_ms``: from ``readOnce`` returning to ``writeOnce`` done, the controller
in between) and the robot's states and those no command answered (``robot_missed``).

franky-sim runs in lockstep with its clients, so on a loaded machine the robot's clock
runs slower than the wall's and no state is lost to the simulator; a miss here is a step
that took longer than one period. The figures are this machine's, one run.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ADDRESS = "127.0.0.1"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind((ADDRESS, 0))
        return s.getsockname()[1]


def _wait_line(proc: subprocess.Popen, text: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if text in line:
            return
        if not line and proc.poll() is not None:
            break
    raise SystemExit(f"no {text!r} from {proc.args[0]} within {timeout:g} s")


def main() -> None:
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    exe = shutil.which("franky-sim", path=str(Path(sys.executable).parent))
    if exe is None:
        raise SystemExit("franky-sim is not installed (pip install -e '.[dev]')")
    record = Path(tempfile.mkdtemp(prefix="qpik-franka-bench-"))
    port = _free_port()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    sim = subprocess.Popen(
        [exe, "-s", "mujoco", "--hostname", ADDRESS], stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, env=env, start_new_session=True,
    )  # fmt: skip
    serve = None
    try:
        _wait_line(sim, "Connect to the server", 120)
        serve = subprocess.Popen(
            [sys.executable, "-m", "qpik", "serve", "fr3_square", "--plant", "franka",
             "--robot-address", ADDRESS, "--robot-realtime", "ignore", "--listen",
             f"tcp/{ADDRESS}:{port}", "--record", str(record)],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
            start_new_session=True,
        )  # fmt: skip
        _wait_line(serve, "listening", 120)
        from qpik.client import Client

        arm = Client("arm", [f"tcp/{ADDRESS}:{port}"])
        down = [0.0, 0.0, math.pi]
        for _ in range(rounds):
            arm.move_to([0.5, 0.1, 0.4], euler_zyx=down, duration=1.0, wait=True, timeout=120)
            arm.move_to([0.45, -0.1, 0.5], euler_zyx=down, duration=1.0, wait=True, timeout=120)
            for _ in range(50):
                arm.servo([0.0, 0.05, 0.0], [0.0, 0.0, 0.0])
                time.sleep(0.02)
        arm.close()
        serve.send_signal(signal.SIGTERM)
        serve.wait(120)
        summary = json.loads((record / "summary.json").read_text())
    finally:
        for proc in (serve, sim):
            if proc is not None and proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        shutil.rmtree(record, ignore_errors=True)
    loop, step = summary["loop"], summary["loop"]["step_ms"]
    print("| steps | robot states | missed | read-to-write p50 [us] | p99 [us] | max [us] |")
    print("|---|---|---|---|---|---|")
    print(
        f"| {loop.get('steps', summary.get('steps'))} | {summary['robot_states']} "
        f"| {summary['robot_missed']} | {step['p50'] * 1e3:.0f} | {step['p99'] * 1e3:.0f} "
        f"| {step['max'] * 1e3:.0f} |"
    )


if __name__ == "__main__":
    main()
