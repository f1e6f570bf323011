"""The QP resolvers' safety promise: no command ever leaves the joint velocity limits.

Starts inside, exactly at, within the margin of and outside the position limits; random
targets; both robots; every installed solver, every backend, both priorities, every
failure policy, acceleration limits on and off; the kinematic and the physics plant
(with measurement noise). Where a position bound cannot be met within the velocity
limits, the velocity limits win and the step's status is ``recovering``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from robotkit import make_robot

from qpik import (
    LAWS,
    ConfigError,
    ControlError,
    Gains,
    Manipulability,
    Reference,
    follow,
    one_task,
)
from qpik.resolvers import QPLimits, QPStatus, available_solvers
from qpik.run.physics import PhysicsParams
from qpik.task import load_task

ROBOTS = {"ur10": make_robot("ur10"), "sawyer": make_robot("sawyer")}
SOLVERS = sorted(set(available_solvers()) & {"daqp", "osqp", "proxqp", "clarabel", "piqp"})
TOL = 1e-9  # [rad/s] the promise holds to rounding

START_KINDS = ("inside", "at", "margin", "outside")


def _start(robot, rng, kind: str, margin: float) -> np.ndarray:
    """A joint vector inside the limits less the margin, then one joint moved to the kind
    asked for."""
    lo = np.maximum(robot.q_min, -np.pi)
    hi = np.minimum(robot.q_max, np.pi)
    q = rng.uniform(lo + margin + 0.05, hi - margin - 0.05)
    if kind == "inside":
        return q
    i = int(rng.integers(robot.n))
    upper = bool(rng.integers(2))
    limit = robot.q_max[i] if upper else robot.q_min[i]
    inward = -1.0 if upper else 1.0
    if kind == "at":
        q[i] = limit
    elif kind == "margin":
        q[i] = limit + inward * rng.uniform(0.0, margin)
    else:  # outside: from a hair to well beyond one step at v_max
        q[i] = limit - inward * rng.uniform(1e-6, 1.5)
    return q


def _controller(robot, dt, solver, backend, priority, policy, accel, margin, objective):
    obj = Manipulability(robot, 5.0) if objective else None
    damping = 0.05 if priority == "weighted" and not objective else 0.0
    limits = QPLimits(acceleration=accel, margin=margin)
    return one_task(
        robot,
        LAWS["quaternion"](robot, Gains.of(10.0, 10.0)),
        dt,
        solver=solver,
        backend=backend,
        damping=damping,
        objective=obj,
        priority=priority,
        limits=limits,
        on_failure=policy,
    )


def _target(robot, rng, steps, dt) -> Reference:
    """A random pose: reachable (FK of a random q) or pushed up to 0.5 m off it."""
    lo = np.maximum(robot.q_min, -np.pi)
    hi = np.minimum(robot.q_max, np.pi)
    p, quat = robot.fk(rng.uniform(lo, hi))
    p = p + rng.uniform(-0.5, 0.5, 3) * float(rng.integers(2))
    return Reference.constant(p, quat, steps, dt)


def _check(robot, results, start: str, kinematic: bool) -> None:
    """Every command finite and within the velocity limits; on the kinematic plant from a
    start inside the limits, every position within them (and no recovery from inside the
    margin)."""
    assert np.isfinite(results.qd).all()
    over = np.abs(results.qd) - robot.v_max
    assert over.max() <= TOL, f"command over the velocity limit by {over.max():.3g} rad/s"
    if kinematic and start != "outside":
        assert np.all(results.q >= robot.q_min - TOL) and np.all(results.q <= robot.q_max + TOL)
    if start == "inside":
        assert np.all(results.qp.status != QPStatus.RECOVERING)


configs = st.fixed_dictionaries(
    {
        "robot": st.sampled_from(sorted(ROBOTS)),
        "solver": st.sampled_from(SOLVERS),
        "priority": st.sampled_from(["strict", "weighted"]),
        "policy": st.sampled_from(["hold", "fallback", "abort"]),
        "start": st.sampled_from(START_KINDS),
        "accel": st.sampled_from([None, 20.0]),
        "margin": st.sampled_from([0.0, 0.05, 0.3]),
        "objective": st.booleans(),
        "seed": st.integers(0, 2**31 - 1),
    }
)


def _run(cfg, dt, steps, backend="auto", solver=None, physics=None):
    """One randomized run of ``cfg``; None where the ``abort`` policy raised (it must be
    the only way a run ends without commands)."""
    robot = ROBOTS[cfg["robot"]]
    rng = np.random.default_rng(cfg["seed"])
    q0 = _start(robot, rng, cfg["start"], cfg["margin"])
    ctrl = _controller(
        robot,
        dt,
        solver or cfg["solver"],
        backend,
        cfg["priority"],
        cfg["policy"],
        cfg["accel"],
        cfg["margin"],
        cfg["objective"],
    )
    try:
        return follow(ctrl, _target(robot, rng, steps, dt), q0, physics=physics)
    except ControlError:
        assert cfg["policy"] == "abort"  # abort raises instead of commanding
        return None


@pytest.mark.slow  # 120 random runs
@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cfg=configs)
def test_kinematic_commands_never_leave_the_velocity_limits(cfg):
    """Kinematic plant: every command within the velocity limits; from a start inside,
    every position within the position limits."""
    out = _run(cfg, 0.01, 25)
    if out is not None:
        _check(ROBOTS[cfg["robot"]], out, cfg["start"], kinematic=True)


@pytest.mark.parametrize("backend", ["qpsolvers", "mink"])
@settings(max_examples=40, deadline=None)
@given(cfg=configs)
def test_other_backends_keep_the_velocity_limits(backend, cfg):
    """The qpsolvers and mink backends keep the same promise."""
    solver = "daqp" if backend == "mink" else cfg["solver"]
    out = _run(cfg, 0.01, 10, backend=backend, solver=solver)
    if out is not None:
        _check(ROBOTS[cfg["robot"]], out, cfg["start"], kinematic=True)


@pytest.mark.slow  # 60 random physics runs
@settings(max_examples=60, deadline=None)
@given(cfg=configs, noise=st.sampled_from([0.0, 0.01, 0.05]))
def test_physics_commands_never_leave_the_velocity_limits(cfg, noise):
    """Physics plant with measurement noise: every command within the velocity limits,
    also when the noisy measurement lies outside a position limit."""
    params = PhysicsParams(noise=noise, seed=cfg["seed"] % 1000)
    out = _run(cfg, 0.002, 20, physics=params)
    if out is not None:
        _check(ROBOTS[cfg["robot"]], out, "outside" if noise else cfg["start"], kinematic=False)


# --------------------------------------------------------------- the reported cases
def test_margin_wider_than_a_joint_range_is_a_config_error():
    """Issue case 1: ``margin: 4.0`` on the UR10 leaves no room in the elbow's 2 pi
    range; a one-line error names the field and the joint (it commanded 62.9 rad/s)."""
    task = {
        "name": "margin_over_range",
        "robot": {"model": "ur10", "base": {"position": [0, 0, 1]}},
        "reference": {"type": "seed", "zoffset": 1.0},
        "law": {"name": "quaternion", "gain": 10.0},
        "resolver": {"name": "qp", "solver": "daqp", "limits": {"margin": 4.0}},
        "start": {"ik_guess": [-0.73, -2.17, -2.21, 2.81, -1.57, -2.3]},
    }
    with pytest.raises(ConfigError, match=r"resolver\.limits\.margin.*elbow_joint") as err:
        load_task(task)
    assert "\n" not in str(err.value)


def test_start_at_a_lower_limit_with_a_margin_moves_in_at_the_velocity_limit(ur10):
    """Issue case 1b: exactly at a lower limit with ``margin: 0.05`` (the margin's edge is
    farther than one step at v_max): at most v_max inward, status ``recovering``."""
    dt = 0.01
    q0 = np.array([0.0, -1.5, ur10.q_min[2], -1.5, -1.57, 0.0])
    ref = Reference.constant(*ur10.fk(q0), 30, dt)
    law = LAWS["quaternion"](ur10, Gains.of(10, 10))
    out = follow(one_task(ur10, law, dt, limits=QPLimits(margin=0.05)), ref, q0)
    assert np.abs(out.qd).max() <= ur10.v_max.max() + TOL
    assert out.qd[0, 2] == pytest.approx(ur10.v_max[2], rel=1e-12)
    assert out.qp.status[0] == QPStatus.RECOVERING
    assert out.q[-1, 2] >= ur10.q_min[2] + 0.05 - 1e-12  # inside the margin's edge at the end


@pytest.mark.parametrize("noise", [0.01, 0.05])
def test_noise_at_a_limit_in_physics_keeps_the_velocity_limits(noise):
    """Issue case 2: the wrist resting at its limit under measurement noise in physics
    (it was commanded up to 11 and 55.7 rad/s)."""
    task = {
        "name": "noise_at_limit",
        "robot": {"model": "ur10", "base": {"position": [0, 0, 1]}},
        "reference": {
            "type": "waypoints",
            "waypoints": [
                {"position": [0.5021, 0.0006, 1.1028], "quat": [0.0030, -0.5807, 0.8141, -0.0035]}
            ],
            "duration": 1.0,
            "dt": 0.002,
        },
        "law": {"name": "quaternion", "gain": 20.0},
        "resolver": {"name": "qp", "solver": "daqp"},
        "start": {"q": [2.81, -1.34, 2.52, -2.76, -1.57, -6.283185307179586]},
        "simulation": {"type": "physics", "gravity": True, "noise": noise},
    }
    out = load_task(task).run()
    robot = out.robot
    assert np.abs(out.qd).max() <= robot.v_max.max() + TOL
    assert np.all(np.abs(out.qd) <= robot.v_max + TOL)
    assert out.summary()["qp"]["status_counts"]["recovering"] > 0


def test_start_far_below_a_limit_with_fallback_moves_back_at_the_limit(ur10):
    """Issue case 3: 1 rad below the pan joint's lower limit, ``on_failure: fallback``, dt
    0.01 s: the pan joint comes back at exactly its velocity limit (it was commanded
    (q_min - q) / dt = 97.9 rad/s)."""
    dt = 0.01
    q0 = np.array([ur10.q_min[0] - 1.0, -1.5, -1.5, -1.5, -1.57, 0.0])
    ref = Reference.constant(*ur10.fk(q0), 20, dt)
    law = LAWS["quaternion"](ur10, Gains.of(10, 10))
    out = follow(one_task(ur10, law, dt, on_failure="fallback"), ref, q0)
    np.testing.assert_allclose(out.qd[:, 0], ur10.v_max[0], rtol=1e-12)
    assert np.all(np.abs(out.qd) <= ur10.v_max + TOL)
    assert np.all(out.qp.status == QPStatus.RECOVERING)
    assert out.summary()["qp"]["status_counts"]["recovering"] == 20
