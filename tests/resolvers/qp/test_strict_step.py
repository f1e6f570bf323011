"""The strict QP's step in one compiled call (:mod:`qpik.resolvers.qp.strict_step`): the
same command as the resolver's Python path, to the last bit, and the Python path where it
cannot finish a step."""

from __future__ import annotations

import numpy as np
import pytest

from qpik import Gains, QPResolver, QuaternionLaw, Robot, Sample, builtin_robot_path
from qpik._jit import JIT_ENABLED
from qpik.laws import Problem
from qpik.resolvers.qp.status import QPStatus

DT = 0.004  # [s]

pytestmark = pytest.mark.skipif(not JIT_ENABLED, reason="a compiled call: numba is off")


def _pair():
    robot = Robot(builtin_robot_path("ur10"), "tool0")
    fast, python = QPResolver(robot, DT), QPResolver(robot, DT)
    python._fast = None  # the Python path of every step
    return robot, fast, python


def test_the_compiled_step_is_the_python_paths_command_bit_for_bit():
    """Along 300 steps toward targets that drive joints into their velocity limits and
    back, the compiled step gives exactly the Python path's command and status, and it
    does run (from the second step on)."""
    robot, fast, python = _pair()
    law = QuaternionLaw(robot, Gains.of(10.0, 10.0))
    rng = np.random.default_rng(5)
    q = np.array([0.0, -1.5, 1.5, -1.5, -1.57, 0.0])
    statuses = set()
    taken = []
    step = fast._fast.step
    fast._fast.step = lambda *a: taken.append(step(*a)) or taken[-1]
    for k in range(300):
        robot.update(q)
        p0, quat0 = robot.position.copy(), robot.quat()
        far = rng.normal(scale=0.3 if k % 50 < 10 else 0.01, size=3)  # [m]: limits bind
        problem = law.problem(Sample.from_pose(p0 + far, quat0))
        a = fast.solve(problem, q).copy()
        status_a, active_a = fast.status, fast.n_active
        b = python.solve(problem, q).copy()
        assert np.array_equal(a, b), k
        assert (status_a, active_a) == (python.status, python.n_active)
        statuses.add(status_a)
        q = q + a * DT
    assert fast._fast.J is problem.J  # armed on the law's Jacobian buffer
    # the compiled step ran most steps; the Python path the first and the infeasible ones
    assert taken[0] is False and 200 <= sum(taken) < len(taken) - 1
    assert {QPStatus.OK, QPStatus.LIMITED} <= statuses


def test_a_step_it_cannot_finish_takes_the_python_path():
    """A task velocity the box cannot reach exactly (J x = v infeasible) is not the
    compiled step's: the resolver relaxes it on the Python path, as without the compiled
    step (status limited, the same command)."""
    robot, fast, python = _pair()
    q = np.array([0.0, -1.5, 1.5, -1.5, -1.57, 0.0])
    robot.update(q)
    J = robot.jacobian().copy()
    for v in (np.full(6, 0.01), np.full(6, 50.0)):  # the second far outside the box
        problem = Problem(J, v.copy(), np.zeros(6))
        a = fast.solve(problem, q).copy()
        b = python.solve(problem, q).copy()
        assert np.array_equal(a, b)
        assert fast.status == python.status
    assert fast.status == QPStatus.LIMITED and fast._relaxed
