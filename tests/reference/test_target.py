"""The per-step target API: Sample.from_pose and the in-place Target."""

from __future__ import annotations

import numpy as np
import pytest
from robotkit import make_robot

from qpik import LAWS, Gains, Sample, Target, one_task
from qpik.model.rotations import eul2quat, quat2mat


def test_from_pose_takes_a_quaternion_a_matrix_or_euler_angles():
    """The three ways to give the orientation name the same normalised quaternion; the
    twist defaults to zero and is split into its linear and angular parts."""
    q = eul2quat(np.array([0.3, -0.2, 0.1]))
    a = Sample.from_pose([0.1, 0.2, 0.3], 2.0 * q, twist=[1, 2, 3, 4, 5, 6])
    b = Sample.from_pose([0.1, 0.2, 0.3], rotation=quat2mat(q))
    c = Sample.from_pose([0.1, 0.2, 0.3], euler_zyx=[0.3, -0.2, 0.1])
    for s in (a, b, c):
        assert abs(abs(s.quat @ q) - 1.0) < 1e-12
    np.testing.assert_array_equal(a.linear_velocity, [1, 2, 3])
    np.testing.assert_array_equal(a.angular_velocity, [4, 5, 6])
    np.testing.assert_array_equal(b.twist, np.zeros(6))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"position": [np.nan, 0, 0], "quat": [1, 0, 0, 0]},
        {"position": [0, 0, 0], "quat": [0, 0, 0, 0]},
        {"position": [0, 0], "quat": [1, 0, 0, 0]},
        {"position": [0, 0, 0]},
        {"position": [0, 0, 0], "quat": [1, 0, 0, 0], "euler_zyx": [0, 0, 0]},
    ],
)
def test_from_pose_refuses_bad_targets(kwargs):
    """NaN, a zero quaternion, wrong shapes, no or two orientations: a ValueError."""
    with pytest.raises(ValueError, match="Sample.from_pose"):
        Sample.from_pose(**kwargs)


def test_target_moves_in_place_and_refuses_bad_values():
    """set() overwrites the same buffers (normalising the quaternion); a bad value leaves
    the target as it was."""
    t = Target([0.5, 0.0, 1.0], [2.0, 0.0, 0.0, 0.0])
    buffers = (t.position, t.quat, t.twist)
    t.set(np.array([0.6, 0.1, 1.1]), np.array([0.0, 0.0, 0.0, 3.0]), np.arange(6.0))
    assert (t.position, t.quat, t.twist) == buffers
    np.testing.assert_array_equal(t.quat, [0, 0, 0, 1])
    np.testing.assert_array_equal(t.angular_velocity, [3, 4, 5])
    for bad in ({"quat": [0, 0, 0, 0]}, {"twist": [0, 0, 0, 0, 0, np.inf]}):
        with pytest.raises(ValueError, match="Target"):
            t.set([0.0, 0.0, 0.0], bad.get("quat", [1, 0, 0, 0]), bad.get("twist"))
    np.testing.assert_array_equal(t.position, [0.6, 0.1, 1.1])


def test_a_target_steps_the_controller_as_a_sample_does():
    """Controller.step with a Target gives the command a Sample of the same pose gives."""
    robot = make_robot("ur10")
    law = LAWS["quaternion"](robot, Gains.of(10.0, 10.0))
    ctrl = one_task(robot, law, 0.01, "qp")
    q = np.array([0.1, -1.4, 1.4, -1.5, -1.5, 0.2])
    p, quat = robot.fk(q + 0.05)
    via_sample = ctrl.step(q, Sample.from_pose(p, quat, [0.01, 0, 0, 0, 0, 0.1])).copy()
    via_target = ctrl.step(q, Target(p, quat, [0.01, 0, 0, 0, 0, 0.1]))
    np.testing.assert_array_equal(via_sample, via_target)
