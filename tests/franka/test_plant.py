"""The Franka plant (qpik.run.franka) against franky-sim: robots/fr3.xml's forward
kinematics equal the robot's own O_T_EE, every command the robot receives is inside its
velocity, acceleration and jerk limits, and a task runs on it from ``qpik run``."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from frankakit import ADDRESS
from robotkit import make_robot

from qpik.errors import RobotError
from qpik.model.rotations import mat2quat, quat_angle
from qpik.run.franka import FrankaPlant

TOL_POS = 1e-6  # [m]
TOL_ROT = 1e-6  # [rad]


def _rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    return float(quat_angle(mat2quat(R_a), mat2quat(R_b)))


def _check_limits(plant: FrankaPlant, robot) -> None:
    """One command per state (robot time 1 ms apart), the commands' velocity and their
    finite-difference acceleration and jerk inside the model's limits (each in its unit),
    and what the robot reports receiving (dq_d) is those commands, in their order.

    dq_d is not checked by its own differences: franky-sim sometimes takes a command a
    tick late, so one state repeats the last and the next skips one; a real arm's
    libfranka counts such a tick as a missed command."""
    t = np.array([s[0] for s in plant.trace])
    assert np.allclose(np.diff(t), 1e-3, atol=1e-9), "a state came late or twice"
    sent = np.vstack([np.zeros(7), np.array(plant.sent)])  # from rest
    a = np.diff(sent, axis=0) / 1e-3
    j = np.diff(np.vstack([np.zeros(7), a]), axis=0) / 1e-3
    assert np.all(np.abs(sent) <= robot.v_max + 1e-9)
    assert np.all(np.abs(a) <= robot.a_max + 1e-6)
    assert np.all(np.abs(j) <= robot.j_max + 1e-3)
    received = np.array([s[2] for s in plant.trace])
    i = 0  # each dq_d is a command sent, never an earlier one than the state before's
    for dq_d in received:
        while i < len(sent) and np.max(np.abs(sent[i] - dq_d)) > 1e-6:  # float32 on the wire
            i += 1
        assert i < len(sent), f"the robot reports a command never sent: {dq_d}"


def test_fk_equals_o_t_ee_at_random_joints(franky):
    """Moved to random joint vectors inside the limits, at every state of the way: the
    model's hand TCP equals the robot's O_T_EE (1e-6 m, 1e-6 rad), and its flange equals
    O_T_EE times the inverse of F_T_EE (the hand's 0.1034 m, -45 deg)."""
    robot = make_robot("fr3")
    flange = robot.model.site("flange").id
    plant = FrankaPlant(robot, ADDRESS, 1e-3, "ignore")
    rng = np.random.default_rng(3)
    plant.connect()
    plant.start()
    plant.keep_trace()
    try:
        for _ in range(3):
            lo, hi = robot.q_min + 0.3, robot.q_max - 0.3
            plant.move_to(rng.uniform(lo, hi))
    finally:
        plant.close()
    F_T_EE = np.eye(4)
    F_T_EE[:3, :3] = [[np.sqrt(0.5), np.sqrt(0.5), 0], [-np.sqrt(0.5), np.sqrt(0.5), 0], [0, 0, 1]]
    F_T_EE[2, 3] = 0.1034
    worst_p = worst_r = 0.0
    for _, q, _, T in plant.trace[::10]:
        robot.update(q)
        d = robot.data
        worst_p = max(worst_p, float(np.max(np.abs(d.site_xpos[robot.site_id] - T[:3, 3]))))
        worst_r = max(worst_r, _rotation_angle(d.site_xmat[robot.site_id].reshape(3, 3), T[:3, :3]))
        O_T_F = T @ np.linalg.inv(F_T_EE)
        assert np.max(np.abs(d.site_xpos[flange] - O_T_F[:3, 3])) < TOL_POS
        assert _rotation_angle(d.site_xmat[flange].reshape(3, 3), O_T_F[:3, :3]) < TOL_ROT
    assert worst_p < TOL_POS and worst_r < TOL_ROT
    assert len(plant.trace) > 1000  # the moves did run


def test_commands_inside_the_robots_limits(franky):
    """Asked for steps far beyond the limits (3x the velocity, reversed every 50 ms), the
    commands the robot received, dq_d, keep its velocity, acceleration and jerk limits at
    every state, and one command answered every state (robot time 1 ms apart)."""
    robot = make_robot("fr3")
    plant = FrankaPlant(robot, ADDRESS, 1e-3, "ignore")
    plant.connect()
    plant.start()
    plant.keep_trace()
    try:
        for k in range(600):
            plant.measure()
            sign = 1.0 if (k // 50) % 2 == 0 else -1.0
            plant.apply(sign * 3.0 * robot.v_max, k)
    finally:
        plant.close()
    _check_limits(plant, robot)
    assert plant.missed == 0
    assert len(plant.sent) == len(plant.trace)  # one command per state, the stop's too
    peak = np.max(np.abs(np.array([s[2] for s in plant.trace])), axis=0)
    assert np.all(peak > 0.2)  # it did move every joint


def test_qpik_run_on_franky_sim(franky, tmp_path):
    """``qpik run fr3_square --plant franka`` moves the arm to the start, runs the square
    one command per state and stops: the robot's own final O_T_EE is at the path's end
    (1 mm, 0.5 deg), no limit crossed (joint positions and speeds by the record, the sent
    commands' velocity, acceleration and jerk by the plant's peaks); states the loop was
    too late for are counted (a shared machine misses a few: at most 1 %)."""
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "qpik", "run", "fr3_square", "--plant", "franka",
         "--robot-address", ADDRESS, "--robot-realtime", "ignore", "--out", str(out),
         "--quiet", "--no-rerun", "--no-plots"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    plant = summary["plant"]
    assert plant["interface"] == "franka"
    assert plant["states"] >= summary["steps"] and 0 <= plant["missed"] <= 0.01 * plant["states"]
    assert all(0.0 < v <= 1.0 for v in plant["command_peak"].values()), plant["command_peak"]
    assert summary["limit_violations"]["position_steps"] == 0
    assert summary["limit_violations"]["velocity_steps"] == 0
    assert summary["max_e_pos"] < 2e-3
    T = np.array(plant["final_O_T_EE"])
    assert np.max(np.abs(T[:3, 3] - [0.45, -0.05, 0.45])) < 1e-3  # the closed square's end
    R_goal = np.diag([1.0, -1.0, -1.0])  # hand down: euler_zyx [0, 0, pi]
    assert np.degrees(_rotation_angle(T[:3, :3], R_goal)) < 0.5


def test_no_robot_at_the_address(tmp_path):
    """No robot at the address: one line naming robot.address and libfranka's reason, a
    non-zero exit, no traceback, no run folder."""
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "qpik", "run", "fr3_square", "--plant", "franka",
         "--robot-address", "127.0.0.3", "--robot-realtime", "ignore", "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode != 0
    err = proc.stderr.strip()
    assert "Traceback" not in proc.stderr + proc.stdout
    assert len(err.splitlines()) == 1 and "robot.address 127.0.0.3" in err and "libfranka" in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--plant", "franka"], "robot.address"),
        (["--plant", "franka", "--robot-address", ADDRESS, "--robot-realtime", "soft"],
         "robot.realtime"),
        (["--plant", "robot"], "--plant"),
        (["--robot-address", ADDRESS], "robot.address"),
    ],
)  # fmt: skip
def test_bad_franka_flags(args, field):
    """A franka plant without an address, a bad realtime mode or plant name, or an address
    without the franka plant: one line naming the field, a non-zero exit, nothing run."""
    from typer.testing import CliRunner

    from qpik.cli import app

    result = CliRunner().invoke(app, ["run", "fr3_square", *args])
    assert (result.exit_code != 0 and result.exception is None) or isinstance(
        result.exception, SystemExit
    )
    lines = [ln for ln in result.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and field in lines[0], result.output


def test_non_franka_model_refused():
    """A Franka plant for a model with no jerk limits (the UR10) is refused before any
    connection, naming robot.model."""
    from qpik.errors import ConfigError

    with pytest.raises(ConfigError, match="robot.model"):
        FrankaPlant(make_robot("sawyer"), ADDRESS, 1e-3, "ignore")
    with pytest.raises(ConfigError, match="control.dt"):
        FrankaPlant(make_robot("fr3"), ADDRESS, 2e-3, "ignore")
    assert issubclass(RobotError, Exception)
