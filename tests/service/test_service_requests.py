"""The driver as a state machine: one Mode, held by the controller the manager runs; one
table from a request's type to its handler; latched modes refuse all but their own."""

from __future__ import annotations

import contextlib
import typing

import numpy as np
import pytest

from qpik.service.loop.process import Loop
from qpik.service.loop.requests import HANDLERS
from qpik.service.spec import load_service
from qpik.service.wire import messages as m
from qpik.service.wire.goals import LATCHED, Mode
from qpik.service.wire.ring import MODES, StepRing


@pytest.fixture(scope="module")
def service() -> Loop:
    """The default service's loop on the kinematic plant, stepped by hand (no process)."""
    ring = StepRing(6)
    loop = Loop(load_service(None, {"simulation.type": "kinematic"}), ring)
    yield loop
    ring.close()


def test_every_driver_command_has_one_handler():
    """The table covers exactly the driver's commands, and the modes the ring codes are
    the Mode values in order."""
    assert set(HANDLERS) == set(typing.get_args(m.Command))
    assert [mode.value for mode in Mode] == MODES


def test_the_mode_is_the_active_controllers_and_follows_the_requests(service):
    """Hold at the start; a jog enters jog, an e-stop latches estop (a jog then refused,
    said why), resume goes back to hold; at every step the mode is the name of the
    controller that ran."""
    d, stepper = service.driver, service.stepper
    stepper.reset()
    seen = []
    plan = {
        0: None,
        2: m.Jog(np.full(6, 0.1)),
        4: m.EStop(),
        6: m.Jog(np.full(6, 0.1)),
        8: m.Resume(),
    }
    for k in range(10):
        if plan.get(k) is not None:
            d.post(plan[k], rid=k)
        stepper.step(k)
        assert d.mode is d.modes.active.name and isinstance(d.mode, Mode)
        seen.append(d.mode)
    assert seen[:2] == [Mode.HOLD] * 2
    assert seen[2:4] == [Mode.JOG] * 2
    assert seen[4:8] == [Mode.ESTOP] * 4
    assert seen[8:] == [Mode.HOLD] * 2
    refused = {o.rid: o for o in d.outcomes}
    assert (
        refused[6].ok is False and "refused during estop: send resume first" in refused[6].message
    )
    assert all(refused[k].ok for k in (2, 4, 8))
    d.outcomes.clear()


@pytest.mark.parametrize("latched", sorted(LATCHED))
def test_a_latched_mode_refuses_a_goal_and_fails_it(service, latched):
    """In every latched mode a joint goal is refused and its goal marked failed; the arm's
    command stays zero (estop, robot_stale, robot_error) or the hold's (overrun)."""
    d, stepper = service.driver, service.stepper
    stepper.reset()
    stepper.step(0)
    d.enter(Mode(latched), "test")
    d.post(m.JointGoal(1, np.zeros(6), 1.0), rid=1)
    qd = stepper.step(1)
    assert d.mode == latched
    goal = d.goal
    assert goal is not None and (goal.id, goal.kind) == (1, "joints")
    assert goal.status == "failed" and "send resume first" in goal.reason
    if latched != Mode.OVERRUN:
        assert not qd.any()
    d.post(m.Resume())
    stepper.step(2)
    assert d.mode == Mode.HOLD
    d.outcomes.clear()


def test_the_loop_process_starts_only_from_a_typed_start_up_frame():
    """The loop process's first frame is a LoopStartup (loop_config's): anything else, such
    as the dict it once was, is answered on the event pipe with one Failed line and the
    process exits; the service's own frame gives Ready."""
    import pickle

    from qpik.service.server.prestart import LoopStart, loop_config
    from qpik.service.wire.channel import Channel

    spec = load_service(None, {"simulation.type": "kinematic"})
    for frame, expect in (({"n": 6}, m.Failed), (None, m.Ready)):
        proc, requests_fd, events_fd = LoopStart().take()
        requests, events = Channel(None, requests_fd), Channel(events_fd, None)
        ring = StepRing(6, 64, tasks=0)
        try:
            first = loop_config(spec, ring) if frame is None else frame
            assert frame is not None or isinstance(first, m.LoopStartup)
            requests.send_bytes(pickle.dumps(first))
            assert events.poll(120.0), "no report from the loop process within 120 s"
            report = pickle.loads(events.recv_bytes())
            assert isinstance(report, expect), report
            if expect is m.Failed:
                assert "LoopStartup" in report.error
                assert proc.wait(timeout=30) == 0
            else:
                requests.send_bytes(pickle.dumps((0, m.Shutdown())))
                proc.wait(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
            for f in (requests.w, events.r):
                with contextlib.suppress(OSError):
                    f.close()
            ring.close()
