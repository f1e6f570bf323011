"""``qpik serve --plant franka`` against franky-sim, as users run it: a real service
process on loopback, the Python client, the robot's clock pacing the loop; a pose goal
reached by the robot's own O_T_EE, a robot that vanishes, and resume."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from frankakit import ADDRESS
from servicekit import Proc, descendants, endpoint, free_port, wait_until

from qpik.model.rotations import eul2quat, quat_angle

HAND_DOWN = [0.0, 0.0, math.pi]  # euler_zyx [z, y, x]: the hand pointing down


@pytest.fixture(scope="module")
def franka_service(franky, tmp_path_factory):
    """``qpik serve fr3_square --plant franka`` on a free port, on franky-sim, one for
    the tests of this module in their order (the last one ends it); killed at the end.
    Returns (process, client)."""
    from qpik.client import Client

    port = free_port()
    proc = Proc(
        [
            "serve",
            "fr3_square",
            "--plant",
            "franka",
            "--robot-address",
            ADDRESS,
            "--robot-realtime",
            "ignore",
            "--listen",
            endpoint(port),
        ],
        tmp_path_factory.mktemp("franka_service"),
    )
    client = None
    try:
        proc.wait_for("listening")
        client = Client("arm", [endpoint(port)])
        yield proc, client
    finally:
        if client is not None:
            client.close()
        proc.kill()


def test_pose_goal_on_franky_sim(franka_service):
    """A pose goal through the service is reached: the published state within 1 mm and
    0.5 deg; the robot's states are counted, and those no command answered agree with the
    loop's own counts of its steps and skipped periods (a loaded machine overruns a period
    now and then: counted; the benchmark measures how often)."""
    _, arm = franka_service
    goal = [0.5, 0.1, 0.4]
    reply = arm.move_to(goal, euler_zyx=HAND_DOWN, duration=1.5, wait=True, timeout=120)
    assert reply["outcome"]["status"] == "reached"
    state = arm.status()
    assert np.linalg.norm(np.subtract(state["position"], goal)) < 1e-3
    assert quat_angle(eul2quat(np.array(HAND_DOWN)), np.array(state["quat"])) < math.radians(0.5)
    robot = wait_until(lambda: arm.status()["robot"], 10.0)
    assert robot["controlling"] and robot["states"] > 1500
    # The robot's counts against the loop's own (read later: both only grow). Each state
    # is answered by a step or missed, and a missed state is a period the loop skipped.
    # How many are missed depends on the machine's load, so no share of them is asserted.
    loop = arm.status()["loop"]
    assert 0 <= robot["missed"] <= loop["skipped"]
    assert robot["states"] - robot["missed"] <= loop["steps"]


def _peaks_inside(arm) -> dict:
    """The robot dict of the state, after the peaks of what the robot received are
    reported inside every limit (velocity, acceleration, jerk as fractions of the
    model's). The commands as sent keep inside too while every one arrives on time; after
    a late one, the next is limited against what the robot has (not against the one it
    missed), so two sent commands in a row may differ by more than one period allows."""
    robot = wait_until(lambda: arm.status()["robot"], 10.0)
    assert set(robot["peak"]) == {"velocity", "acceleration", "jerk"}
    assert robot["late"] > 0 or all(0.0 <= v <= 1.0 for v in robot["peak"].values()), robot
    # ... and what the robot received, read off its own dq_d state by state
    received = {k: robot.get(k) for k in ("received_peak", "late", "missed", "longest_miss")}
    assert all(0.0 <= v <= 1.0 for v in robot["received_peak"].values()), received
    assert robot["overshoot"] <= 0.0 and robot["on_time"] > 1000
    return robot


def test_every_request_on_franky_sim(franka_service):
    """On the Franka: a joint goal, a twist stream, a task, configure, stop, estop and
    resume all do what they do on a simulation, and no command sent in the whole session
    left the velocity, acceleration or jerk limits (estop's zero is braked, not a jump)."""
    _, arm = franka_service
    q = np.array(arm.status()["q"])
    target = q + np.array([0.2, -0.1, 0.1, 0.15, -0.1, 0.1, 0.2])
    reply = arm.move_joints(target.tolist(), duration=1.5, retime=True, wait=True, timeout=120)
    assert reply["outcome"]["status"] == "reached"
    assert np.max(np.abs(np.array(arm.status()["q"]) - target)) < 5e-3
    p0 = np.array(arm.status()["position"])
    for _ in range(30):  # 0.05 m/s along y for about 0.6 s (one twist every 20 ms)
        arm.servo([0.0, 0.05, 0.0], [0.0, 0.0, 0.0])
        wait_until(lambda: True, 0.02)
    moved = wait_until(lambda: arm.status()["mode"] == "hold" and arm.status()["position"], 10)
    assert np.array(moved)[1] - p0[1] > 0.005  # it moved along +y
    assert arm.configure(law={"gain": 8.0})["ok"]
    reply = arm.run_task("fr3_square", wait=True, timeout=180)
    assert reply["outcome"]["status"] == "done"
    arm.move_joints(target.tolist(), duration=1.0, retime=True)
    wait_until(lambda: arm.status()["mode"] == "joints", 10)
    arm.stop()  # braked to rest within the limits, then hold
    assert wait_until(lambda: arm.status()["mode"] == "hold", 10)
    arm.move_joints(q.tolist(), duration=1.0, retime=True)
    wait_until(lambda: arm.status()["mode"] == "joints", 10)
    arm.estop()
    assert wait_until(lambda: arm.status()["mode"] == "estop", 10)
    arm.resume()
    assert wait_until(lambda: arm.status()["mode"] == "hold", 10)
    _peaks_inside(arm)


def test_gripper_on_franky_sim(franka_service):
    """The hand through the service: homing, a move to a width (within 3 mm), a grasp
    that holds, its state in the stream; a second command while one runs, and a move
    without a width, are refused in one line."""
    from qpik.client import RequestError

    _, arm = franka_service
    assert arm.gripper("homing", wait=True)["result"] is True
    assert arm.gripper("move", width=0.06, wait=True)["result"] is True
    # The stream's state may predate the fingers' rest (franky-sim answers a move once
    # the width changes under 10 um a tick, and creeps on for a while after): wait for it.
    seen: list[dict] = []

    def at_width() -> dict | bool:
        seen.append(g := arm.status()["gripper"])
        return g["last"]["action"] == "move" and abs(g["width"] - 0.06) < 3e-3 and g

    try:
        hand = wait_until(at_width, 10)
    except AssertionError:
        raise AssertionError(f"the hand is not at 0.06 m: {seen[-1]}") from None
    assert hand["max_width"] > 0.07
    assert arm.gripper("move", width=0.01)["ok"]
    with pytest.raises(RequestError, match="running"):
        arm.gripper("move", width=0.05)
    # Done when the stream shows the fingers there (a state may predate the request).
    wait_until(lambda: (g := arm.status()["gripper"])["busy"] is None and g["width"] < 0.015, 20)
    with pytest.raises(RequestError, match="width"):
        arm.gripper("grasp")
    assert arm.gripper("grasp", width=0.03, force=30.0, wait=True)["result"] is True
    hand = wait_until(lambda: (g := arm.status()["gripper"])["last"]["action"] == "grasp" and g, 10)
    assert hand["is_grasped"] and hand["last"]["ok"] and abs(hand["width"] - 0.03) < 5e-3


def test_robot_killed_then_resume(franka_service, franky):
    """franky-sim killed under a running service: the service enters robot_error with
    libfranka's reason in one line and keeps answering; with the robot back, resume
    recovers it and a goal is reached again; SIGTERM then ends the service with exit 0
    and leaves none of its processes behind."""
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
    children = descendants(proc.popen.pid)  # the loop and the hand's process
    assert any("-m qpik.service.loop" in c for c in children.values())
    assert any("qpik.service.robot.gripper" in c for c in children.values())
    proc.signal(signal.SIGTERM)
    assert proc.wait(60) == 0, proc.output

    def gone() -> bool:  # a resource tracker ends a moment after its last user
        return not [pid for pid in children if Path(f"/proc/{pid}").exists()]

    wait_until(gone, 10.0)  # nothing left behind


def test_serve_without_a_robot():
    """``qpik serve --plant franka`` with no robot at the address: one error line naming
    robot.address, a non-zero exit, no traceback."""
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "qpik",
            "serve",
            "fr3_square",
            "--plant",
            "franka",
            "--robot-address",
            "127.0.0.3",
            "--robot-realtime",
            "ignore",
            "--listen",
            endpoint(free_port()),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode != 0
    out = proc.stdout + proc.stderr
    assert "Traceback" not in out
    assert "robot.address 127.0.0.3" in out and "libfranka" in out
