"""Synthetic serial chains for the scaling benchmark."""

from __future__ import annotations

import numpy as np
import pytest

from qpik import Robot
from qpik.model.synthetic import write_serial_chain


@pytest.mark.parametrize("n", [1, 12, 48])
def test_chain_is_straight_at_zero_and_has_n_limited_joints(tmp_path, n):
    """q = 0 points the tip straight up at the chain's reach; n hinges with limits."""
    robot = Robot(write_serial_chain(n, tmp_path), "tip")
    assert robot.n == n and robot.serial_hinges
    p, _ = robot.fk(np.zeros(n))
    np.testing.assert_allclose(p, [0, 0, 1.2], atol=1e-9)
    assert np.all(robot.q_max == 2.9) and np.all(robot.v_max == 2.0)


def test_zero_joints_is_refused(tmp_path):
    """A chain needs a joint."""
    with pytest.raises(ValueError, match="at least one"):
        write_serial_chain(0, tmp_path)
