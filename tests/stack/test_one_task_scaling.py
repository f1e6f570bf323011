"""Direction scaling (resolver.scaling: direction) of the stack of one and adaptive timing:
the QP keeps the commanded direction under the limits, and the reference's clock follows
its alpha."""

from __future__ import annotations

import numpy as np
import pytest
from robotkit import random_q

from qpik import LAWS, ConfigError, Gains, Sample, load_task, one_task
from qpik.resolvers.qp.status import QPStatus

DT = 0.01  # [s]
K = 1.0  # [1/s]


def scaled_and_plain(robot):
    """The quaternion law as a stack of one, with direction scaling and without (a law
    each: a law is one task's, its problem written in that stack's rows)."""
    scaled = one_task(robot, LAWS["quaternion"](robot, Gains.of(K, K)), DT, scaling="direction")
    return scaled, one_task(robot, LAWS["quaternion"](robot, Gains.of(K, K)), DT)


def _sample(robot, q, rng, ff, offset):
    """A target ``offset`` [m] from the tool's pose at ``q``, moving at the twist ``ff``."""
    p, quat = robot.fk(q)
    return Sample.from_pose(p + rng.normal(size=3) * offset, quat, ff)


def test_scaled_qp_is_the_strict_qp_where_alpha_one_is_feasible(robot, rng):
    """With a feedforward the limits allow, alpha = 1 and the command is the strict QP's
    (the closed-form twin) to solver precision."""
    scaled, plain = scaled_and_plain(robot)
    checked = 0
    for _ in range(20):
        q = random_q(robot, rng)
        sample = _sample(robot, q, rng, rng.normal(size=6) * 0.02, 0.01)  # [m/s, rad/s] slow
        a = scaled.step(q, sample).copy()
        b = plain.step(q, sample).copy()
        if plain.resolver.status != QPStatus.OK or np.linalg.cond(plain.last_problem.J) > 1e3:
            continue
        assert scaled.resolver.last_alpha == pytest.approx(1.0, abs=1e-9)
        np.testing.assert_allclose(a, b, atol=1e-9 * max(1.0, np.abs(b).max()))
        checked += 1
    assert checked >= 10


def test_scaled_qp_keeps_the_direction_under_the_limits(ur10, rng):
    """A feedforward far over the velocity limits: the command stays in the limits, does
    the scaled task exactly (J q_dot = alpha v_ff + v_fb), and alpha is the largest that
    fits (a joint at its velocity bound)."""
    scaled, _ = scaled_and_plain(ur10)
    checked = 0
    for _ in range(20):
        q = random_q(ur10, rng)
        ur10.update(q)
        if np.linalg.cond(ur10.jacobian()) > 200 or np.any(ur10.q_max - np.abs(q) < 0.1):
            continue  # (near a position limit the feedback alone may be out of reach)
        ff = rng.normal(size=6) * 20.0  # [m/s, rad/s] far too fast
        scaled.reset()
        qd = scaled.step(q, _sample(ur10, q, rng, ff, 1e-3)).copy()
        pb = scaled.last_problem
        fb = pb.v - ff  # the law's feedback K e
        alpha = scaled.resolver.last_alpha
        assert 0.0 < alpha < 1.0
        assert np.all(np.abs(qd) <= ur10.v_max + 1e-12)
        np.testing.assert_allclose(pb.J @ qd, alpha * ff + fb, atol=1e-8)
        assert np.max(np.abs(qd) / ur10.v_max) == pytest.approx(1.0, abs=1e-3)
        assert scaled.resolver.status == QPStatus.LIMITED
        checked += 1
    assert checked >= 5


def test_adaptive_seed_qp_keeps_the_path(tmp_path):
    """ur10_seed_scaled_qp: the seed path within 15 mm (ur10_seed_qp leaves it by more
    than 100 mm), no limit crossed, the path slower by the reported time."""
    fixed = load_task("ur10_seed_qp").run().summary()
    adaptive = load_task("ur10_seed_scaled_qp").run()
    s = adaptive.summary()
    assert fixed["max_e_pos"] > 0.1 and s["max_e_pos"] < 0.015
    assert s["limit_violations"]["velocity_steps"] == 0
    assert s["limit_violations"]["position_steps"] == 0
    timing = s["timing"]
    assert timing["path_covered"] == 1.0 and timing["time_lost"] > 0.0
    assert timing["path_duration"] == pytest.approx(
        timing["nominal_duration"] + timing["time_lost"]
    )
    assert s["steps"] == round(timing["path_duration"] / s["dt"]) + 1
    # The tracked reference ends at the path's end, and it moves no faster than nominal.
    np.testing.assert_allclose(adaptive.reference.position[-1], fixed_end())
    assert 0.0 < timing["min_alpha"] < 1.0


def fixed_end() -> np.ndarray:
    task = load_task("ur10_seed_qp")
    return task.reference.position[-1]


def test_feedforward_reaches_a_masked_resolver(sawyer):
    """A masked law hands the resolver its rows of the reference twist."""
    law = LAWS["quaternion"](sawyer, Gains.of(1.0, 1.0), mask=[1, 1, 1, 0, 0, 0])
    controller = one_task(sawyer, law, DT, scaling="direction")
    task = load_task("sawyer_seed")
    sample = task.reference.sample(20)
    controller.step(sawyer.q_home() + 0.1, sample)
    np.testing.assert_array_equal(controller.resolver.scaling.feedforward, sample.twist[:3])


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"resolver.scaling": "direction"}, "resolver"),  # pinv: no QP
        ({"resolver": {"name": "qp", "damping": 0.05, "scaling": "direction"}}, "resolver"),
        ({"reference.timing": "adaptive"}, "reference.timing"),
        (
            {"resolver": {"name": "qp", "backend": "mink", "scaling": "direction"}},
            "resolver.scaling",
        ),
    ],
)
def test_scaling_needs_the_strict_qp(overrides, field):
    """Direction scaling on anything but the strict QP, adaptive timing without it, and
    mink (whose variable has no room for alpha) are one-line errors naming the field."""
    with pytest.raises(ConfigError) as err:
        load_task("ur10_seed", overrides)
    assert field in str(err.value) and "\n" not in str(err.value)
