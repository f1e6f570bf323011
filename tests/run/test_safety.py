"""Runtime safety after the resolver: Servo's singularity scaling, velocity scaling, joint
limit margins; recorded per step."""

from __future__ import annotations

import numpy as np
import pytest

from qpik import (
    LAWS,
    Gains,
    Problem,
    Reference,
    follow,
    load_task,
    one_task,
)
from qpik.run.safety import SafetyFilter, SafetyParams, SafetyStatus, singularity_scale

LOWER, HARD, MULT = 17.0, 30.0, 2.0


@pytest.mark.parametrize(
    ("cond", "approaching", "scale", "status"),
    [
        (10.0, True, 1.0, SafetyStatus.OK),
        (17.0, True, 1.0, SafetyStatus.OK),
        (23.5, True, 0.5, SafetyStatus.DECELERATE_SINGULARITY),
        (29.0, True, 1 - 12 / 13, SafetyStatus.DECELERATE_SINGULARITY),
        (30.0, True, 0.0, SafetyStatus.HALT_SINGULARITY),
        (1e9, True, 0.0, SafetyStatus.HALT_SINGULARITY),
        (23.5, False, 0.75, SafetyStatus.LEAVING_SINGULARITY),  # upper = 17 + 13 * 2 = 43
        (30.0, False, 0.5, SafetyStatus.LEAVING_SINGULARITY),
        (1e9, False, 0.5, SafetyStatus.LEAVING_SINGULARITY),  # leaving is never halted
    ],
)
def test_singularity_scale_is_servos_ramp(cond, approaching, scale, status):
    """1 - (c - lower) / (upper - lower), upper the hard stop approaching and
    lower + (hard - lower) multiplier leaving; an approach halts at the hard stop."""
    s, st = singularity_scale(cond, approaching, LOWER, HARD, MULT)
    assert st == status and s == pytest.approx(scale, abs=1e-12)


def _near_wrist_singularity(ur10, q5: float):
    q = np.array([0.3, -1.2, 1.5, -0.4, q5, 0.2])
    ur10.update(q)
    return q, ur10.jacobian().copy()


def test_approaching_is_slowed_and_leaving_is_allowed(ur10):
    """Near the UR10's wrist singularity (q5 -> 0): a task velocity along the singular
    direction that drives q5 toward 0 is slowed (halted past the hard stop), the opposite
    one is let through more."""
    f = SafetyFilter(ur10, SafetyParams(singularity=True), 0.01)
    for q5, expect_halt in ((0.15, False), (0.06, True)):  # cond(J) 22 and 55
        q, J = _near_wrist_singularity(ur10, q5)
        U = np.linalg.svd(J)[0]
        results = {}
        for sign in (1.0, -1.0):
            v = sign * U[:, -1]
            qd = np.linalg.pinv(J) @ v
            toward = np.sign(qd[4]) != np.sign(q5)  # q5 moving toward 0
            f.filter(q, qd, Problem(J, v, np.zeros(6)))
            results[toward] = (f.scale, f.status)
        assert results[True][0] < results[False][0]
        assert results[False][1] == SafetyStatus.LEAVING_SINGULARITY
        if expect_halt:
            assert results[True] == (0.0, SafetyStatus.HALT_SINGULARITY)
        else:
            assert results[True][1] == SafetyStatus.DECELERATE_SINGULARITY


def test_velocity_scaling_keeps_the_direction(ur10, rng):
    """scale: every joint within its limit and the command parallel to the resolver's to
    1e-12; clip: each joint clipped."""
    scale = SafetyFilter(ur10, SafetyParams(velocity="scale"), 0.01)
    clip = SafetyFilter(ur10, SafetyParams(velocity="clip"), 0.01)
    for _ in range(20):
        qd = rng.normal(scale=5.0, size=6)
        out = scale.filter(np.zeros(6), qd, None).copy()
        assert np.all(np.abs(out) <= ur10.v_max + 1e-12)
        cos = out @ qd / (np.linalg.norm(out) * np.linalg.norm(qd))
        assert abs(cos - 1.0) < 1e-12
        if np.any(np.abs(qd) > ur10.v_max):
            assert scale.status == SafetyStatus.SCALED_VELOCITY
        clipped = clip.filter(np.zeros(6), qd, None)
        np.testing.assert_array_equal(clipped, np.clip(qd, -ur10.v_max, ur10.v_max))


def test_joint_limit_margin_slows_and_never_crosses(ur10):
    """A closed-form run driving the elbow into its limit: it slows within the margin,
    halts at the limit, never crosses it; motion away from a limit is free."""
    q0 = np.array([0.3, -1.2, 2.6, -1.0, 1.2, 0.2])
    target_q = q0.copy()
    target_q[2] = 4.0  # beyond the elbow's pi limit
    ref = Reference.constant(*ur10.fk(np.array([0.3, -1.2, 3.1, -1.0, 1.2, 0.2])), 300, 0.01)
    law = LAWS["quaternion"](ur10, Gains.of(5.0, 5.0))
    ctrl = one_task(ur10, law, 0.01, "pinv")
    out = follow(ctrl, ref, q0, safety=SafetyParams(joint_limit_margin=0.2, velocity="scale"))
    assert np.all(out.q[:, 2] <= ur10.q_max[2] + 1e-12)
    names = set(out.safety.names)
    assert "decelerate_joint_limit" in names
    f = SafetyFilter(ur10, SafetyParams(joint_limit_margin=0.2), 0.01)
    at_limit = q0.copy()
    at_limit[2] = ur10.q_max[2]
    away = np.array([0, 0, -1.0, 0, 0, 0])
    np.testing.assert_array_equal(f.filter(at_limit, away, None), away)
    assert f.status == SafetyStatus.OK
    f.filter(at_limit, -away, None)
    assert f.status == SafetyStatus.HALT_JOINT_LIMIT and f.scale == 0.0


def test_a_task_records_the_safety_filter(tmp_path):
    """safety: in a task file: steps.csv gains the safety columns, summary.json its
    counts, and no command exceeds the velocity limits on the seed path."""
    from qpik.sinks.files import SAFETY_COLUMNS, write_results

    out = load_task("ur10_seed", {"safety": {"velocity": "scale"}}).run()
    s = out.summary()
    assert s["limit_violations"]["velocity_steps"] == 0
    assert s["safety"]["status_counts"]["scaled_velocity"] > 0
    write_results(out, tmp_path)
    header = (tmp_path / "steps.csv").read_text().splitlines()[0].split(",")
    assert all(c in header for c in SAFETY_COLUMNS)
    plain = load_task("ur10_seed").run().summary()
    assert "safety" not in plain and plain["limit_violations"]["velocity_steps"] > 0


def test_model_without_velocity_limits_is_reported(tmp_path):
    """A model with no velocity limits: the summary names the unlimited joints."""
    import mujoco

    from qpik import Robot

    xml = """<mujoco><worldbody><body><joint name="a" type="hinge" range="-1 1"/>
      <geom size="0.05"/><body pos="0 0 0.5"><joint name="b" type="hinge" axis="0 1 0"
      range="-1 1"/><geom size="0.05"/><site name="tip" pos="0 0 0.5"/></body></body>
      </worldbody></mujoco>"""
    robot = Robot(mujoco.MjModel.from_xml_string(xml), "tip")
    assert robot.joints_without_velocity_limit == ["a", "b"]


def test_safety_on_a_masked_task():
    """The singularity check reads the masked task's own rows (3 x n for position only):
    a position-only Sawyer run with every feature on stays within the velocity limits."""
    out = load_task(
        "sawyer_seed_qp",
        {"law.mask": [1, 1, 1, 0, 0, 0], "safety": {"singularity": True, "velocity": "scale"}},
    ).run()
    assert out.summary()["limit_violations"]["velocity_steps"] == 0
    assert np.isfinite(out.safety.cond).all()


def test_qp_diagnostics_compare_the_resolvers_own_command():
    """With the safety filter slowing the arm, the QP-vs-closed-form record still compares
    the resolver's own command (before the filter), so the twin agreement holds."""
    out = load_task("ur10_seed_qp", {"safety": {"singularity": True}}).run()
    s = out.summary()
    assert sum(v for k, v in s["safety"]["status_counts"].items() if k != "ok") > 0
    assert s["qp"]["max_qd_diff_rel_inactive"] < 1e-8


def test_singular_start_task_leaves_the_singularity_within_the_limits():
    """sawyer_singular_start (q = 0, cond(J) ~ 1e17): with the filter no command leaves
    the velocity limits and steps are let out of the singularity; the same J^+ without
    the filter commands far over the limits."""
    from qpik.task import load_task

    safe = load_task("sawyer_singular_start").run().summary()
    assert safe["max_cond"] > 1e15  # it really starts singular
    assert safe["limit_violations"]["velocity_steps"] == 0
    assert safe["safety"]["status_counts"]["leaving_singularity"] > 0
    assert safe["final_e_pos"] < 1e-3  # [m] and it gets where it was sent
    bare = (
        load_task(
            "sawyer_singular_start",
            {"safety": {"singularity": False, "velocity": "off", "joint_limit_margin": None}},
        )
        .run()
        .summary()
    )
    assert bare["limit_violations"]["velocity_steps"] > 10
    assert bare["max_joint_speed"] > 50 * safe["max_joint_speed"]


@pytest.mark.parametrize(
    ("distance", "rate", "scale", "status"),
    [
        (0.2, -1.0, 1.0, 0),  # out of range (d_det 0.1): no row, never scaled
        (0.08, 0.5, 1.0, 0),  # opening: free
        (0.06, -0.01, 0.5, 8),  # (0.06 - 0.02) / (0.1 - 0.02)
        (0.03, -0.01, 0.125, 8),
        (0.06, -400.0, 0.05, 8),  # the step cap: 0.04 / (400 * 0.002) below 0.5
        (0.02, -0.01, 0.0, 9),  # at d_min, closing: halt
        (0.01, 0.3, 1.0, 0),  # inside d_min but opening: free
    ],
)
def test_collision_scale_is_the_linear_slow_down(distance, rate, scale, status):
    """(d - d_min) / (d_det - d_min) for a closing pair, capped so one step cannot pass
    d_min; 0 at d_min; opening pairs and pairs out of range are free."""
    from qpik.run._kernels import collision_scale

    jac = np.array([[1.0, 0.0]])
    qd = np.array([rate, 0.0])
    count = int(distance < 0.1)
    s, code = collision_scale(jac, np.array([distance]), count, qd, 0.02, 0.1, 0.002)
    assert s == pytest.approx(scale) and code == status


def test_the_filter_stops_a_closed_form_at_d_min():
    """ur10_obstacle: J^+ with safety.collision slows down and rests at d_min (never
    below, as MuJoCo measures it), where the same run without the filter goes into the
    sphere."""
    safe = load_task("ur10_obstacle").run()
    free = load_task("ur10_obstacle", {"safety": {}}).run()
    d_min = safe.collision.minimum_distance
    assert safe.collision.distance.min() >= d_min - 1e-9
    assert np.count_nonzero(safe.safety.status == SafetyStatus.DECELERATE_COLLISION) > 100
    assert free.collision.distance.min() < 0.0
    assert free.e_pos.max() < 1e-3 < safe.e_pos[-1]  # the filter gave up the path
