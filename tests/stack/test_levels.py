"""The stack's levels in one compiled call (qpik.stack._levels, qpik.stack.spaces): the same
steps and statuses as the level loop through the backend, with bounds active."""

from __future__ import annotations

import numpy as np
from robotkit import random_q

from qpik import Gains, QPLimits
from qpik.laws import LAWS
from qpik.model.frames import Frame
from qpik.reference import Sample
from qpik.stack.constraints import JointLimits
from qpik.stack.resolver import StackResolver
from qpik.stack.spaces import LevelSpaces
from qpik.stack.tasks import FrameTask, HeldFrameTask, PostureTask

DT = 0.01  # [s]


def _stack(sawyer):
    """Three levels on the Sawyer (tool pose, elbow height, posture) under its joint
    position and velocity limits, the velocities cut to a tenth so that bounds bind."""
    sawyer.v_max[:] *= 0.1  # [rad/s]
    law = LAWS["quaternion"]
    tasks = [
        FrameTask("tool", law(sawyer, Gains.of(20, 20))),
        HeldFrameTask(
            "elbow",
            law(Frame(sawyer, body="right_l3"), Gains.of(5, 5), mask=[0, 0, 1, 0, 0, 0]),
            priority=1,
        ),
        PostureTask("posture", sawyer.n, gain=1.0, priority=2),
    ]
    return StackResolver(sawyer, DT, tasks, [JointLimits(sawyer, DT, QPLimits())])


def test_the_compiled_levels_are_the_level_loop(sawyer, rng):
    """At 40 random states and targets, every level solved in one compiled call gives the
    command and the level statuses of the loop through the backend (1e-10 rad/s), with
    bounds active at some levels."""
    resolver = _stack(sawyer)
    spaces = resolver._levels
    assert isinstance(spaces, LevelSpaces)
    limited = 0
    for _ in range(40):
        q = random_q(sawyer, rng)
        sawyer.update(q)
        for task in resolver.tasks:
            task.reset(random_q(sawyer, rng))
        sawyer.update(q)
        sample = Sample.from_pose(
            sawyer.position + rng.normal(scale=0.1, size=3), sawyer.quat(), rng.normal(size=6)
        )
        resolver.reset()
        fused = resolver.solve(q, sample).copy()
        status = resolver.level_status.copy()
        resolver._levels = None  # the loop through the backend
        resolver.reset()
        loop = resolver.solve(q, sample).copy()
        resolver._levels = spaces
        np.testing.assert_allclose(fused, loop, rtol=0, atol=1e-10)
        np.testing.assert_array_equal(status, resolver.level_status)
        limited += int(np.sum(status == 1))
    assert limited > 0


def test_each_count_of_locked_rows_has_its_workspace(sawyer):
    """n + 1 workspaces (0 to n locked rows), each set up, with distinct C objects."""
    spaces = _stack(sawyer)._levels
    assert spaces.spaces.shape[0] == sawyer.n + 1
    assert len(set(spaces.addresses[:, 2])) == sawyer.n + 1  # the workspaces
    assert np.all(spaces.addresses[:, :2] == spaces.addresses[0, :2])  # DAQP's functions
