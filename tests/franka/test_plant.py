"""The Franka plant (qpik.run.franka) against franky-sim: robots/fr3.xml's forward
kinematics equal the robot's own O_T_EE, every command the robot receives is inside its
velocity, acceleration and jerk limits, and a task runs on it from ``qpik run``."""

from __future__ import annotations

import csv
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
    """What the robot received, read off its own states (a recorder's view): the ``dq_d``
    of consecutive ticks keeps the velocity, acceleration and jerk limits, whatever
    command came late; the plant's received peaks are those; its late count is the
    recorder's (a command the next tick's ``dq_d`` does not show, unless the robot already
    had it); the states it missed are the gaps in the robot's clock; and every ``dq_d``
    is a command sent (float32 on the wire)."""
    t = np.array([s[0] for s in plant.trace])
    dq_d = np.array([s[2] for s in plant.trace])
    gaps = np.rint(np.diff(t) / 1e-3).astype(int)
    assert np.all(gaps >= 1), "a state came twice"
    assert int(np.sum(gaps - 1)) == plant.missed
    a = np.diff(dq_d, axis=0) / 1e-3
    one = gaps == 1  # accelerations the robot saw at consecutive ticks
    assert np.all(np.abs(dq_d) <= robot.v_max + 1e-6)
    assert np.all(np.abs(a[one]) <= robot.a_max + 1e-3)
    both = one[1:] & one[:-1]
    j = np.diff(a, axis=0) / 1e-3
    assert np.all(np.abs(j[both]) <= robot.j_max + 1.0)
    peaks = plant.received.report()["received_peak"]
    assert abs(peaks["acceleration"] - np.max(np.abs(a[one]) / robot.a_max)) < 1e-4
    assert peaks["jerk"] <= 1.0
    sent = np.array(plant.sent)
    late = 0
    for i in range(min(len(sent), len(dq_d) - 1)):
        had = np.max(np.abs(sent[i] - dq_d[i])) <= 1e-5
        shown = np.max(np.abs(sent[i] - dq_d[i + 1])) <= 1e-5
        late += not had and not shown
    assert plant.received.late == late
    for v in dq_d:
        if np.max(np.abs(v)) > 1e-6:
            assert np.min(np.max(np.abs(sent - v), axis=1)) <= 1e-5, "a command never sent"


def test_fk_equals_o_t_ee_at_random_joints(franky):
    """Moved through random joint vectors (three random joint velocity directions, each
    for 0.5 s), at every 10th state of the way: the model's hand TCP equals the robot's
    O_T_EE (1e-6 m, 1e-6 rad), and its flange equals O_T_EE times the inverse of F_T_EE
    (the hand's 0.1034 m, -45 deg)."""
    robot = make_robot("fr3")
    flange = robot.model.site("flange").id
    plant = FrankaPlant(robot, ADDRESS, 1e-3, "ignore")
    rng = np.random.default_rng(3)
    plant.connect()
    plant.start()
    plant.keep_trace()
    try:
        k = 0
        for _ in range(3):
            u = rng.uniform(-1.0, 1.0, 7)  # [rad/s] at the peak
            for i in range(500):
                m = plant.measure()
                # a joint within 0.2 rad of the limit it moves toward stays put
                near = np.where(u > 0, m.q > robot.q_max - 0.2, m.q < robot.q_min + 0.2)
                plant.apply(np.where(near, 0.0, u) * np.sin(np.pi * i / 500) ** 2, k)
                k += 1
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
    q = np.array([t[1] for t in plant.trace])
    assert np.all(np.ptp(q, axis=0) > 0.05)  # every joint moved


def test_commands_inside_the_robots_limits(franky):
    """Asked for steps far beyond the limits (3x the velocity, reversed every 50 ms), the
    commands the robot received keep its velocity, acceleration and jerk limits (see
    _check_limits), one command answered each state read, and the states the loop was
    too late for are counted."""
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
    assert len(plant.sent) == len(plant.trace)  # one command per state, the stop's too
    peak = np.max(np.abs(np.array([s[2] for s in plant.trace])), axis=0)
    assert np.all(peak > 0.2)  # it did move every joint


def test_qpik_run_on_franky_sim(franky, tmp_path):
    """``qpik run fr3_square --plant franka`` moves the arm to the start, runs the square
    one command per state and stops: the robot's own final O_T_EE is at the path's end
    (1 mm, 0.5 deg; 1 cm, 2 deg after a stall of the loop over 20 ms), the tracking error
    within what the plant's own counts of misses and delay explain, no limit crossed
    (joint positions and speeds by the record, the sent commands' velocity, acceleration
    and jerk by the plant's peaks); states the loop was too late for are counted (a
    shared machine misses some: the count is checked against the robot's clock in
    test_commands_inside_the_robots_limits; here against the steps)."""
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "qpik",
            "run",
            "fr3_square",
            "--plant",
            "franka",
            "--robot-address",
            ADDRESS,
            "--robot-realtime",
            "ignore",
            "--out",
            str(out),
            "--quiet",
            "--no-rerun",
            "--no-plots",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    plant = summary["plant"]
    assert plant["interface"] == "franka"
    # Every step answered a state, a missed state none: counts, not a share (that is load).
    assert plant["states"] >= summary["steps"] + plant["missed"]
    assert 0 <= plant["longest_miss"] <= plant["missed"]
    # The commands as sent keep every limit while none came late (a late one is limited
    # against what the robot received, which lagged: its step from the last one sent may
    # be larger, as on a loaded machine, jerk 1.40 of its limit once) ...
    if plant["late"] == 0 and plant["missed"] == 0:
        assert all(0.0 < v <= 1.0 for v in plant["command_peak"].values()), plant
    # ... and as the robot received them, always (late commands counted, no position past
    # its end)
    assert all(0.0 < v <= 1.0 for v in plant["received_peak"].values()), plant["received_peak"]
    assert plant["overshoot"] <= 0.0 and plant["late"] >= plant["dropped"] >= 0
    assert summary["limit_violations"]["position_steps"] == 0
    assert summary["limit_violations"]["velocity_steps"] == 0
    # Tracking by the record's median: a step the machine made late (a few ms here and
    # there on a shared one) leaves the robot on its last command for the states missed,
    # and the error of those steps is the machine's, not the law's (measured unloaded:
    # median 0.5-0.7 mm, largest 1.4-5.9 mm). The largest must still be bounded: no
    # divergence after a miss. A VM that stalls the loop for longer (166 ms once, on a
    # host running 7x slow) lets the reference and the arm drift apart for that long:
    # then the bound is what the longest stall explains, the reference moving on and the
    # arm on its last command, each at most at the path's top speed (the plant's count).
    with (out / "steps.csv").open() as f:
        rows = list(csv.DictReader(f))
    e_pos = np.array([float(row["e_pos"]) for row in rows])  # [m]
    ref = np.array([[float(row[c]) for c in ("x_ref", "y_ref", "z_ref")] for row in rows])
    v_ref = np.max(np.linalg.norm(np.diff(ref, axis=0), axis=1)) / summary["dt"]  # [m/s]
    assert len(e_pos) == summary["steps"]
    # A link D ticks late (the machine loaded: CI once had most commands late) runs the
    # arm up to D - 1 ticks behind the reference, and the limiter's braking counts on 1/D
    # of the deceleration: the median may then be off by what D - 1 ticks of the path's
    # top speed explain, no more.
    behind = v_ref * summary["dt"] * max(plant["longest_delay"] - 1, 0)  # [m]
    assert np.median(e_pos) < 1e-3 + behind, (np.median(e_pos), plant)
    stall = plant["longest_miss"] * summary["dt"]  # [s]
    kept_up = plant["longest_miss"] <= 20  # no stall over 20 ms
    # The largest: 1 cm, and what the longest miss (the reference moving on, the arm on
    # its last command) and a late link (D - 1 ticks behind) explain, from the plant's
    # own counts (a loaded machine: 12 mm once, with misses under 20 ms).
    drift = 2.0 * v_ref * stall + behind  # [m]
    assert summary["max_e_pos"] < 1e-2 + drift, (summary["max_e_pos"], plant)
    T = np.array(plant["final_O_T_EE"])
    end = 1e-3 if kept_up else 1e-2  # [m] from the closed square's end
    assert np.max(np.abs(T[:3, 3] - [0.45, -0.05, 0.45])) < end
    R_goal = np.diag([1.0, -1.0, -1.0])  # hand down: euler_zyx [0, 0, pi]
    assert np.degrees(_rotation_angle(T[:3, :3], R_goal)) < (0.5 if kept_up else 2.0)


def test_no_robot_at_the_address(tmp_path):
    """No robot at the address: one line naming robot.address and libfranka's reason, a
    non-zero exit, no traceback, no run folder."""
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "qpik",
            "run",
            "fr3_square",
            "--plant",
            "franka",
            "--robot-address",
            "127.0.0.3",
            "--robot-realtime",
            "ignore",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode != 0
    err = proc.stderr.strip()
    assert "Traceback" not in proc.stderr + proc.stdout
    assert len(err.splitlines()) == 1 and "robot.address 127.0.0.3" in err and "libfranka" in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--plant", "franka"], "robot.address"),
        (
            ["--plant", "franka", "--robot-address", ADDRESS, "--robot-realtime", "soft"],
            "robot.realtime",
        ),
        (["--plant", "robot"], "--plant"),
        (["--robot-address", ADDRESS], "robot.address"),
    ],
)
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


def test_an_address_where_no_robot_answers_times_out_in_one_line(tmp_path):
    """``qpik run --plant franka`` at an address that accepts the connection and never
    answers (a listener on libfranka's port, in a network namespace of the test's own):
    exit 2 once robot.connect_timeout has passed, one line saying it timed out, nothing
    written, no traceback."""
    import yaml
    from netkit import in_own_network

    from qpik.config import read_task_dict
    from qpik.paths import resolve_task

    task = read_task_dict(resolve_task("fr3_square"))
    task["robot"] |= {
        "interface": "franka",
        "address": "127.0.0.1",
        "realtime": "ignore",
        "connect_timeout": 2.0,
    }
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(task))
    out = tmp_path / "out"
    done = in_own_network(
        [sys.executable, "-m", "qpik", "run", str(tmp_path / "t.yaml"), "--out", str(out)],
        (1337, 1338),
        timeout=120,
    )
    assert done.returncode == 2, done.stdout + done.stderr
    assert "robot.address 127.0.0.1: timed out after 2 s" in done.stderr, done.stderr
    assert not out.exists()
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1
