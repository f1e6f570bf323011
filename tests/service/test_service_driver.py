"""The service's driver and messages without the network: the modes stepped by hand on the
kinematic plant, the last guard, the generated reference."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qpik.errors import ConfigError
from qpik.service.loop.driver import ServiceDriver
from qpik.service.loop.process import Loop
from qpik.service.spec import load_service
from qpik.service.wire import api, state
from qpik.service.wire import messages as m
from qpik.service.wire.ring import StepRing


@pytest.fixture(scope="module")
def service() -> Loop:
    """The default service's loop on the kinematic plant, stepped by hand (no process)."""
    ring = StepRing(6)
    loop = Loop(load_service(None, {"simulation.type": "kinematic"}), ring)
    yield loop
    ring.close()


def _run(svc: Loop, k0: int, steps: int) -> list[np.ndarray]:
    out = []
    for k in range(k0, k0 + steps):
        out.append(svc.stepper.step(k).copy())
    return out


def test_stop_decelerates_within_the_limit_keeping_the_direction(service):
    """From a moving command, stop shrinks it by at most deceleration * dt per joint per
    step, along the same direction, to exactly zero; then the driver holds."""
    d = service.driver
    service.stepper.reset()
    qd0 = np.array([0.5, -0.3, 0.2, 0.0, 0.4, -0.6])  # [rad/s]
    d.last[:] = qd0
    d.post(m.Stop("stop requested"))
    cmds = _run(service, 0, 200)
    assert d.modes.active.name == "hold"  # the stop's controller ran, then the hold's
    a = d.decel * d.dt
    prev = qd0
    assert np.any(cmds[0])  # it decelerates from qd0, not from rest
    for c in cmds:
        if not c.any():
            break
        assert np.all(np.abs(c - prev) <= a + 1e-12)
        assert np.allclose(np.cross(c[:3], qd0[:3]), 0, atol=1e-12)  # the direction kept
        assert np.allclose(c / np.linalg.norm(c), qd0 / np.linalg.norm(qd0), atol=1e-9)
        prev = c
    assert d.mode == "hold"
    assert not cmds[-1].any()


@settings(max_examples=200, deadline=None)
@given(
    q=st.lists(st.floats(-7.0, 7.0), min_size=6, max_size=6),
    qd=st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6),
)
def test_the_guard_keeps_every_command_inside_the_limits(service, q, qd):
    """Whatever a law commands, the guard's output is within the velocity limits and one
    step of it never takes a joint inside its range out of it."""
    d: ServiceDriver = service.driver
    r = d.robot
    q = np.clip(np.asarray(q), r.q_min, r.q_max)
    out = d._guard(q, np.asarray(qd))
    assert np.all(np.abs(out) <= r.v_max + 1e-12)
    q1 = q + out * d.dt
    assert np.all(q1 >= r.q_min - 1e-12) and np.all(q1 <= r.q_max + 1e-12)


def test_a_tool_frame_twist_moves_along_the_tool_axis_then_times_out(service):
    """A twist along the tool's z axis in the tool frame moves the tool along its own z
    (world direction R e_z) at the commanded speed; without a new twist the stream stops
    and the arm holds."""
    d, svc = service.driver, service
    svc.stepper.reset()
    r = svc.robot
    r.update(svc.plant.q)
    axis = r.rotation[:, 2].copy()
    p0 = r.position.copy()
    d.twist_timeout = 10.0  # [s] of the driver's clock (steps x dt): one twist lasts 0.5 s
    d.post(m.Twist(np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0]), "tool", None))
    _run(svc, 0, 500)  # 0.5 s
    r.update(svc.plant.q)
    moved = r.position - p0
    assert np.dot(moved, axis) == pytest.approx(0.02 * 0.5, rel=0.05)
    assert np.linalg.norm(moved - np.dot(moved, axis) * axis) < 1e-3
    d.twist_timeout = 0.1  # [s] 0.5 s of steps since the twist: silent from the next step
    _run(svc, 500, 300)
    assert d.mode == "hold" and "silent" in d.reason
    assert not svc.stepper.last_command.any() or np.max(np.abs(svc.stepper.last_command)) < 1e-6


def test_a_configure_is_built_in_pieces_and_the_requests_after_it_wait(service):
    """A configure is built one piece after each step (law, resolver, three warm-up
    steps), on the loop's own robot; a request sent after it waits in the driver's one
    inbox behind the configure's place until the new controller is handed over, so the
    driver sees the two in order."""
    import copy

    from qpik.config import ServiceTaskConfig, parse_task_config

    svc, d = service, service.driver
    svc.stepper.reset()
    data = copy.deepcopy(svc.spec.data)  # a service file's task: no reference
    assert "reference" not in data and svc.spec.task.reference is None
    data["resolver"] = {"name": "dls", "damping": 0.05}
    old = d.controller
    task = parse_task_config(data, "configure", ServiceTaskConfig)
    svc.post(m.Configure(task, 0.05))
    svc.post(m.EStop())
    swapped = estopped = None
    for k in range(10):
        svc.stepper.step(k)
        if swapped is None and d.controller is not old:
            swapped = k
        if estopped is None and d.mode == "estop":
            estopped = k
        if svc._build is not None:  # after the step, in the time left
            svc._advance_build()
    assert swapped == 5  # five pieces, the controller applied at the next step
    assert estopped == swapped  # not before: it waited behind the configure
    assert d.controller.resolver.name == "dls" and d.controller.robot is old.robot
    assert svc.stepper.robot is old.robot and not d.inbox and svc._build is None
    d.post(m.Resume())
    svc.stepper.step(10)
    assert d.mode != "estop"


def test_the_loops_alarm_goes_past_a_configure_being_built(service):
    """The one inbox in order: a configure holds the requests after it (a hold waits for
    the new controller), but the loop's own alarm (here its stop at shutdown) is applied
    at the next step; an unbuildable configure is answered in its place, in one line."""
    import copy

    from qpik.config import ServiceTaskConfig, parse_task_config

    svc, d = service, service.driver
    svc.stepper.reset()
    data = copy.deepcopy(svc.spec.data)
    data["resolver"] = {"name": "dls", "damping": 0.05}
    old = d.controller
    svc.post(m.Configure(parse_task_config(data, "configure", ServiceTaskConfig), 0.05), 4)
    svc.post(m.Hold(), 5)
    d.alarm(m.Stop("shutting down"))
    swapped, answered = None, {}
    for k in range(10):
        svc.stepper.step(k)
        if k == 0:  # the alarm at once (a stop at rest: straight to hold), nothing else
            assert any("shutting down" in e["message"] for e in d.events)
            assert d.outcomes == [] and d.controller is old
        if swapped is None and d.controller is not old:
            swapped = k
        for o in d.outcomes:
            answered.setdefault(o.rid, k)
        svc._advance_build()
    assert swapped is not None and answered == {4: swapped, 5: swapped}
    assert [o.rid for o in d.outcomes] == [4, 5] and all(o.ok for o in d.outcomes)
    # a configure that fails in the loop: its outcome says why, in its place
    d.outcomes.clear()
    broken = parse_task_config(data, "configure", ServiceTaskConfig).model_copy(
        update={"law": None}
    )
    svc.post(m.Configure(broken, None), 6)
    svc.post(m.Hold(), 7)
    for k in range(10, 20):
        svc.stepper.step(k)
        svc._advance_build()
    assert [o.rid for o in d.outcomes] == [6, 7]
    refused = d.outcomes[0]
    assert not refused.ok and "configure failed" in refused.message and "\n" not in refused.message
    assert d.outcomes[1].ok


def test_the_state_has_the_documented_fields(service):
    """A published state carries exactly the fields of state.StateMsg (the documented state
    cannot drift from the code)."""
    from qpik.service.server.publisher import StateFormatter

    st = service.stepper
    st.log, st.log_offset = service.ring.steplog(), 0
    st.step(0)
    service.report.write(0, service.driver, st.measurement, service.plant, 0, 0, 0, 0, 0, 0, 0)
    published = StateFormatter(service.ring, "arm", remote=False).state(service.ring.rows[0])
    assert set(published) | {"final"} == set(state.StateMsg.model_fields)
    state.StateMsg.model_validate(published)
    assert published["q"] == st.measurement.q_true.tolist() and published["mode"] == "hold"


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"service.rate": 0.0}, "service.rate"),
        ({"service.telemetry_hz": 5000.0}, "service.telemetry_hz"),
        ({"service.listen": ["http://x"]}, "service.listen"),
        ({"service.colour": 1}, "service.colour"),
        ({"robot.interface": "telepathy"}, "robot.interface"),
        ({"start": {"ik_guess": [0.0] * 6}}, "start.ik_guess"),
    ],
)
def test_bad_service_files_name_the_field(overrides, field):
    """A bad service file is one ConfigError naming the field."""
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        svc = load_service(None, overrides)
        svc.start(svc.robot())


def test_a_remote_interface_is_refused_by_qpik_run():
    """robot.interface: remote belongs to qpik serve; a batch run says so."""
    from qpik.task import load_task

    with pytest.raises(ConfigError, match="robot.interface"):
        load_task("ur10_seed", {"robot.interface": "remote"})


def test_a_twist_moves_the_target_over_the_time_each_step_spans(service):
    """A twist is a velocity in real time: when the loop skipped deadlines on a real-time
    plant, the step spans several periods (the ``period`` of the driver's ``update``, as
    the loop passes it to the stepper), and the target moves by twist x period, not by
    twist x dt (34 to 47 % of deadlines skipped gave 0.028 to 0.033 m/s for 0.05 m/s
    commanded)."""
    d, svc = service.driver, service
    d.twist_timeout = 10.0  # [s] no timeout while stepping by hand
    v = np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0])  # [m/s, rad/s] base frame
    moved = []
    for period in (d.dt, 3 * d.dt):
        svc.stepper.reset()
        d.post(m.Twist(v, "base", None))
        svc.stepper.step(0, period)  # the first step takes the target at the tool's pose
        start = d.target.position.copy()
        for k in range(1, 101):
            d.post(m.Twist(v, "base", None))
            svc.stepper.step(k, period)
        moved.append(d.target.position - start)
    for (x, y, z), period in zip(moved, (d.dt, 3 * d.dt), strict=True):
        assert x == pytest.approx(0.02 * period * 100, abs=1e-9)  # [m]
        assert abs(y) < 1e-12 and abs(z) < 1e-12


def test_every_mode_is_a_controller_of_the_manager(service):
    """Each mode the ring reports (MODES) is one controller of the driver's
    ControllerManager, and entering a mode makes that controller the active one."""
    from qpik.service.wire.ring import MODES

    d = service.driver
    assert set(d.modes.names) == set(MODES)
    service.stepper.reset()
    _run(service, 0, 1)
    assert d.mode == "hold" and d.modes.active.name == "hold"
    d.post(m.EStop())
    _run(service, 1, 1)
    assert d.mode == "estop" and d.modes.active.name == "estop"
    d.post(m.Resume())
    _run(service, 2, 1)
    assert d.mode == "hold" and d.modes.active.name == "hold"


def test_a_joint_jog_moves_only_its_joints_then_stops_when_silent(service):
    """A jog stream moves the named joint at its velocity (within the velocity limit) and
    no other joint; when the stream goes silent the arm decelerates to a hold."""
    d, svc = service.driver, service
    d.twist_timeout = 0.1  # [s] of the driver's clock
    svc.stepper.reset()
    _run(svc, 0, 1)
    q0 = svc.plant.q.copy()
    v = np.zeros(6)
    v[1] = 0.2  # [rad/s]
    k = 1
    for _ in range(6):  # a jog every 50 ms for 0.3 s
        d.post(m.Jog(v))
        _run(svc, k, 50)
        k += 50
    assert d.mode == "jog"
    moved = svc.plant.q - q0
    assert moved[1] == pytest.approx(0.2 * 0.3, rel=0.02)
    assert np.abs(np.delete(moved, 1)).max() < 1e-9
    fast = np.zeros(6)
    fast[0] = 100.0  # [rad/s] far above the limit: the guard's limit
    d.post(m.Jog(fast))
    cmds = _run(svc, k, 1)
    assert cmds[0][0] == pytest.approx(d.robot.v_max[0])
    _run(svc, k + 1, 400)  # silent for over the timeout: stop, then hold at rest
    assert d.mode == "hold" and "jog stream silent" in d.reason
    assert not svc.stepper.last_command.any()


@pytest.mark.parametrize(
    ("payload", "field"),
    [
        ({"joints": ["a", "b"], "velocities": [0.1]}, "velocities"),
        ({"joints": ["a", "a"], "velocities": [0.1, 0.1]}, "joints"),
        ({"joints": [], "velocities": []}, "joints"),
        ({"joints": ["a"], "velocities": [1e3]}, "velocities"),
    ],
)
def test_a_bad_jog_names_its_field(payload, field):
    """A jog whose velocities do not pair with its joints, a joint named twice, none, or
    an absurd velocity is refused naming the field."""
    import json

    with pytest.raises(ConfigError, match=field):
        api.parse_request("jog", json.dumps(payload).encode())
