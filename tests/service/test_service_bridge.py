"""The remote robot's link between the loop and the bridge process (service/robot/bridge.py):
the shared block read and written from two attachments, as the two processes do."""

from __future__ import annotations

import numpy as np
import pytest

from qpik.service.robot.bridge import RobotLink


@pytest.fixture
def link_pair():
    """The loop's block (the owner) and the bridge's attachment to it by name."""
    loop = RobotLink(6)
    bridge = RobotLink(6, loop.name)
    yield loop, bridge
    bridge.close()
    loop.unlink()
    loop.close()


def test_a_state_is_read_once_with_its_seq_and_arrival(link_pair):
    """A state the bridge writes is copied by the loop once, with the robot's seq and the
    arrival time; reading again without a new one leaves the buffers as they are."""
    import time

    loop, bridge = link_pair
    q, qvel = np.zeros(6), np.zeros(6)
    assert not loop.read_state(q, qvel)  # nothing yet
    before = time.monotonic()
    bridge.write_state(41, 1234.5, np.arange(6.0), -np.arange(6.0))
    assert loop.read_state(q, qvel)
    assert loop.seq == 41 and before <= loop.arrival <= time.monotonic()
    assert np.array_equal(q, np.arange(6.0)) and np.array_equal(qvel, -np.arange(6.0))
    q[:] = 7.0
    assert not loop.read_state(q, qvel) and np.all(q == 7.0)
    bridge.write_state(42, 1234.6, np.ones(6), np.zeros(6))
    assert loop.read_state(q, qvel) and loop.seq == 42 and np.all(q == 1.0)


def test_a_state_being_written_is_not_taken(link_pair):
    """While the bridge writes (its counter odd) the loop keeps the last state, and takes
    the new one once the write is complete: never a torn state."""
    loop, bridge = link_pair
    q, qvel = np.zeros(6), np.zeros(6)
    bridge.write_state(1, 0.0, np.ones(6), np.zeros(6))
    assert loop.read_state(q, qvel)
    bridge._state[0] += 1.0  # a write begun: half the joints stored
    bridge._state[4:7] = 5.0
    assert not loop.read_state(q, qvel) and np.all(q == 1.0)
    bridge._state[7:10] = 5.0
    bridge._state[0] += 1.0  # complete
    assert loop.read_state(q, qvel) and np.all(q == 5.0)


def test_commands_reach_the_bridge_once_and_in_order(link_pair):
    """Each command the loop writes is read by the bridge once, with its step, the state
    it answers and its write time; the stop flag and the robot's longest silence are
    shared too."""
    import time

    loop, bridge = link_pair
    assert bridge.read_command() is None
    t0 = time.monotonic_ns()
    loop.write_command(7, 41, np.full(6, 0.25))
    c = bridge.read_command()
    assert c is not None and (c[1], c[2]) == (7, 41) and t0 <= c[3] <= time.monotonic_ns()
    assert np.all(c[4:] == 0.25)
    assert bridge.read_command() is None
    loop.write_command(8, 42, np.zeros(6))
    loop.write_command(9, 42, np.full(6, -0.5))  # the newest wins: the robot wants now
    c = bridge.read_command()
    assert c[1] == 9 and np.all(c[4:] == -0.5)
    assert not bridge.stopping
    loop.stop()
    assert bridge.stopping
    bridge.write_state(1, 0.0, np.zeros(6), np.zeros(6))
    time.sleep(0.02)
    bridge.write_state(2, 0.0, np.zeros(6), np.zeros(6))
    assert loop.max_gap >= 0.02


def test_a_bridge_that_does_not_start_in_time_says_it_timed_out(monkeypatch):
    """The bridge process waits on its readiness line, with a bound: past it, one line
    that says it timed out and how long it waited, and no bridge process left."""
    from qpik.errors import QpikError
    from qpik.service.robot import remote

    monkeypatch.setattr(remote, "BRIDGE_START_S", 0.001)  # [s] less than its imports take
    plant = remote.RemotePlant(6, 0.001)
    with pytest.raises(QpikError, match=r"timed out after 0.001 s waiting for the robot bridge"):
        plant.connect({"connect": ["tcp/127.0.0.1:9"], "listen": []}, "nobody")
    import os

    from servicekit import descendants

    assert not [c for c in descendants(os.getpid()).values() if "qpik.service.robot.bridge" in c]
