"""The service's reliability classes the outside testers found: a configure that dropped
the stack, a request that ended the loop, replies that said ok when nothing happened, a
goal too fast for the limits, two clients at once, a last command that was not zero.
The loop stepped by hand (no process) where that shows the class; real processes on
loopback where the class is the service's."""

from __future__ import annotations

import csv
import signal

import numpy as np
import pytest
from servicekit import serve, wait_loop, wait_until

from qpik.client import RequestError
from qpik.config import ServiceTaskConfig, parse_task_config
from qpik.service.loop.process import Loop
from qpik.service.spec import load_service
from qpik.service.wire import messages as m
from qpik.service.wire.ring import StepRing
from qpik.stack.controller import StackController


@pytest.fixture
def stack_loop():
    """The Sawyer stack (tool, elbow, posture) served on the kinematic plant, stepped by hand."""
    spec = load_service("sawyer_stack_qp", {"simulation.type": "kinematic"})
    ring = StepRing(7, tasks=3)
    loop = Loop(spec, ring)
    loop.stepper.reset()
    yield loop
    ring.close()


def _steps(loop: Loop, k0: int, n: int) -> int:
    for k in range(k0, k0 + n):
        loop.stepper.step(k)
        if loop._build is not None:
            loop._advance_build()
    return k0 + n


def test_a_configure_keeps_the_stack_and_its_frame_tasks(stack_loop):
    """configure {tasks: {elbow: {weight: 2}}} on a served stack: the loop's new controller
    is a stack with the elbow's weight changed (the builder the service's checks use), and
    a goal for the elbow's frame task runs on it afterwards."""
    loop, d = stack_loop, stack_loop.driver
    data = {**loop.spec.data}
    data["tasks"] = [dict(t) for t in data["tasks"]]
    next(t for t in data["tasks"] if t["name"] == "elbow")["weight"] = 2.0
    task = parse_task_config(data, "configure", ServiceTaskConfig)
    loop.post(m.Configure(task, 0.05), 7)
    k = _steps(loop, 0, 10)
    assert isinstance(d.controller, StackController)
    assert next(t for t in d.controller.tasks if t.name == "elbow").weight == 2.0
    assert [o for o in d.outcomes if o.rid == 7] == [m.Outcome(7, True, "", "hold")]
    r = d.controller.robot
    frame = next(t for t in d.controller.tasks if t.name == "elbow").frame
    r.update(loop.stepper.measurement.q)
    p0, quat0 = frame.position.copy(), frame.quat()
    from qpik.reference import waypoint_reference

    ref = waypoint_reference(
        np.array([p0, p0 + [0, 0, -0.01]]), np.array([quat0, quat0]), np.array([0.5]), loop.dt
    )
    loop.post(
        m.PoseGoal(1, (ref.position, ref.quat, ref.linear_velocity, ref.angular_velocity), "elbow"),
        8,
    )
    _steps(loop, k, 5)
    assert d.mode == "pose" and d.goal.status == "active"
    assert [o.ok for o in d.outcomes if o.rid == 8] == [True]


def test_a_request_that_fails_inside_the_loop_is_refused_and_the_loop_runs_on(stack_loop):
    """A goal naming a frame task the controller does not have (a race the service's
    checks cannot see) fails with a one-line reason in its outcome and an error event;
    the driver stays in its mode and the loop keeps stepping."""
    loop, d = stack_loop, stack_loop.driver
    ref = loop.driver.controller  # anything: the request fails before it is read
    loop.post(
        m.PoseGoal(
            3,
            (np.zeros((2, 3)), np.tile([1.0, 0, 0, 0], (2, 1)), np.zeros((2, 3)), np.zeros((2, 3))),
            "wrist",
        ),
        9,
    )
    k = _steps(loop, 0, 3)
    (outcome,) = [o for o in d.outcomes if o.rid == 9]
    assert not outcome.ok and "wrist" in outcome.message and "\n" not in outcome.message
    assert outcome.mode == "hold" and d.goal.status == "failed"
    assert any(e["event"] == "error" for e in d.events)
    _steps(loop, k, 3)
    assert d.mode == "hold" and ref is d.controller


def test_a_fault_of_qpiks_own_in_a_step_latches_estop_with_a_zero_command(stack_loop, monkeypatch):
    """A mode whose step raises (a bug, not a request): the driver latches estop with the
    reason in one line and commands exactly zero; resume holds again."""
    loop, d = stack_loop, stack_loop.driver
    _steps(loop, 0, 2)
    hold = d.modes.controllers["hold"]

    def broken(*args):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(hold, "step", broken)
    cmd = loop.stepper.step(2)
    assert d.mode == "estop" and "internal error in hold: ZeroDivisionError: boom" in d.reason
    assert not cmd.any()
    monkeypatch.undo()
    d.post(m.Resume())
    loop.stepper.step(3)
    assert d.mode == "hold"


def test_the_loop_ends_on_a_command_of_exactly_zero(stack_loop):
    """Once finishing, every command is exactly zero, whatever the mode was doing."""
    loop, d = stack_loop, stack_loop.driver
    d.last[:] = 0.3
    d.post(m.JointGoal(1, loop.robot.q_home() + 0.2, 1.0))
    _steps(loop, 0, 20)
    assert np.any(loop.stepper.last_command)
    d.finishing = True
    assert not loop.stepper.step(20).any() and not d.last.any()


def test_a_joint_goal_too_fast_for_the_limits_is_refused_or_retimed(launch, clients):
    """2.7 rad in 0.4 s: refused in one line naming the joint and the shortest duration;
    with retime the goal is accepted, its reply says the duration it takes, and it is
    reached. Every reply says the mode the loop left the arm in."""
    _, port = serve(launch, "--plant", "kinematic")
    arm = clients(port)
    q = np.array(arm.status()["q"])
    goal = q + [0.0, 0.0, -2.7, 0.0, 0.0, 0.0]
    goal[2] = max(goal[2], -3.0)
    with pytest.raises(RequestError, match=r"joints.duration: 0.4 s is too short: elbow_joint"):
        arm.request("joints", {"q": goal.tolist(), "duration": 0.4})
    reply = arm.request("joints", {"q": goal.tolist(), "duration": 0.4, "retime": True})
    assert reply["mode"] == "joints" and reply["duration"] > 0.4
    done = arm.wait(reply["goal"], timeout=30)
    assert done["status"] == "reached"
    assert arm.hold()["mode"] == "hold" and arm.stop()["mode"] == "stop"


def test_resume_while_the_robot_is_still_gone_says_so(launch, clients):
    """A remote robot that went silent: resume while it still is replies with the reason
    and the mode it left (robot_stale), not ok."""
    from servicekit import free_port

    robot_port = free_port()
    robot = launch("robot-sim", "--listen", f"tcp/127.0.0.1:{robot_port}", ready="robot-sim")
    _, port = serve(launch, "--plant", "remote", "--connect", f"tcp/127.0.0.1:{robot_port}")
    arm = clients(port)
    wait_loop(arm, 0.2)
    robot.kill()
    wait_until(lambda: arm.status()["mode"] == "robot_stale", 10.0)
    # On a loaded machine the killed robot's last states can reach the service after it
    # went stale (0.25 s of silence), and a resume then would rightly find it heard from:
    # let 0.5 s of the loop's own time pass, so that nothing of the robot is left to come.
    wait_loop(arm, 0.5)
    with pytest.raises(RequestError, match="resume: the robot is still silent.*robot_stale"):
        arm.resume()
    assert arm.status()["mode"] == "robot_stale"


def test_one_client_commands_at_a_time(launch, clients):
    """Two clients: the first to move owns the command; the second's servo and move are
    refused naming the owner, its stop is not (and ends the ownership), after which it
    may command; release hands the command over at once."""
    _, port = serve(launch, "--plant", "kinematic")
    a, b = clients(port), clients(port)
    a.servo([0.01, 0.0, 0.0])
    with pytest.raises(RequestError, match=f"servo: refused: client '{a.client_id}'"):
        b.servo([-0.01, 0.0, 0.0])
    with pytest.raises(RequestError, match=f"client '{a.client_id}' is commanding"):
        b.hold()
    assert b.stop()["ok"]  # open to all, and the command is free again
    b.hold()
    with pytest.raises(RequestError, match=f"client '{b.client_id}'"):
        a.hold()
    with pytest.raises(RequestError, match="release: client .* owns the command"):
        a.release()
    b.release()
    assert a.hold()["mode"] == "hold"


def test_sigterm_while_moving_ends_on_a_zero_command(launch, clients, tmp_path):
    """SIGTERM while a twist stream moves the arm (MuJoCo physics, where holding takes a
    command against gravity): the final state and the recording's last row command exactly
    0 rad/s on every joint, and the service says it is at rest."""
    rec = tmp_path / "rec"
    proc, port = serve(launch, "--record", str(rec))
    arm = clients(port)
    finals = []
    arm.subscribe(lambda s: finals.append(s) if s.get("final") else None)
    for _ in range(20):
        arm.servo([0.05, 0.0, 0.0])
        wait_loop(arm, 0.02)
    proc.signal(signal.SIGTERM)
    assert proc.wait() == 0
    assert "(at rest)" in proc.output
    rows = list(csv.DictReader((rec / "steps.csv").open()))
    last = rows[-1]
    assert all(float(v) == 0.0 for key, v in last.items() if key.startswith("qd_"))
    assert any(float(v) != 0.0 for r in rows for key, v in r.items() if key.startswith("qd_"))
    if finals:
        assert finals[-1]["qd"] == [0.0] * 6
