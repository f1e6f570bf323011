"""Frames other than the tool: pose and Jacobian of any site or body, checked against
finite differences and against the robot's own tool."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from robotkit import random_q

from qpik import RobotModelError
from qpik.model.frames import Frame, GoalError
from qpik.model.rotations import quat_angle, quat_mul


def _pose(frame: Frame, robot, q):
    robot.update(q)
    return frame.position.copy(), frame.rotation.copy()


@pytest.mark.parametrize("kind,name", [("body", "right_l3"), ("body", "right_l5"), ("site", None)])
def test_frame_jacobian_matches_finite_differences(sawyer, rng, kind, name):
    """J_p and J_o of a body or site frame equal central differences of its pose (1e-6)."""
    name = name or sawyer.site_name
    frame = Frame(sawyer, **{kind: name})
    h = 1e-6
    for _ in range(5):
        q = random_q(sawyer, rng)
        sawyer.update(q)
        J = frame.jacobian().copy()
        p0, R0 = frame.position.copy(), frame.rotation.copy()
        for j in range(sawyer.n):
            dq = np.zeros(sawyer.n)
            dq[j] = h
            p1, R1 = _pose(frame, sawyer, q + dq)
            pm, Rm = _pose(frame, sawyer, q - dq)
            np.testing.assert_allclose(J[:3, j], (p1 - pm) / (2 * h), atol=1e-6)
            W = (R1 - Rm) / (2 * h) @ R0.T  # S(omega) for a unit joint speed
            np.testing.assert_allclose(J[3:, j], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-6)
        sawyer.update(q)
        np.testing.assert_allclose(frame.position, p0, atol=1e-12)


def test_the_tool_site_as_a_frame_is_the_robots_tool(ur10, rng):
    """A Frame on the tool site gives exactly the robot's position, quaternion and J."""
    frame = Frame(ur10, site=ur10.site_name)
    for _ in range(5):
        ur10.update(random_q(ur10, rng))
        np.testing.assert_array_equal(frame.position, ur10.position)
        np.testing.assert_array_equal(frame.quat(), ur10.quat())
        np.testing.assert_array_equal(frame.jacobian(), ur10.jacobian())


def test_a_body_frame_is_mujocos_body_pose(sawyer, rng):
    """A body frame's pose is the body's xpos and xquat."""
    frame = Frame(sawyer, body="right_l4")
    bid = mujoco.mj_name2id(sawyer.model, mujoco.mjtObj.mjOBJ_BODY, "right_l4")
    sawyer.update(random_q(sawyer, rng))
    np.testing.assert_array_equal(frame.position, sawyer.data.xpos[bid])
    q = frame.quat()
    ref = sawyer.data.xquat[bid]
    np.testing.assert_allclose(q * np.sign(q[0]), ref * np.sign(ref[0]), atol=1e-12)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"body": "no_such_link"}, "no body 'no_such_link'; its bodies are: world"),
        ({"site": "nope"}, "no site 'nope'"),
        ({}, "exactly one name"),
        ({"body": "world"}, "not moved by the robot's joints"),
    ],
)
def test_bad_frames_are_refused_with_the_names_at_hand(sawyer, kwargs, match):
    """An unknown name lists the model's names; the world body is not moved; neither or
    both names is refused."""
    with pytest.raises(RobotModelError, match=match):
        Frame(sawyer, **kwargs)


def _turn(axis, angle):
    """The unit quaternion of a turn by ``angle`` [rad] about ``axis``."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.r_[np.cos(angle / 2), np.sin(angle / 2) * axis]


def test_goal_error_in_world_axes_is_the_masked_distance_and_the_angle(sawyer, rng):
    """World axes: |kept * (p_g - p)| [m] and the angle between the orientations [rad];
    NaN without orientation rows."""
    tool = Frame(sawyer, site="right_hand")
    for _ in range(5):
        sawyer.update(random_q(sawyer, rng))
        goal_p = tool.position + rng.normal(scale=0.05, size=3)
        goal_q = quat_mul(tool.quat(), _turn(rng.normal(size=3), 0.3))
        e_pos, e_ori = GoalError(tool, np.ones(6))(goal_p, goal_q)
        assert abs(e_pos - np.linalg.norm(goal_p - tool.position)) < 1e-12
        assert abs(e_ori - quat_angle(goal_q, tool.quat())) < 1e-9
        e_pos, e_ori = GoalError(tool, np.array([1, 0, 1, 0, 0, 0]))(goal_p, goal_q)
        assert abs(e_pos - np.linalg.norm((goal_p - tool.position)[[0, 2]])) < 1e-12
        assert np.isnan(e_ori)


def test_goal_error_in_the_frames_axes_leaves_the_free_turn_out(sawyer, rng):
    """The frame's axes: a goal turned about the tool's own z axis, with that row free,
    is reached (0 rad, 1e-12), whatever the axis points to in the world; a turn about its
    x axis counts in full; a goal moved along the tool's own z counts for nothing when its
    z row is free."""
    tool = Frame(sawyer, site="right_hand")
    free_z = GoalError(tool, np.array([1, 1, 1, 1, 1, 0]), local=True)
    free_pz = GoalError(tool, np.array([1, 1, 0, 1, 1, 1]), local=True)
    for _ in range(5):
        sawyer.update(random_q(sawyer, rng))
        p, q = tool.position.copy(), tool.quat()
        e_pos, e_ori = free_z(p, quat_mul(q, _turn([0, 0, 1], 0.7)))  # about its own z
        assert e_pos < 1e-12 and e_ori < 1e-12
        e_pos, e_ori = free_z(p, quat_mul(q, _turn([1, 0, 0], 0.2)))  # about its own x
        assert abs(e_ori - 0.2) < 1e-12
        along_z = p + 0.05 * tool.rotation[:, 2]
        assert free_pz(along_z, q)[0] < 1e-12
        assert abs(free_z(along_z, q)[0] - 0.05) < 1e-12
