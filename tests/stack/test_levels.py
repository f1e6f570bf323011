"""The stack's levels in one compiled call (qpik.stack._levels, qpik.stack.spaces): the same
steps and statuses as the level loop through the backend, with bounds active."""

from __future__ import annotations

import numpy as np
import pytest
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


def _equality_problem(spaces, n, C, r, lo, hi):
    """Workspace ``len(r)`` of ``spaces`` holding the equality form ``min 1/2 ||d||^2`` s.t.
    ``C d = r``, ``lo <= d <= hi``, as equality_data writes it; its multipliers set to
    NaN (DAQP overwrites them when it solves)."""
    from qpik.stack.spaces import space_parts

    m = len(r)
    space = spaces.spaces[m]
    H, f, A, bounds, step, lam = space_parts(space, n)
    H[:], f[:], A[:m], step[:], lam[:] = np.eye(n), 0.0, C, np.nan, np.nan
    bounds[0, :n], bounds[1, :n] = lo, hi
    bounds[:, n : n + m] = r
    return space, spaces.addresses[m], step, lam[: n + m]


def _outside_optimum(C, r, lo, hi):
    """The same QP by Clarabel (through qpsolvers), an interior-point solver."""
    from qpsolvers import solve_qp

    n = C.shape[1]
    return solve_qp(np.eye(n), np.zeros(n), A=C, b=r, lb=lo, ub=hi, solver="clarabel")


@pytest.mark.parametrize("m", [6, 7])
def test_an_equality_level_skips_daqp_exactly_where_its_minimiser_fits_the_box(sawyer, rng, m):
    """A strict level's equality form ``min 1/2 ||d||^2`` s.t. ``C d = r`` in a box, 7
    joints, 6 rows (the redundant Sawyer's tool) or 7 (square): where C's minimum-norm
    solution ``pinv(C) r`` lies in the box it is the step (1e-10), DAQP is not called
    (its multipliers stay untouched) and it is Clarabel's optimum of the whole QP; where
    a bound cuts it (6 rows: one direction left to move along) DAQP solves, and its step
    meets ``C d = r``, keeps the box and is Clarabel's optimum."""
    from qpik.stack._level_qp import MASK_LOCKED
    from qpik.stack._levels import _equality_solved

    n = sawyer.n
    spaces = _stack(sawyer)._levels
    free, work = np.ones(n, dtype=bool), np.zeros(2 * n * n + n)
    for _ in range(20):
        C, r = rng.standard_normal((m, n)), rng.standard_normal(m)
        d_star = np.linalg.pinv(C) @ r
        wide = np.full(n, 2.0 * np.abs(d_star).max())
        space, address, step, lam = _equality_problem(spaces, n, C, r, -wide, wide)
        ok, active = _equality_solved(space, address, MASK_LOCKED, n, m, free, 1e-9, work, False)
        assert ok and not active
        np.testing.assert_allclose(step, d_star, rtol=1e-10, atol=1e-12)
        assert np.all(np.isnan(lam))  # DAQP did not run
        outside = _outside_optimum(C, r, -wide, wide)
        np.testing.assert_allclose(step, outside, rtol=1e-6, atol=1e-7)
        if m == n:  # (a square C leaves no freedom: a box that cuts d* is infeasible)
            continue
        # A bound at 0.9 of d*'s largest entry, the others wide enough for the feasible
        # point that C's null direction z reaches there.
        i = int(np.argmax(np.abs(d_star)))
        z = np.linalg.svd(C)[2][-1]
        reach = d_star - 0.1 * d_star[i] / z[i] * z
        hi = 2.0 * np.maximum(np.abs(d_star), np.abs(reach))
        lo = -hi
        (hi if d_star[i] > 0 else lo)[i] = 0.9 * d_star[i]
        space, address, step, lam = _equality_problem(spaces, n, C, r, lo, hi)
        ok, active = _equality_solved(space, address, MASK_LOCKED, n, m, free, 1e-9, work, False)
        assert ok and active
        assert not np.any(np.isnan(lam))  # DAQP ran
        np.testing.assert_allclose(C @ step, r, atol=1e-9)
        assert np.all(step >= lo - 1e-12) and np.all(step <= hi + 1e-12)
        np.testing.assert_allclose(step, _outside_optimum(C, r, lo, hi), rtol=1e-6, atol=1e-7)
