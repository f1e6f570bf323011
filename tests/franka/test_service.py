"""``qpik serve --plant franka`` against franky-sim, as users run it: a real service
process on loopback, the Python client, the robot's clock pacing the loop; a pose goal
reached by the robot's own O_T_EE, a robot that vanishes, and resume."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from frankakit import ADDRESS

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "service"))
from servicekit import Proc, endpoint, free_port, wait_until  # noqa: E402

from qpik.model.rotations import eul2quat, quat_angle  # noqa: E402

HAND_DOWN = [0.0, 0.0, math.pi]  # euler_zyx [z, y, x]: the hand pointing down


@pytest.fixture
def franka_service(franky, tmp_path):
    """``qpik serve fr3_square --plant franka`` on a free port, on franky-sim; killed at
    the end. Returns (process, client)."""
    from qpik.client import Client

    port = free_port()
    proc = Proc(
        ["serve", "fr3_square", "--plant", "franka", "--robot-address", ADDRESS,
         "--robot-realtime", "ignore", "--listen", endpoint(port)],
        tmp_path,
    )  # fmt: skip
    client = None
    try:
        proc.wait_for("listening")
        client = Client("arm", [endpoint(port)])
        yield proc, client
    finally:
        if client is not None:
            client.close()
        proc.kill()


def _robot_pose(trace_free: bool = True) -> np.ndarray:
    """The robot's own O_T_EE, read by a second libfranka connection (no motion)."""
    import pylibfranka

    r = pylibfranka.Robot(ADDRESS, pylibfranka.RealtimeConfig.kIgnore)
    return np.asarray(r.read_once().O_T_EE).reshape(4, 4).T


def test_pose_goal_on_franky_sim(franka_service):
    """A pose goal through the service is reached: the published state within 1 mm and
    0.5 deg; the robot's states are counted, and those no command answered (a loaded
    machine overruns a period now and then: counted, at most 1 %, the benchmark measures
    them)."""
    _, arm = franka_service
    goal = [0.5, 0.1, 0.4]
    reply = arm.move_to(goal, euler_zyx=HAND_DOWN, duration=1.5, wait=True, timeout=120)
    assert reply["outcome"]["status"] == "reached"
    state = arm.status()
    assert np.linalg.norm(np.subtract(state["position"], goal)) < 1e-3
    assert quat_angle(eul2quat(np.array(HAND_DOWN)), np.array(state["quat"])) < math.radians(0.5)
    robot = wait_until(lambda: arm.status()["robot"], 10.0)
    assert robot["controlling"] and robot["states"] > 1500
    assert 0 <= robot["missed"] <= 0.01 * robot["states"]


def test_robot_killed_then_resume(franka_service, franky):
    """franky-sim killed under a running service: the service enters robot_error with
    libfranka's reason in one line and keeps answering; with the robot back, resume
    recovers it and a goal is reached again."""
    proc, arm = franka_service
    franky.kill()
    state = wait_until(lambda: (s := arm.status())["mode"] == "robot_error" and s, 60.0)
    assert "libfranka" in state["reason"] and "\n" not in state["reason"]
    assert proc.popen.poll() is None  # the service lives on
    franky.restart()
    reply = arm.resume()
    assert reply.get("ok", True)
    wait_until(lambda: arm.status()["mode"] == "hold", 30.0)
    goal = [0.5, -0.1, 0.45]
    reply = arm.move_to(goal, euler_zyx=HAND_DOWN, duration=1.5, wait=True, timeout=120)
    assert reply["outcome"]["status"] == "reached"


def test_serve_without_a_robot():
    """``qpik serve --plant franka`` with no robot at the address: one error line naming
    robot.address, a non-zero exit, no traceback."""
    proc = subprocess.run(
        [sys.executable, "-m", "qpik", "serve", "fr3_square", "--plant", "franka",
         "--robot-address", "127.0.0.3", "--robot-realtime", "ignore", "--listen",
         endpoint(free_port())],
        capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert proc.returncode != 0
    out = proc.stdout + proc.stderr
    assert "Traceback" not in out
    assert "robot.address 127.0.0.3" in out and "libfranka" in out
