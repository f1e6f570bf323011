"""The seed's laws as a QP, the one controller's stack of one: each the twin of its
closed form (Eq. 4-15, written out in numpy) where no bound binds, safe where one does;
backends agree; infeasible and failed steps follow the policy, never NaN."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from resolverkit import OneResolver, dls, eq6, pinv
from robotkit import make_robot, random_q

from qpik import (
    LAWS,
    ConfigError,
    Gains,
    Manipulability,
    Problem,
    Reference,
    follow,
    load_task,
    one_task,
)
from qpik.resolvers import QPLimits, QPStatus, available_solvers

DT = 0.01  # [s]
#: HiGHS and PIQP are left out: on these problems HiGHS returned results up to 1e-3, and
#: PIQP up to 1e-5 close to (inactive) bounds, relative off the closed form (see README),
#: so qpik does not claim them as twins.
SOLVERS = [
    s for s in ("daqp", "osqp", "proxqp", "clarabel", "quadprog") if s in available_solvers()
]
#: Agreement with the closed form where no bound is active (relative): active-set and
#: interior-point solvers to 1e-8, OSQP (ADMM) to its configured tolerance.
TOLERANCE = {"osqp": 1e-6}
ROBOTS = {"ur10": make_robot("ur10"), "sawyer": make_robot("sawyer")}

unit = st.floats(-1.0, 1.0, allow_nan=False)
seeds = st.integers(0, 2**32 - 1)


def _state(robot, seed, v_scale=0.05):
    rng = np.random.default_rng(seed)
    q = random_q(robot, rng)
    robot.update(q)
    J = robot.jacobian().copy()
    v = rng.normal(size=6) * v_scale
    return q, Problem(J, v, np.zeros(6))


def _inside(x, resolver, q):
    lb, ub = resolver.bounds(q)
    return bool(np.all(x > lb + 1e-6) and np.all(x < ub - 1e-6))


def _rel(a, b):
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("robot_name", ["ur10", "sawyer"])
@settings(
    max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(seed=seeds)
def test_pinv_twin_equals_the_closed_form(solver, robot_name, seed):
    """damping 0: the QP equals J^-1 v (UR10) or J^+ v (Sawyer), Eq. 4 and 7."""
    robot = ROBOTS[robot_name]
    q, pb = _state(robot, seed)
    cf = pinv(pb.J, pb.v)
    qp = OneResolver(robot, DT, solver=solver)
    assume(_inside(cf, qp, q))
    if solver == "osqp":
        # ADMM on the equality task near a singularity (cond(J) ~ 1e4) reports "primal
        # infeasible inaccurate"; the QP then relaxes to its first stage (see README).
        assume(np.linalg.cond(pb.J) < 1e3)
    x = qp.solve(pb, q)
    assert qp.status == QPStatus.OK and qp.n_active == 0
    assert _rel(x, cf) < TOLERANCE.get(solver, 1e-8)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("robot_name", ["ur10", "sawyer"])
@settings(max_examples=20, deadline=None)
@given(seed=seeds, damping=st.floats(0.01, 0.5))
def test_dls_twin_equals_eq15(solver, robot_name, seed, damping):
    """damping lambda > 0: the QP equals (J^T J + lambda^2 I)^-1 J^T v, Eq. 14-15."""
    robot = ROBOTS[robot_name]
    q, pb = _state(robot, seed)
    cf = dls(pb.J, pb.v, damping)
    qp = OneResolver(robot, DT, solver=solver, damping=damping)
    assume(_inside(cf, qp, q))
    assert _rel(qp.solve(pb, q), cf) < TOLERANCE.get(solver, 1e-8)


@pytest.mark.parametrize("solver", SOLVERS)
@settings(max_examples=20, deadline=None)
@given(seed=seeds)
def test_strict_nullspace_equals_eq6(solver, seed):
    """Strict priority with the manipulability objective equals Eq. 6 on the Sawyer:
    J^+ v + (I - J^+ J) eta grad w."""
    robot = ROBOTS["sawyer"]
    q, pb = _state(robot, seed)
    objective = Manipulability(robot, gain=5.0)
    robot.update(q)
    cf = eq6(pb.J, pb.v, objective.velocity(q))
    qp = OneResolver(robot, DT, solver=solver, objective=objective, priority="strict")
    assume(_inside(cf, qp, q))
    assert _rel(qp.solve(pb, q), cf) < TOLERANCE.get(solver, 1e-8)


@pytest.mark.parametrize("solver", SOLVERS)
@settings(max_examples=15, deadline=None)
@given(seed=seeds, weight=st.floats(1e-4, 1e-1))
def test_weighted_nullspace_equals_its_closed_form(solver, seed, weight):
    """Weighted priority: one QP, equal to (J^T J + w I)^-1 (J^T v + w q0_dot)."""
    robot = ROBOTS["sawyer"]
    q, pb = _state(robot, seed)
    objective = Manipulability(robot, gain=5.0)
    qp = OneResolver(
        robot, DT, solver=solver, objective=objective, priority="weighted", weight=weight
    )
    x = qp.solve(pb, q).copy()
    q0 = objective.velocity(q)
    cf = np.linalg.solve(pb.J.T @ pb.J + weight * np.eye(7), pb.J.T @ pb.v + weight * q0)
    assume(_inside(cf, qp, q))
    assert _rel(x, cf) < TOLERANCE.get(solver, 1e-8)
    np.testing.assert_allclose(qp.last_closed_form, cf, rtol=1e-10, atol=1e-13)


def _limit_run(robot, seed, kind="qp", steps=150, **options):
    """A constant target whose nearest IK solution lies past a joint limit: start a
    little inside the limit, aim at the pose of a configuration beyond it."""
    rng = np.random.default_rng(seed)
    q0 = random_q(robot, rng) * 0.5
    j = int(rng.integers(robot.n))
    upper = bool(rng.integers(2))
    edge = robot.q_max[j] if upper else robot.q_min[j]
    edge = edge if np.isfinite(edge) else (np.pi if upper else -np.pi)
    q0[j] = edge - 0.15 if upper else edge + 0.15
    q_target = q0.copy()
    q_target[j] = edge + 0.6 if upper else edge - 0.6
    p, quat = robot.fk(q_target)
    ref = Reference.constant(p, quat, steps, DT)
    law = LAWS["quaternion"](robot, Gains.of(20.0, 20.0))
    return follow(one_task(robot, law, DT, kind, **options), ref, q0)


@pytest.mark.slow  # a whole run per solver and robot
@pytest.mark.parametrize("robot_name", ["ur10", "sawyer"])
@pytest.mark.parametrize("solver", [s for s in ("daqp", "osqp", "proxqp") if s in SOLVERS])
def test_limits_are_never_crossed_where_the_closed_form_crosses(robot_name, solver):
    """Over many runs aimed past a limit: with the QP no joint leaves its position
    limits and no command exceeds its velocity limit (to 1e-9); the closed form on the
    same runs does cross, so the test can fail."""
    robot = ROBOTS[robot_name]
    crossed = 0
    runs = 12 if solver == "daqp" else 6  # the iterative solvers take 5-10x as long a run
    for seed in range(runs):
        closed = _limit_run(robot, seed, "inverse" if robot.n == 6 else "pinv")
        crossed += closed.limit_violations()["position_steps"] > 0
        out = _limit_run(robot, seed, solver=solver)
        q_all = np.vstack([out.q, out.q_final])
        assert np.all(q_all <= robot.q_max + 1e-9) and np.all(q_all >= robot.q_min - 1e-9)
        assert np.all(np.abs(out.qd) <= robot.v_max + 1e-9)
        assert np.isfinite(out.qd).all()
        assert (out.qp.status == QPStatus.LIMITED).any()
    assert crossed >= runs // 2


def test_acceleration_limits_bound_the_change_of_command(ur10):
    """|q_dot_k - q_dot_{k-1}| <= a_max dt at every step, from rest at the start."""
    a_max = 20.0  # [rad/s^2]
    out = _limit_run(ur10, 3, limits=QPLimits(acceleration=a_max))
    assert np.all(out.qp.status <= QPStatus.LIMITED)
    steps = np.abs(np.diff(np.vstack([np.zeros(6), out.qd]), axis=0))
    assert steps.max() <= a_max * DT + 1e-9
    free = _limit_run(ur10, 3)
    assert np.abs(np.diff(free.qd, axis=0)).max() > a_max * DT  # the bound does something


@pytest.mark.parametrize("task", ["ur10_elbow_limit_qp", "sawyer_seed_qp"], ids=["ur10", "sawyer"])
@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"resolver.damping": 0.05, "resolver.priority": "weighted"},
        {"resolver.priority": "weighted"},
    ],
    ids=["strict", "dls", "weighted"],
)
def test_mink_backend_agrees_with_qpsolvers_backend(task, overrides):
    """The same QP solved through mink.solve_ik (the law as mink tasks, mink's limits)
    and through qpsolvers: the same commands at every step, bounds active or not."""
    if "ur10" in task and overrides.get("resolver.priority") == "weighted":
        overrides = {
            **overrides,
            "resolver.nullspace": {"objective": "manipulability", "gain": 1.0},
        }
    direct = load_task(task, {**overrides, "resolver.backend": "qpsolvers"}).run()
    via_mink = load_task(task, {**overrides, "resolver.backend": "mink"}).run()
    assert (direct.qp.status == QPStatus.LIMITED).any()
    np.testing.assert_allclose(via_mink.qd, direct.qd, atol=1e-7)
    np.testing.assert_array_equal(via_mink.qp.status, direct.qp.status)


def test_direct_and_qpsolvers_backends_agree():
    """DAQP called directly and through qpsolvers give the same run."""
    a = load_task("ur10_elbow_limit_qp", {"resolver.backend": "direct"}).run()
    b = load_task("ur10_elbow_limit_qp", {"resolver.backend": "qpsolvers"}).run()
    np.testing.assert_allclose(a.qd, b.qd, atol=1e-10)


def _outside_start(robot):
    """A start 0.5 rad past the UR10 elbow's upper limit: farther than one step at the
    velocity limit can recover, so the bounds are empty."""
    q0 = np.array([-0.73, -2.17, -2.21, 2.81, -1.57, -2.30])
    q0[2] = robot.q_max[2] + 0.5
    p, quat = robot.fk(q0)
    return q0, Reference.constant(p, quat, 5, DT)


@pytest.mark.parametrize("policy", ["hold", "fallback", "abort"])
def test_start_outside_the_limits_moves_back_at_the_velocity_limit(ur10, policy):
    """0.5 rad past the elbow's upper limit (more than one step at v_max): the velocity
    limit wins over the position bound, whatever the failure policy. The elbow moves back
    at exactly -v_max, no joint is commanded over its limit, the status says
    ``recovering``, and once back in range the QP holds the limits again."""
    q0, ref = _outside_start(ur10)
    ref = Reference.constant(*ur10.fk(q0), 40, DT)
    law = LAWS["quaternion"](ur10, Gains.of(10, 10))
    out = follow(one_task(ur10, law, DT, on_failure=policy), ref, q0)
    v = ur10.v_max
    assert np.all(np.abs(out.qd) <= v + 1e-12)
    back = int(np.ceil(0.5 / (v[2] * DT)))  # steps at v_max to the range
    np.testing.assert_allclose(out.qd[: back - 1, 2], -v[2], rtol=1e-12)
    assert np.all(out.qp.status[: back - 1] == QPStatus.RECOVERING)
    assert np.all(out.qp.status[back:] <= QPStatus.LIMITED)
    assert np.all(out.q[back:, 2] <= ur10.q_max[2] + 1e-12)
    assert out.summary()["qp"]["status_counts"]["recovering"] == back - 1


@pytest.mark.parametrize("policy", ["hold", "fallback"])
def test_failure_policy_commands_stay_in_the_velocity_limits(ur10, policy, monkeypatch):
    """A solver that fails on every step, with the start past a limit: hold and fallback
    both command inside the (velocity-capped) box, finite, with their own status."""
    q0, ref = _outside_start(ur10)
    law = LAWS["quaternion"](ur10, Gains.of(10, 10))
    controller = one_task(ur10, law, DT, solver="proxqp", on_failure=policy)  # (Python calls)
    monkeypatch.setattr(controller.resolver.backend, "solve", lambda *args: None)
    out = follow(controller, ref, q0)
    assert np.isfinite(out.qd).all()
    assert np.all(np.abs(out.qd) <= ur10.v_max + 1e-12)
    expected = QPStatus.FAILED if policy == "hold" else QPStatus.FALLBACK
    assert np.all(out.qp.status == expected)
    # Hold: the command nearest zero in the box, here the elbow moving back at v_max.
    if policy == "hold":
        assert out.qd[0, 2] == -ur10.v_max[2] and np.all(out.qd[0, [0, 1, 3, 4, 5]] == 0)


def test_slightly_outside_start_recovers(ur10):
    """Just outside a limit (less than one step at the velocity limit): the QP is feasible
    and drives the joint back inside."""
    q0, ref = _outside_start(ur10)
    q0[2] = ur10.q_max[2] + 0.01
    out = follow(one_task(ur10, LAWS["quaternion"](ur10, Gains.of(10, 10)), DT), ref, q0)
    assert out.q_final[2] <= ur10.q_max[2]
    assert np.all(out.qp.status <= QPStatus.LIMITED)


def test_solver_failure_falls_back_without_nan(sawyer, rng, monkeypatch):
    """A solver that fails every step: fallback status, finite commands inside the box."""
    qp = OneResolver(sawyer, DT, solver="proxqp")  # (its Python calls: the patch reaches them)
    monkeypatch.setattr(qp.backend, "solve", lambda *args: None)
    q, pb = _state(sawyer, 7, v_scale=1.0)
    x = qp.solve(pb, q)
    lb, ub = qp.bounds(q)
    assert qp.status == QPStatus.FALLBACK
    assert np.isfinite(x).all() and np.all(x >= lb) and np.all(x <= ub)


def test_unknown_and_missing_solvers_are_config_errors(ur10):
    """A solver qpsolvers does not know, or one not installed, is a one-line error that
    says how to install it."""
    with pytest.raises(ConfigError, match="unknown QP solver"):
        OneResolver(ur10, DT, solver="nope")
    if "gurobi" not in available_solvers():
        with pytest.raises(ConfigError, match="pip install gurobipy"):
            OneResolver(ur10, DT, solver="gurobi")


def test_strict_priority_with_damping_and_nullspace_is_refused():
    """A damped task leaves nothing for a strict secondary objective: refused, with the
    way out named."""
    with pytest.raises(ConfigError, match="weighted"):
        load_task(
            "sawyer_seed_qp",
            {"resolver.damping": 0.1, "resolver.priority": "strict"},
        )


def test_summary_reports_the_comparison():
    """summary.json's qp block: differences over unconstrained and all steps, status counts."""
    s = load_task("ur10_seed_qp").run().summary()
    qp = s["qp"]
    assert qp["max_qd_diff_rel_inactive"] < 1e-8
    assert qp["max_qd_diff_all"] > 1e-3  # where the velocity limits bind it differs
    assert sum(qp["status_counts"].values()) == s["steps"]
    assert qp["status_counts"]["limited"] > 0
    assert s["limit_violations"]["velocity_steps"] == 0


@pytest.mark.parametrize(
    ("solver", "options", "message"),
    [
        ("osqp", {"bogus": 1}, "osqp has no option 'bogus'"),
        ("osqp", {"eps_abs": "tight"}, "osqp refuses them"),
        ("daqp", {"nope": 1.0}, "daqp has no option 'nope'"),
        ("daqp", {"primal_tol": "x"}, "resolver.solver_options.primal_tol"),
        ("proxqp", {"nope": 1}, "proxqp has no option 'nope'"),
        # Values each solver takes at set-up, or not, but cannot solve with:
        ("osqp", {"eps_abs": -1.0}, "resolver.solver_options.eps_abs: osqp refuses -1.0"),
        ("osqp", {"max_iter": 0}, "resolver.solver_options.max_iter: osqp refuses 0"),
        ("proxqp", {"eps_abs": -1.0}, "resolver.solver_options.eps_abs: proxqp cannot solve"),
        ("daqp", {"iter_limit": 0}, "resolver.solver_options.iter_limit: daqp cannot solve"),
        ("clarabel", {"max_iter": 0}, "resolver.solver_options.max_iter: clarabel cannot"),
    ],
)
def test_bad_solver_options_are_config_errors(ur10, solver, options, message):
    """Unknown or badly typed solver options are refused when the resolver is built, in
    one line (not silently dropped, not a failed solve every step)."""
    with pytest.raises(ConfigError, match=re.escape(message)) as info:
        OneResolver(ur10, DT, solver=solver, solver_options=options)
    assert "\n" not in str(info.value)


def test_direct_backend_for_a_solver_without_one_is_a_config_error(ur10):
    """backend: direct exists for daqp, osqp and proxqp only."""
    with pytest.raises(ConfigError, match="'direct' exists for"):
        OneResolver(ur10, DT, solver="clarabel", backend="direct")
