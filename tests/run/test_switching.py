"""Controller switching (as ros_control's switch_controller) in the physics loop."""

from __future__ import annotations

import json

import numpy as np
import pytest
from robotkit import make_robot
from typer.testing import CliRunner

from qpik import ConfigError, load_task
from qpik.cli import app
from qpik.run.switching import ControllerManager, JointTrajectoryController, SwitchRequest

TASK = "ur10_physics_switching"


@pytest.fixture(scope="module")
def scripted():
    return load_task(TASK).run()


def test_the_script_runs_the_seed_sequence(scripted):
    """Move to the start with the position controller, IK velocity control, then hold; a
    strict request with an unknown name changes nothing, a best-effort one skips it."""
    ph = scripted.physics
    events = ph.events
    assert [e.started for e in events] == [["move_to_start"], ["ik_velocity"], [], ["hold"]]
    assert [e.ok for e in events] == [True, True, False, True]
    assert "hld" in events[2].message and "extra" in events[3].message
    names = [*ph.controllers, "none"]
    active = [names[i] for i in ph.active]
    dt = scripted.reference.dt
    assert set(active[: round(2.5 / dt)]) == {"move_to_start"}
    assert set(active[round(2.5 / dt) : round(8.5 / dt)]) == {
        "ik_velocity"
    }  # the typo changed nothing
    assert set(active[round(8.5 / dt) :]) == {"hold"}


def test_switching_makes_no_command_jump(scripted):
    """Each controller starts from the measured state and the last command: the command
    changes by at most 5 rad/s^2 x dt per step over the whole run, switches included."""
    dt = scripted.reference.dt
    jumps = np.abs(np.diff(scripted.qd, axis=0))
    assert jumps.max() <= 5.0 * dt
    assert np.all(np.abs(scripted.qd) <= scripted.robot.v_max + 1e-12)


def test_position_controller_arrives_and_ik_tracks(scripted):
    """The position controller reaches the IK start (its integral beats the servos'
    gravity drift); the IK phase tracks the square within 15 mm."""
    dt = scripted.reference.dt
    task = load_task(TASK)
    q_switch = scripted.q[round(2.5 / dt)]
    assert np.abs(q_switch - task.q0).max() < 2e-3  # [rad]
    assert scripted.e_pos[round(2.5 / dt) : round(8.5 / dt)].max() < 0.015  # [m]


def test_manager_strict_and_best_effort():
    """strict: an unknown name rejects the whole request; best_effort: skips it."""
    robot = make_robot("ur10")
    a = JointTrajectoryController("a", robot, None, 0.5)
    b = JointTrajectoryController("b", robot, None, 0.5)
    mgr = ControllerManager([a, b], [])
    q, v = np.zeros(6), np.zeros(6)
    assert mgr.switch(["a"], [], "strict", q, v, 0, 0.0).ok
    event = mgr.switch(["b", "nope"], ["a"], "strict", q, v, 1, 0.001)
    assert not event.ok and mgr.active is a
    event = mgr.switch(["b", "nope"], ["a"], "best_effort", q, v, 2, 0.002)
    assert event.ok and event.started == ["b"] and mgr.active is b
    mgr.switch([], ["b"], "strict", q, v, 3, 0.003)
    np.testing.assert_array_equal(mgr.step(q, v, 4, 0.004), 0.0)  # none active: zero velocity


def test_requests_apply_at_their_step(scripted):
    """SwitchRequest times map to the first control step at or after them."""
    robot = make_robot("ur10")
    mgr = ControllerManager(
        [JointTrajectoryController("a", robot, None, 0.5)], [SwitchRequest(0.0025, ("a",))]
    )
    q = np.zeros(6)
    for k in range(4):
        mgr.step(q, q, k, k * 0.001)
    assert mgr.events[0].step == 3


def test_results_record_the_switches(tmp_path):
    """steps.csv names the active controller per step; summary.json lists the switches."""
    out = tmp_path / "sw"
    result = CliRunner().invoke(app, ["run", TASK, "--out", str(out), "--no-plots"])
    assert result.exit_code == 0, result.output
    header, first = (out / "steps.csv").read_text().splitlines()[:2]
    col = header.split(",").index("controller")
    assert first.split(",")[col] == "move_to_start"
    summary = json.loads((out / "summary.json").read_text())
    assert [s["ok"] for s in summary["physics"]["switches"]] == [True, True, False, True]


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"simulation.type": "kinematic"}, "physics"),
        (
            {
                "simulation.script.controllers": [
                    {"name": "x", "type": "ik"},
                    {"name": "x", "type": "ik"},
                ]
            },
            "unique",
        ),
        ({"simulation.initial_q": [0.0, 0.0]}, "simulation.initial_q"),
    ],
)
def test_bad_scripts_are_one_line_errors(override, message):
    """A script without physics, duplicate names, a wrong initial_q: one-line errors."""
    with pytest.raises(ConfigError, match=message) as info:
        load_task(TASK, override).run()
    assert "\n" not in str(info.value)


def test_a_script_too_long_for_its_control_step_is_refused():
    """A switching script of 1e5 s at 1 kHz would need 1e8 steps: a one-line error."""
    with pytest.raises(ConfigError, match="simulation.script.duration"):
        load_task(TASK, {"simulation.script.duration": 1e5}).run()
