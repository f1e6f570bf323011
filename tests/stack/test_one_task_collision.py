"""The QP's collision rows: pairs kept at or above d_min, the QP unchanged with no pair in
range, every backend the same minimiser with damper rows active."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from resolverkit import OneResolver
from robotkit import make_robot

from qpik import LAWS, Gains, Problem, Reference, follow, one_task
from qpik.model.collision import DistanceRows, Obstacle, PairSet
from qpik.resolvers.qp.status import QPStatus

D_MIN, D_DET = 0.02, 0.1  # [m]
DT = 2e-3  # [s]
#: The damper is first order: a step that keeps d_dot = 0 still loses d'' dt^2 / 2, which
#: the next step's recovery row takes back (measured: at most 7.3 um below d_min over the
#: drawn scenes).
TOLERANCE = 1e-4  # [m]


def scene(name: str, centre, radius: float):
    robot = make_robot(name, obstacles=(Obstacle("ball", "sphere", (radius,), tuple(centre)),))
    pairs = PairSet(robot.model, robot.joint_ids, ["ball"], [("robot", "obstacles")])
    return robot, pairs


def run_through(name: str, u: float, offset, radius: float, steps: int, collision: bool):
    """The tool from the robot's home pose toward a point 0.3 m away (direction ``u``,
    a slice of a circle in the horizontal plane), a sphere of ``radius`` near the middle
    of the line (``offset`` from it); returns the results and the distance rows."""
    probe = make_robot(name)
    q0 = probe.q_home()
    p0, quat0 = probe.fk(q0)
    target = p0 + 0.3 * np.array([np.cos(u), np.sin(u), -0.3])
    centre = 0.5 * (p0 + target) + np.asarray(offset)
    robot, pairs = scene(name, centre, radius)
    rows = DistanceRows(robot, pairs, D_MIN, D_DET)
    law = LAWS["quaternion"](robot, Gains.of(5.0, 5.0))
    controller = one_task(robot, law, DT, collision=rows if collision else None)
    reference = Reference.constant(target, quat0, steps, DT)
    results = follow(controller, reference, q0)
    monitor = DistanceRows(robot, pairs, D_MIN, D_DET)
    distances = np.empty(steps)
    for k, q in enumerate(results.q):
        robot.update(q)
        distances[k] = monitor.distances().min()
    return results, distances


@settings(max_examples=16)
@given(
    name=st.sampled_from(["ur10", "sawyer"]),
    u=st.floats(0.0, 2 * np.pi),
    offset=st.lists(st.floats(-0.03, 0.03), min_size=3, max_size=3),
    radius=st.floats(0.04, 0.1),
)
def test_qp_never_lets_a_pair_below_d_min(name, u, offset, radius):
    """On random scenes (a sphere across the tool's way to its target, both robots) the
    QP keeps every robot-obstacle pair at or above d_min at every step; where the same
    QP without the rows goes below d_min, the rows were active."""
    results, distances = run_through(name, u, offset, radius, 500, collision=True)
    if distances[0] < D_MIN:  # the arm starts inside: not a scene for this property
        return
    assert distances.min() >= D_MIN - TOLERANCE
    _, free = run_through(name, u, offset, radius, 500, collision=False)
    if free.min() < D_MIN - TOLERANCE:
        assert np.any(results.qp.status == QPStatus.COLLISION)


def test_the_rows_turn_a_penetration_into_a_slide(ur10):
    """One scene from the property above, where the tool's straight way passes through
    the sphere: without the rows the arm penetrates it, with them it stays at d_min."""
    results, distances = run_through("ur10", 0.0, [0.0, 0.0, 0.0], 0.0625, 500, True)
    _, free = run_through("ur10", 0.0, [0.0, 0.0, 0.0], 0.0625, 500, False)
    assert free.min() < 0.0  # through the sphere
    assert distances.min() >= D_MIN - TOLERANCE
    assert np.count_nonzero(results.qp.status == QPStatus.COLLISION) > 50


def test_no_pair_in_range_is_the_plain_qp(ur10):
    """With the obstacle far away the QP with collision rows gives the same commands as
    the QP without them, to the last bit."""
    far = (5.0, 5.0, 5.0)
    robot, pairs = scene("ur10", far, 0.1)
    q0 = robot.q_home()
    p0, quat0 = robot.fk(q0)
    reference = Reference.constant(p0 + [0.1, 0.05, -0.05], quat0, 200, DT)
    law = LAWS["quaternion"](robot, Gains.of(5.0, 5.0))
    with_rows = one_task(robot, law, DT, collision=DistanceRows(robot, pairs, D_MIN, D_DET))
    a = follow(with_rows, reference, q0)
    law = LAWS["quaternion"](robot, Gains.of(5.0, 5.0))  # (a law is one controller's)
    b = follow(one_task(robot, law, DT), reference, q0)
    np.testing.assert_array_equal(a.qd, b.qd)


BACKENDS = [
    ("daqp", "direct"),
    ("daqp", "qpsolvers"),
    ("osqp", "direct"),
    ("proxqp", "direct"),
    ("clarabel", "qpsolvers"),
    ("piqp", "qpsolvers"),
    ("daqp", "mink"),
]


def pressed_problem():
    """The UR10 tool-down (away from singularities) with a sphere under its tool and a
    task velocity into it: a strict task the damper rows make infeasible."""
    probe = make_robot("ur10")
    q = np.array([2.81, -1.34, 2.52, -2.76, -1.57, 0.0])  # [rad]
    p0, _ = probe.fk(q)
    robot, pairs = scene("ur10", p0 + [0.0, 0.0, -0.1], 0.05)
    robot.update(q)
    gap = DistanceRows(robot, pairs, D_MIN, 0.15).distances().min()
    # The sphere raised until the closest pair is 0.5 mm above d_min (its row binds).
    robot, pairs = scene("ur10", p0 + [0.0, 0.0, -0.1 + gap - D_MIN - 5e-4], 0.05)
    robot.update(q)
    J = robot.jacobian().copy()
    v = np.array([0.05, 0.0, -0.5, 0.0, 0.0, 0.0])  # [m/s, rad/s] down into the sphere
    return robot, pairs, q, Problem(J, v, np.zeros(6))


@pytest.mark.parametrize(("solver", "backend"), BACKENDS)
def test_every_backend_solves_the_damper_rows(solver, backend):
    """Every backend returns DAQP's minimiser with damper rows active (the strict
    task relaxed by them, and the damped form), and that minimiser keeps each row."""
    robot, pairs, q, problem = pressed_problem()
    for damping in (0.0, 0.05):
        out = []
        for s, b in (("daqp", "direct"), (solver, backend)):
            rows = DistanceRows(robot, pairs, D_MIN, 0.15)
            resolver = OneResolver(robot, DT, solver=s, backend=b, damping=damping, collision=rows)
            out.append(resolver.solve(problem, q).copy())
            assert resolver.status == QPStatus.COLLISION
            count = rows.count
            assert count > 0
            assert np.all(rows.G[:count] @ out[-1] <= rows.h[:count] + 1e-6)
        np.testing.assert_allclose(out[1], out[0], atol=1e-6)
