"""Robot models: forward kinematics against the vendors' kinematics, Jacobians against
finite differences, limits, base placement and model errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from published_kinematics import (
    SAWYER_DH,
    SAWYER_LIMITS,
    UR10_DH,
    UR10_LIMITS,
    dh_chain,
    sawyer_urdf_chain,
)
from robotkit import make_robot, random_q

from qpik import Robot, RobotModelError
from qpik.model.jacobian_derivative import jacobian_derivative, jacobian_derivative_inner
from qpik.model.rotations import eul2quat, quat2eul, quat2mat, quat_conj, quat_log, quat_mul


def test_ur10_fk_equals_dh_table(ur10, rng):
    """UR10 tool0 pose equals UR's standard DH table to 1e-9 at random joint vectors."""
    for _ in range(200):
        q = rng.uniform(-2 * np.pi, 2 * np.pi, 6)
        p, quat = ur10.fk(q)
        T = dh_chain(q, UR10_DH)
        assert np.abs(p - T[:3, 3]).max() < 1e-9
        assert np.abs(quat2mat(quat) - T[:3, :3]).max() < 1e-9


def test_ur10_fk_at_zero_matches_published_flange_position(ur10):
    """At q = 0 the flange is at (-1.1843, -0.2561, 0.0116) in the DH base frame."""
    p, _ = ur10.fk(np.zeros(6))
    np.testing.assert_allclose(p, [-1.1843, -0.256141, 0.0116], atol=1e-12)


def test_sawyer_fk_equals_urdf(sawyer, rng):
    """Sawyer right_hand pose equals the URDF joint-origin chain to 1e-9."""
    for _ in range(200):
        q = random_q(sawyer, rng)
        p, quat = sawyer.fk(q)
        T = sawyer_urdf_chain(q)
        assert np.abs(p - T[:3, 3]).max() < 1e-9
        assert np.abs(quat2mat(quat) - T[:3, :3]).max() < 1e-9


def test_sawyer_fk_matches_dh_table(sawyer, rng):
    """The DH table (exact pi) agrees with the URDF's 3.1416 and 1.570796 literals to ~1e-5."""
    for _ in range(50):
        q = random_q(sawyer, rng)
        p, quat = sawyer.fk(q)
        T = dh_chain(q, SAWYER_DH)
        assert np.abs(p - T[:3, 3]).max() < 1e-6
        assert np.abs(quat2mat(quat) - T[:3, :3]).max() < 2e-5


def test_sawyer_named_poses(sawyer):
    """q = 0 puts right_hand at (1.0155, 0.1603, 0.317); neutral at (0.4496, 0.1603, 0.2158)."""
    p, _ = sawyer.fk(np.zeros(7))
    np.testing.assert_allclose(p, [1.0155, 0.1603, 0.317], atol=1e-6)
    p, _ = sawyer.fk(np.array([0, -1.18, 0, 2.18, 0, 0.57, 3.3161]))
    np.testing.assert_allclose(p, [0.4496, 0.1603, 0.2158], atol=1e-4)


@pytest.mark.parametrize(("name", "table"), [("ur10", UR10_LIMITS), ("sawyer", SAWYER_LIMITS)])
def test_limits_are_the_published_ones(name, table):
    """Joint names, position and velocity limits as published."""
    r = make_robot(name)
    assert r.joint_names == list(table)
    lo, hi, v = np.array(list(table.values())).T
    np.testing.assert_allclose(r.q_min, lo, atol=1e-12)
    np.testing.assert_allclose(r.q_max, hi, atol=1e-12)
    np.testing.assert_allclose(r.v_max, v, atol=1e-12)


def _fd_jacobian(robot: Robot, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    J = np.zeros((6, robot.n))
    for i in range(robot.n):
        dq = np.zeros(robot.n)
        dq[i] = h
        p1, q1 = robot.fk(q + dq)
        p0, q0 = robot.fk(q - dq)
        J[:3, i] = (p1 - p0) / (2 * h)
        J[3:, i] = quat_log(quat_mul(q1, quat_conj(q0))) / (2 * h)  # world-frame rotation
    return J


def test_geometric_jacobian_matches_finite_differences(robot, rng):
    """J = [J_p; J_o] (Eq. 20-21): linear rows d p / dq, angular rows the world-frame
    rotation rate, both against central differences of forward kinematics."""
    for _ in range(20):
        q = random_q(robot, rng)
        J_fd = _fd_jacobian(robot, q)
        robot.update(q)
        J = robot.jacobian().copy()
        np.testing.assert_allclose(J, J_fd, atol=1e-7)


def test_jacobian_at_leaves_state_untouched(robot, rng):
    """jacobian_at works on scratch data: the robot's own state is unchanged."""
    q, q_other = random_q(robot, rng), random_q(robot, rng)
    robot.update(q)
    before = robot.position.copy()
    J_other = robot.jacobian_at(q_other)
    np.testing.assert_array_equal(robot.position, before)
    robot.update(q_other)
    np.testing.assert_allclose(J_other, robot.jacobian(), atol=1e-15)


def test_analytical_jacobian_matches_finite_differences_of_euler_angles(robot, rng):
    """J_A = d [p; phi_ZYX] / dq (Eq. 3), away from the pitch +-pi/2 singularity."""
    checked = 0
    while checked < 10:
        q = random_q(robot, rng)
        _, quat = robot.fk(q)
        if abs(np.cos(quat2eul(quat)[1])) < 0.2:
            continue
        J_A = robot.analytical_jacobian(q)
        h = 1e-6
        J_fd = np.zeros_like(J_A)
        for i in range(robot.n):
            dq = np.zeros(robot.n)
            dq[i] = h
            p1, q1 = robot.fk(q + dq)
            p0, q0 = robot.fk(q - dq)
            J_fd[:3, i] = (p1 - p0) / (2 * h)
            d = quat2eul(q1) - quat2eul(q0)
            J_fd[3:, i] = (d + np.pi) % (2 * np.pi) - np.pi
            J_fd[3:, i] /= 2 * h
        np.testing.assert_allclose(J_A, J_fd, atol=1e-6)
        checked += 1


def test_base_pose_moves_the_chain(rng):
    """A base position and orientation compose in front of the model's root body."""
    plain = make_robot("ur10")
    qb = eul2quat(np.array([0.7, 0.0, 0.0]))
    placed = make_robot("ur10", base_position=np.array([0.1, -0.2, 1.0]), base_quat=qb)
    q = random_q(plain, rng)
    p0, _ = plain.fk(q)
    p1, _ = placed.fk(q)
    np.testing.assert_allclose(p1, quat2mat(qb) @ p0 + [0.1, -0.2, 1.0], atol=1e-12)


def test_missing_model_file(tmp_path):
    """A missing file is a RobotModelError that names it."""
    with pytest.raises(RobotModelError, match="not found"):
        Robot(tmp_path / "nope.xml", "tool0")


def test_broken_model_file(tmp_path):
    """MuJoCo's parse error becomes one line."""
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(RobotModelError, match="cannot load") as info:
        Robot(bad, "tool0")
    assert "\n" not in str(info.value)


def test_unknown_site_lists_the_sites():
    """An unknown site name lists the model's sites."""
    from qpik import builtin_robot_path

    with pytest.raises(RobotModelError, match="tool0"):
        Robot(builtin_robot_path("ur10"), "flange")


def test_free_joint_on_the_chain_is_refused(tmp_path):
    """Free (and ball) joints on the chain are refused with a message naming the joint."""
    xml = tmp_path / "free.xml"
    xml.write_text(
        '<mujoco><worldbody><body name="b"><freejoint name="float"/><geom size="0.1"/>'
        '<site name="tip"/></body></worldbody></mujoco>'
    )
    with pytest.raises(RobotModelError, match="'float'.*free joint"):
        Robot(xml, "tip")


def test_user_model_with_extra_joints(tmp_path):
    """A user's arm: only joints on the path to the site are controlled; velocity limits
    default to unbounded."""
    xml = tmp_path / "arm.xml"
    xml.write_text(
        """<mujoco><compiler angle="radian"/><worldbody>
        <body name="l1"><joint name="j1" axis="0 0 1" range="-1 1"/><geom type="capsule" size="0.05" fromto="0 0 0 0.3 0 0"/>
          <body name="l2" pos="0.3 0 0"><joint name="j2" axis="0 1 0"/><geom type="capsule" size="0.05" fromto="0 0 0 0.3 0 0"/>
            <site name="tip" pos="0.3 0 0"/>
          </body>
          <body name="other" pos="0 0.2 0"><joint name="finger" axis="1 0 0"/><geom size="0.02"/></body>
        </body></worldbody></mujoco>"""
    )
    r = Robot(xml, "tip")
    assert r.joint_names == ["j1", "j2"]
    assert np.isinf(r.v_max).all()
    assert r.q_min[0] == -1 and np.isinf(r.q_min[1])
    p, _ = r.fk(np.array([np.pi / 2, 0.0]))
    np.testing.assert_allclose(p, [0, 0.6, 0], atol=1e-12)


def test_jacobian_derivative_matches_finite_differences(robot, rng):
    """dJ/dq_i of the serial hinge chain, from J alone, against central differences of J;
    the O(n) contraction <A, dJ/dq_i> equals the full tensor's."""
    assert robot.serial_hinges
    for _ in range(5):
        q = random_q(robot, rng)
        J = robot.jacobian_at(q)
        H = jacobian_derivative(J)
        h = 1e-6
        for i in range(robot.n):
            dq = np.zeros(robot.n)
            dq[i] = h
            H_fd = (robot.jacobian_at(q + dq) - robot.jacobian_at(q - dq)) / (2 * h)
            np.testing.assert_allclose(H[i], H_fd, atol=1e-8)
        A = rng.normal(size=J.shape)
        np.testing.assert_allclose(
            jacobian_derivative_inner(J, A), np.einsum("rc,irc->i", A, H), atol=1e-12
        )


URDF = """<?xml version="1.0"?>
<robot name="three_link">
  <link name="base"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l1"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l3"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2.0"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="1.5"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10"/></joint>
</robot>
"""


def test_urdf_with_a_frame_and_its_velocity_limits(tmp_path):
    """A URDF (no sites): robot.frame adds the tool site on a body at an offset, the URDF's
    velocity limits are read, a joint without one is reported, and the YAML's
    velocity_limits set it; FK puts the tool where the URDF says."""
    from qpik import load_task

    (tmp_path / "arm.urdf").write_text(URDF)
    robot = Robot(tmp_path / "arm.urdf", "", frame=("l3", (0.3, 0.0, 0.0)))
    np.testing.assert_allclose(robot.v_max[:2], [2.0, 1.5])
    assert robot.joints_without_velocity_limit == ["j3"]
    p, _ = robot.fk(np.zeros(3))
    np.testing.assert_allclose(p, [0.7, 0.0, 0.5], atol=1e-12)
    task = {
        "name": "urdf",
        "robot": {
            "model": "arm.urdf",
            "frame": {"body": "l3", "offset": [0.3, 0, 0]},
            "velocity_limits": {"j3": 1.0},
        },
        "reference": {
            "type": "waypoints",
            "dt": 0.01,
            "duration": 1.0,
            "waypoints": [{"position": [0.6, 0.1, 0.6]}],
        },
        "law": {"mask": [1, 1, 1, 0, 0, 0]},  # three joints: three rows at most
        "start": {"q": [0.0, 0.0, 0.0]},
    }
    (tmp_path / "task.yaml").write_text(__import__("yaml").safe_dump(task))
    t = load_task(tmp_path / "task.yaml")
    np.testing.assert_allclose(t.robot.v_max, [2.0, 1.5, 1.0])
    assert t.run().summary()["joints_without_velocity_limit"] == []


def test_missing_body_for_a_frame_names_the_bodies(tmp_path):
    """robot.frame on a body the model lacks: one line listing the bodies."""
    (tmp_path / "arm.urdf").write_text(URDF)
    with pytest.raises(RobotModelError, match=r"robot\.frame\.body.*l3"):
        Robot(tmp_path / "arm.urdf", "", frame=("nope", (0.0, 0.0, 0.0)))


def test_quat_returns_a_value_no_later_call_changes(ur10, rng):
    """Robot.quat() gives a new array (or writes the caller's own ``out``): a value kept
    across another update and another quat() call is not overwritten. The service kept one
    such buffer as a move's start orientation, and the reachability IK overwrote it."""
    q0, q1 = random_q(ur10, rng), random_q(ur10, rng)
    ur10.update(q0)
    kept = ur10.quat()
    expected = kept.copy()
    ur10.update(q1)
    later = ur10.quat()
    np.testing.assert_array_equal(kept, expected)
    assert not np.allclose(later, expected)
    out = np.zeros(4)
    assert ur10.quat(out) is out
    np.testing.assert_array_equal(out, later)
    ur10.update(q0)  # fk gives copies too
    p, quat = ur10.fk(q1)
    ur10.update(q0)
    np.testing.assert_array_equal(quat, later)
    assert not np.allclose(p, ur10.position)


def _arm(tmp_path, joint: str, extra: str = "") -> Path:
    xml = tmp_path / "arm.xml"
    xml.write_text(
        f"""<mujoco><compiler angle="radian"/><worldbody>
        <body name="l1">{joint}<geom type="capsule" size="0.05" fromto="0 0 0 0.3 0 0"/>
          <site name="tip" pos="0.3 0 0"/></body></worldbody>{extra}</mujoco>"""
    )
    return xml


def test_a_joint_range_with_min_above_max_is_refused(tmp_path):
    """range="1 -1" on a chain joint (which MuJoCo's autolimits would load as a joint with
    no limits at all): one line naming the joint and its range."""
    xml = _arm(tmp_path, '<joint name="j1" axis="0 0 1" range="1 -1"/>')
    with pytest.raises(RobotModelError, match=r"joint 'j1'.*\[1, -1\].*min above max"):
        Robot(xml, "tip")


def test_a_velocity_limit_for_a_joint_the_model_lacks_is_refused(tmp_path):
    """A qpik:velocity_limit numeric naming no joint of the model is a typo: refused."""
    xml = _arm(
        tmp_path,
        '<joint name="j1" axis="0 0 1"/>',
        '<custom><numeric name="qpik:velocity_limit:j9" data="1.0"/></custom>',
    )
    with pytest.raises(RobotModelError, match="'j9'.*does not have"):
        Robot(xml, "tip")


@pytest.mark.parametrize(
    ("value", "why"), [("fast", "not a number"), ("-1.5", "finite number >= 0")]
)
def test_a_urdf_velocity_limit_that_is_not_a_speed_is_refused(tmp_path, value, why):
    """<limit velocity="fast"> or a negative one on a chain joint: refused in one line that
    names the joint, not skipped (the joint would silently run without a limit)."""
    (tmp_path / "arm.urdf").write_text(URDF.replace('velocity="1.5"', f'velocity="{value}"'))
    with pytest.raises(RobotModelError, match=f"joint 'j2'.*{why}"):
        Robot(tmp_path / "arm.urdf", "", frame=("l3", (0.3, 0.0, 0.0)))
