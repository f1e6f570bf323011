"""The stack resolver against the closed forms it twins: Eq. 7, 14 and 6 for one level,
the task-priority recursion (Nakamura; Siciliano & Slotine 1991; Chiaverini 1997) for
several; strict priority, frozen joints and linear rows under active bounds."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from resolverkit import dls, pinv
from robotkit import random_q

from qpik import ConfigError, Gains, NonFiniteCommand, QPLimits
from qpik.laws import LAWS
from qpik.model.frames import Frame
from qpik.model.objectives import Manipulability
from qpik.reference import Sample
from qpik.stack.constraints import FrozenJoints, JointLimits, LinearInequality
from qpik.stack.level import STATUS_LIMITED
from qpik.stack.resolver import StackResolver
from qpik.stack.tasks import (
    DampingTask,
    FrameTask,
    ObjectiveTask,
    PostureTask,
    RelativeFrameTask,
)

DT = 0.01  # [s]
NO_LIMITS = QPLimits(position=False, velocity=False)
RCOND = 1e-10


def _sample(robot, rng, scale=0.05):
    """A target near the tool's pose, with a random twist."""
    p, quat = robot.position.copy(), robot.quat()
    return Sample.from_pose(
        p + rng.normal(scale=scale, size=3), quat, rng.normal(scale=0.1, size=6)
    )


def _tool(robot, mask=None, priority=0, name="tool"):
    return FrameTask(name, LAWS["quaternion"](robot, Gains.of(5, 5), mask=mask), None, priority)


def _frame_task(robot, body, mask, priority, target, name):
    law = LAWS["quaternion"](Frame(robot, body=body), Gains.of(3, 3), mask=mask)
    return FrameTask(name, law, target, priority)


def _damped_pinv(M, lam, tol):
    """M^#lambda over the singular values above tol (M^+ for lambda = 0)."""
    U, S, Vt = np.linalg.svd(M, full_matrices=False)
    keep = tol < S
    s = S[keep]
    return Vt[keep].T @ np.diag(s / (s * s + lam * lam)) @ U[:, keep].T


def _textbook(levels, n, dampings=None):
    """x = sum_k (A_k N_(k-1))^#lambda_k (b_k - A_k x_(k-1)), N_k from the undamped M^+."""
    x, N = np.zeros(n), np.eye(n)
    for k, (A, b) in enumerate(levels):
        lam = 0.0 if dampings is None else dampings[k]
        M = A @ N
        tol = RCOND * np.linalg.norm(A)
        x = x + _damped_pinv(M, lam, tol) @ (b - A @ x)
        N = N - _damped_pinv(M, 0.0, tol) @ M
    return x


def _rows(task, q, sample):
    J, v = task.rows(q, sample)
    w = np.sqrt(task.weight * task.row_weights)
    return w[:, None] * J, w * v


@pytest.mark.parametrize("name", ["ur10", "sawyer"])
def test_a_one_task_stack_is_eq7(name, request, rng):
    """One frame task: the stack's QP and its closed form both equal J^+ v (Eq. 7; J^-1 v
    on the UR10) to 1e-8 relative, where no bound is active."""
    robot = request.getfixturevalue(name)
    task = _tool(robot)
    stack = StackResolver(robot, DT, [task], [JointLimits(robot, DT, QPLimits())], rcond=RCOND)
    checked = 0
    for _ in range(20):
        q = random_q(robot, rng)
        robot.update(q)
        sample = _sample(robot, rng, 0.005)
        qd = stack.solve(q, sample).copy()
        J, v = task.last_problem.J.copy(), task.last_problem.v.copy()
        if stack.n_active:
            continue
        checked += 1
        ref = pinv(J, v)
        scale = np.linalg.norm(ref)
        np.testing.assert_allclose(qd, ref, atol=1e-8 * scale)
        np.testing.assert_allclose(stack.last_closed_form, ref, atol=1e-8 * scale)
    assert checked >= 10


def test_a_damping_task_gives_dls_eq14(sawyer, rng):
    """Tool + damping lambda in one level: both forms are J^T (J J^T + lambda^2 I)^-1 v."""
    lam = 0.1
    task = _tool(sawyer)
    stack = StackResolver(
        sawyer, DT, [task, DampingTask("d", lam)], [JointLimits(sawyer, DT, NO_LIMITS)]
    )
    for _ in range(10):
        q = random_q(sawyer, rng)
        sawyer.update(q)
        qd = stack.solve(q, _sample(sawyer, rng)).copy()
        J, v = task.last_problem.J, task.last_problem.v
        eq14 = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(6), v)  # (Eq. 14's other form)
        np.testing.assert_allclose(stack.last_closed_form, eq14, atol=1e-10 * np.linalg.norm(eq14))
        np.testing.assert_allclose(qd, eq14, atol=1e-8 * np.linalg.norm(eq14))


def test_an_objective_task_below_the_tool_is_eq6(sawyer, rng):
    """Tool at 0, manipulability at 1: J^+ v + (I - J^+ J) q0_dot (Eq. 6), both forms."""
    task = _tool(sawyer)
    objective = Manipulability(sawyer, 20.0)
    stack = StackResolver(
        sawyer, DT, [task, ObjectiveTask("w", objective, 1)], [JointLimits(sawyer, DT, NO_LIMITS)]
    )
    for _ in range(10):
        q = random_q(sawyer, rng)
        sawyer.update(q)
        qd = stack.solve(q, _sample(sawyer, rng)).copy()
        J, v = task.last_problem.J.copy(), task.last_problem.v.copy()
        q0 = objective.velocity(q).copy()
        P = np.linalg.pinv(J)
        eq6 = P @ v + (np.eye(7) - P @ J) @ q0
        scale = np.linalg.norm(eq6)
        np.testing.assert_allclose(stack.last_closed_form, eq6, atol=1e-9 * scale)
        np.testing.assert_allclose(qd, eq6, atol=1e-8 * scale)


def _three_levels(sawyer, rng, dampings=None):
    sawyer.update(sawyer.q_home())
    elbow_target = Sample.from_pose(
        Frame(sawyer, body="right_l3").position + [0.02, 0.0, 0.03], np.array([1.0, 0, 0, 0])
    )
    tasks = [
        _frame_task(sawyer, "right_l3", [1, 1, 1, 0, 0, 0], 0, elbow_target, "elbow"),
        _tool(sawyer, [1, 1, 1, 0, 0, 0], 1),
        PostureTask("posture", 7, sawyer.q_home(), 1.0, [1, 2, 1, 1, 3, 1, 1], 2, 0.5),
    ]
    if dampings is not None:
        tasks += [DampingTask(f"d{k}", lam, k) for k, lam in enumerate(dampings)]
    return tasks


@pytest.mark.parametrize("solver,rel", [("daqp", 1e-8), ("proxqp", 1e-8), ("osqp", 1e-6)])
def test_three_levels_are_the_task_priority_recursion(sawyer, rng, solver, rel):
    """Elbow position (0), tool position (1), weighted posture (2): the closed form is
    J1^+ v1 + (J2 N1)^+ (v2 - J2 x1) + ... computed independently, and the QP equals it
    (DAQP, ProxQP to 1e-8, OSQP to 1e-6 relative) where no bound is active."""
    tasks = _three_levels(sawyer, rng)
    stack = StackResolver(
        sawyer, DT, tasks, [JointLimits(sawyer, DT, NO_LIMITS)], solver=solver, rcond=RCOND
    )
    for _ in range(10):
        q = random_q(sawyer, rng)
        sawyer.update(q)
        sample = _sample(sawyer, rng)
        qd = stack.solve(q, sample).copy()
        levels = [_rows(t, q, sample) for t in tasks]
        x = _textbook(levels, 7)
        scale = np.linalg.norm(x)
        np.testing.assert_allclose(stack.last_closed_form, x, atol=1e-9 * scale)
        np.testing.assert_allclose(qd, x, atol=rel * scale)
        # The levels above are met exactly (their rows are consistent here).
        for A, b in levels[:2]:
            np.testing.assert_allclose(A @ qd, b, atol=rel * 10 * np.linalg.norm(b))


def test_damped_levels_are_chiaverinis_recursion(sawyer, rng):
    """Per-level damping: x_k = x_(k-1) + (A_k N)^#lambda_k (b_k - A_k x_(k-1)) with the
    undamped N, both forms."""
    dampings = [0.05, 0.2, 0.0]
    tasks = _three_levels(sawyer, rng, dampings)
    stack = StackResolver(sawyer, DT, tasks, [JointLimits(sawyer, DT, NO_LIMITS)], rcond=RCOND)
    for _ in range(10):
        q = random_q(sawyer, rng)
        sawyer.update(q)
        sample = _sample(sawyer, rng)
        qd = stack.solve(q, sample).copy()
        levels = [_rows(t, q, sample) for t in tasks[:3]]
        x = _textbook(levels, 7, dampings)
        scale = np.linalg.norm(x)
        np.testing.assert_allclose(stack.last_closed_form, x, atol=1e-9 * scale)
        np.testing.assert_allclose(qd, x, atol=1e-8 * scale)


def test_a_lower_level_never_changes_what_a_higher_one_achieves(sawyer, rng):
    """With tight velocity limits active, adding the posture task at level 2 leaves the
    elbow's and the tool's achieved task velocities A_k q_dot as they were (1e-9), and
    every command inside the box."""
    tasks = _three_levels(sawyer, rng)
    tight = QPLimits(position=True, velocity=True, velocity_scale=0.05)
    with_posture = StackResolver(sawyer, DT, tasks, [JointLimits(sawyer, DT, tight)])
    without = StackResolver(sawyer, DT, tasks[:2], [JointLimits(sawyer, DT, tight)])
    limited = 0
    for _ in range(20):
        q = random_q(sawyer, rng)
        sawyer.update(q)
        sample = _sample(sawyer, rng, 0.2)
        a = with_posture.solve(q, sample).copy()
        b = without.solve(q, sample).copy()
        limited += with_posture.n_active > 0
        lb, ub = with_posture.last_bounds
        assert np.all(a >= lb - 1e-12) and np.all(a <= ub + 1e-12)
        for task in tasks[:2]:
            A, _ = _rows(task, q, sample)
            np.testing.assert_allclose(A @ a, A @ b, atol=1e-9)
    assert limited >= 10  # the claim is about active bounds


def test_frozen_joints_do_not_move_and_the_tool_still_tracks(sawyer, rng):
    """Freezing one of the Sawyer's seven joints: its command is exactly 0, and the tool's
    six rows are still met (six joints left)."""
    task = _tool(sawyer)
    frozen = FrozenJoints(sawyer, ["right_j2"])
    stack = StackResolver(sawyer, DT, [task], [JointLimits(sawyer, DT, NO_LIMITS), frozen])
    for _ in range(10):
        q = random_q(sawyer, rng)
        sawyer.update(q)
        qd = stack.solve(q, _sample(sawyer, rng, 0.002)).copy()
        assert qd[2] == 0.0
        J, v = task.last_problem.J, task.last_problem.v
        np.testing.assert_allclose(J @ qd, v, atol=1e-7 * np.linalg.norm(v))


def test_a_linear_inequality_holds_at_every_step(sawyer, rng):
    """q_dot_0 + q_dot_1 <= 0.01 rad/s and -q_dot_3 <= 0: every command satisfies them
    (1e-9), and they are active (status limited)."""
    row = LinearInequality(7, [[1, 1, 0, 0, 0, 0, 0], [0, 0, 0, -1, 0, 0, 0]], [0.01, 0.0])
    stack = StackResolver(sawyer, DT, [_tool(sawyer)], [JointLimits(sawyer, DT, QPLimits()), row])
    active = 0
    for _ in range(20):
        q = random_q(sawyer, rng)
        sawyer.update(q)
        qd = stack.solve(q, _sample(sawyer, rng, 0.1)).copy()
        assert np.all(row.G @ qd <= row.h + 1e-9)
        active += int(stack.status) == 1
    assert active >= 5


def test_non_finite_rows_name_the_task(ur10):
    """A NaN posture target: NonFiniteCommand naming the task, no command."""
    bad = PostureTask("bad_posture", 6, [np.nan] * 6, 1.0, priority=1)
    stack = StackResolver(ur10, DT, [_tool(ur10), bad], [JointLimits(ur10, DT)])
    ur10.update(ur10.q_home())
    with pytest.raises(NonFiniteCommand, match="bad_posture"):
        stack.solve(ur10.q_home(), Sample.from_pose(ur10.position.copy(), ur10.quat()))


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"qp": False, "constraints": "limits"}, "closed-form resolver keeps no constraint"),
        ({"tasks": []}, "at least one task with rows"),
        ({"tasks": "twice"}, "two tasks named 'tool'"),
        ({"on_failure": "pray"}, "on_failure"),
    ],
)
def test_bad_stacks_are_refused(ur10, kwargs, match):
    """Each mistake is one ConfigError that names it."""
    args = {"tasks": [_tool(ur10)], "constraints": ()}
    args.update(kwargs)
    if args["constraints"] == "limits":
        args["constraints"] = [JointLimits(ur10, DT)]
    if args["tasks"] == "twice":
        args["tasks"] = [_tool(ur10), _tool(ur10, priority=1)]
    with pytest.raises(ConfigError, match=match):
        StackResolver(ur10, DT, **args)


def test_under_an_active_bound_the_first_level_is_the_bounded_least_squares(sawyer, rng):
    """Tight velocity limits: the first level's residual ||J q_dot - v|| is the smallest
    any command in the box achieves (scipy's bounded least squares, BVLS), to 1e-6 of
    ||v||, though the bound forces the arm's seventh direction to move."""
    from scipy.optimize import lsq_linear

    task = _tool(sawyer)
    tight = QPLimits(position=False, velocity=True, velocity_scale=0.7)
    posture = PostureTask("posture", 7, sawyer.q_home(), 1.0, priority=1)
    stack = StackResolver(sawyer, DT, [task, posture], [JointLimits(sawyer, DT, tight)])
    active = 0
    for _ in range(20):
        q = random_q(sawyer, rng)
        sawyer.update(q)
        qd = stack.solve(q, _sample(sawyer, rng, 0.1)).copy()
        J, v = task.last_problem.J.copy(), task.last_problem.v.copy()
        lb, ub = stack.last_bounds
        best = lsq_linear(J, v, bounds=(lb, ub), method="bvls", tol=1e-14).x
        active += stack.n_active > 0
        achieved = np.linalg.norm(J @ qd - v)
        assert achieved <= np.linalg.norm(J @ best - v) + 1e-6 * np.linalg.norm(v)
    assert active >= 15


def test_each_level_reports_its_outcome(sawyer, rng):
    """level_status per step: the levels of a QP stack are ok where no bound is active in
    their step and limited where one is (tight velocity limits); a level with no direction
    left (a posture below a full pose and a second posture on the Sawyer's one spare joint)
    is idle; a pinv stack's levels are closed_form; the record's summary counts them."""
    from qpik.stack.level import LEVEL_STATUS

    tool = _tool(sawyer)
    first = PostureTask("first", 7, sawyer.q_home(), 1.0, priority=1)
    second = PostureTask("second", 7, sawyer.q_home(), 1.0, priority=2)
    free = QPLimits(position=False, velocity=False)
    tight = QPLimits(position=False, velocity=True, velocity_scale=0.05)
    seen = {}
    for limits in (free, tight):
        stack = StackResolver(sawyer, DT, [tool, first, second], [JointLimits(sawyer, DT, limits)])
        record = stack.recorder(10)
        for k in range(10):
            q = random_q(sawyer, rng)
            sawyer.update(q)
            qd = stack.solve(q, _sample(sawyer, rng, 0.1))
            record.record(k, qd, None, stack)
        seen[limits is tight] = [
            {LEVEL_STATUS[c] for c in record.level_status[:, i]} for i in range(3)
        ]
        levels = record.summary()["levels"]
        assert [lv["tasks"] for lv in levels] == [["tool"], ["first"], ["second"]]
        assert all(sum(lv["status_counts"].values()) == 10 for lv in levels)
    assert seen[False] == [{"ok"}, {"ok"}, {"idle"}]
    assert "limited" in seen[True][0] and seen[True][2] == {"idle"}
    pinv = StackResolver(sawyer, DT, [tool, first], qp=False)
    pinv.solve(q, _sample(sawyer, rng))
    assert [LEVEL_STATUS[c] for c in pinv.level_status] == ["closed_form", "closed_form"]


_BODIES = {
    "ur10": ["forearm_link", "wrist_1_link"],
    "sawyer": ["right_l3", "right_l5"],
    "dual_ur10": ["right_wrist_3_link", "left_forearm_link"],  # the other arm's, the tool's
}


@pytest.mark.parametrize("name", ["ur10", "sawyer", "dual_ur10"])
@settings(max_examples=40)
@given(data=st.data())
def test_any_stack_is_the_task_priority_recursion(name, data):
    """Random joint states and random stacks (the tool with or without a mask, a frame on
    the arm, a relative frame, a weighted posture, over 1 to 3 levels), on both arms and
    the two-arm UR10 (its other arm's frames, a handover's relative frame): the closed
    form is the textbook recursion (1e-9) and the QP equals it where no bound binds (1e-8
    of the command's norm, 1e-9 rad/s at least)."""
    from robotkit import make_robot

    robot = _ROBOTS.setdefault(name, make_robot(name))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31), label="seed"))
    q = random_q(robot, rng)
    robot.update(q)
    pool = data.draw(st.permutations(range(4)), label="order")[: data.draw(st.integers(1, 4))]
    levels = data.draw(st.lists(st.integers(0, 2), min_size=len(pool), max_size=len(pool)))
    tasks = [_tool(robot, [1, 1, 1, 1, 1, 1] if rng.random() < 0.5 else [1, 1, 1, 0, 0, 0])]
    for which, level in zip(pool, levels, strict=True):
        body = _BODIES[name][int(rng.integers(2))]
        if which == 0:
            tasks.append(_frame_task(robot, body, [1, 1, 1, 0, 0, 0], level, _SAMPLE, f"f{which}"))
        elif which == 1:
            tasks.append(
                RelativeFrameTask(
                    f"r{which}", Frame(robot, body=body), robot, Gains.of(2, 2), priority=level
                )
            )
        elif which == 2:
            w = rng.uniform(0.1, 3.0, robot.n)
            tasks.append(PostureTask(f"p{which}", robot.n, robot.q_home(), 1.0, w, level, 0.3))
        else:
            tasks.append(ObjectiveTask(f"o{which}", Manipulability(robot, 5.0), level))
    for t in tasks:
        t.reset(q)
    robot.update(q)
    sample = _sample(robot, rng)
    stack = StackResolver(robot, DT, tasks, [JointLimits(robot, DT, NO_LIMITS)], rcond=RCOND)
    qd = stack.solve(q, sample).copy()
    by_level: dict[int, list] = {}
    for t in tasks:
        by_level.setdefault(t.priority, []).append(_rows(t, q, sample))
    stacked = [
        (np.vstack([a for a, _ in rows]), np.concatenate([b for _, b in rows]))
        for _, rows in sorted(by_level.items())
    ]
    x = _textbook(stacked, robot.n)
    scale = max(np.linalg.norm(x), 0.1)
    np.testing.assert_allclose(stack.last_closed_form, x, atol=1e-9 * scale)
    np.testing.assert_allclose(qd, x, atol=1e-8 * scale)


_ROBOTS: dict = {}
_SAMPLE = Sample.from_pose(np.array([0.3, 0.2, 0.6]), np.array([1.0, 0, 0, 0]))


def test_a_strict_level_meets_its_rows_exactly_where_a_bound_binds(sawyer, rng):
    """An undamped level of full row rank is the equality ``A x = b`` (its QP's equality
    form), not a least squares that trades its rows for the directions it leaves free: with
    the tool's position (3 rows, 7 joints) in a velocity box that binds, the rows are met
    to 1e-12 relative wherever the box allows it (the bound active, the level
    ``limited``)."""
    task = _tool(sawyer, [1, 1, 1, 0, 0, 0])
    limits = QPLimits(position=False, velocity=True, velocity_scale=0.7)
    stack = StackResolver(sawyer, DT, [task], [JointLimits(sawyer, DT, limits)])
    bound = 0.7 * sawyer.v_max  # [rad/s]
    bound_steps = 0
    for _ in range(60):
        q = random_q(sawyer, rng)
        sawyer.update(q)
        qd = stack.solve(q, _sample(sawyer, rng)).copy()
        J, v = task.last_problem.J, task.last_problem.v
        if not np.any(np.abs(qd) >= bound * (1 - 1e-9)):  # no bound active
            continue
        residual = np.linalg.norm(J @ qd - v)
        if residual > 1e-6 * np.linalg.norm(v):  # the box cannot meet the rows: relaxed
            continue
        bound_steps += 1
        assert stack.level_status[0] == STATUS_LIMITED
        assert residual <= 1e-12 * np.linalg.norm(v)
    assert bound_steps >= 8


@pytest.mark.parametrize("robot_name", ["ur10", "sawyer"])
def test_a_failed_first_level_falls_back_to_the_clipped_dls(robot_name, request, rng):
    """Where the solver finds no solution at the first level (forced: ProxQP's solve
    returns none), the ``fallback`` command is the DLS of Eq. 14 (lambda 0.05), clipped
    into the box, status ``fallback``; on the redundant Sawyer too, where the undamped
    closed form differs from it."""
    from qpik.resolvers.qp.status import QPStatus

    robot = request.getfixturevalue(robot_name)
    limits = QPLimits(position=True, velocity=True, velocity_scale=0.5)
    task = _tool(robot)
    stack = StackResolver(robot, DT, [task], [JointLimits(robot, DT, limits)], solver="proxqp")
    stack.backend.solve = lambda *args, **kwargs: None
    for _ in range(5):
        q = random_q(robot, rng)
        robot.update(q)
        sample = _sample(robot, rng, scale=0.3)
        qd = stack.solve(q, sample).copy()
        assert stack.status == QPStatus.FALLBACK
        J, v = task.last_problem.J, task.last_problem.v
        want = np.clip(dls(J, v, 0.05), *stack.last_bounds)  # Eq. 14, clipped
        np.testing.assert_allclose(qd, want, atol=1e-12 * max(1.0, np.abs(want).max()))
        assert np.abs(stack.last_closed_form - qd).max() > 1e-6  # (not the undamped form)
