"""Reference trajectories: the seed's path sample by sample, profiles, waypoint paths."""

from __future__ import annotations

import numpy as np
import pytest

from qpik.model.rotations import eul2quat, quat_angle, quat_log, quat_mul
from qpik.reference import (
    PROFILES,
    SEED_CORNER_EULER_ZYX,
    SEED_CORNERS,
    Reference,
    seed_reference,
    waypoint_reference,
)


def test_seed_sample_count_and_time_step():
    """164 samples; the loop step is the seed's deltat = tfinal / ntimestamps."""
    ref = seed_reference()
    assert len(ref) == 164
    assert ref.dt == pytest.approx(8.0 / 164)


@pytest.mark.parametrize("zoffset", [1.0, 0.0])
def test_seed_corners_at_the_right_samples(zoffset):
    """Corner n at samples 41 (n-1) and 41 (n-1) - 1; c1 again at the last sample; the
    orientations there are the seed's eul2quat values."""
    ref = seed_reference(zoffset=zoffset)
    corners = SEED_CORNERS + [0, 0, zoffset]
    quats = eul2quat(SEED_CORNER_EULER_ZYX)
    for n in range(4):
        for k in [41 * n] if n == 0 else [41 * n - 1, 41 * n]:
            np.testing.assert_allclose(ref.position[k], corners[n], atol=1e-15)
            assert quat_angle(ref.quat[k], quats[n]) < 1e-7
            np.testing.assert_allclose(ref.linear_velocity[k], 0, atol=1e-15)
            np.testing.assert_allclose(ref.angular_velocity[k], 0, atol=1e-15)
    np.testing.assert_allclose(ref.position[-1], corners[0], atol=1e-15)


def test_seed_position_profile_is_quadratic_and_velocity_triangular():
    """Within segment 1: p = c1 + (c2 - c1) qua(ind), v = (c2 - c1) tri(ind), the seed's
    formulas, peak velocity (c2 - c1) * 1 [1/s] at mid-segment."""
    ref = seed_reference()
    ind = np.linspace(0, 1, 41)
    qua = np.where(ind <= 0.5, 2 * ind**2, 1 - 2 * (1 - ind) ** 2)
    tri = np.where(ind <= 0.5, 4 * ind / 2.0, (4 - 4 * ind) / 2.0)
    delta = SEED_CORNERS[1] - SEED_CORNERS[0]
    np.testing.assert_allclose(
        ref.position[:41], SEED_CORNERS[0] + [0, 0, 1] + np.outer(qua, delta), atol=1e-15
    )
    np.testing.assert_allclose(ref.linear_velocity[:41], np.outer(tri, delta), atol=1e-15)


def test_seed_velocities_integrate_to_the_poses():
    """Trapezoidal integration of the velocities over each segment's own sample spacing
    (tfinal / 4 / 40) gives the positions exactly and the rotations to O(h^2)."""
    ref = seed_reference()
    h = 2.0 / 40
    for n in range(4):
        seg = slice(41 * n, 41 * n + 41)
        v = ref.linear_velocity[seg]
        p = ref.position[41 * n] + np.vstack(
            [np.zeros(3), np.cumsum(0.5 * h * (v[1:] + v[:-1]), axis=0)]
        )
        np.testing.assert_allclose(p, ref.position[seg], atol=1e-13)
        q, w = ref.quat[seg], ref.angular_velocity[seg]
        for k in range(40):
            rot = quat_log(quat_mul(q[k + 1], q[k] * [1, -1, -1, -1]))
            np.testing.assert_allclose(rot, 0.5 * h * (w[k] + w[k + 1]), atol=1e-12)


def test_seed_substeps_contain_the_seed_samples():
    """A finer control rate evaluates the same path: every 10th sample is a seed sample."""
    coarse = seed_reference()
    fine = seed_reference(substeps=10)
    assert len(fine) == 163 * 10 + 1
    assert fine.dt == pytest.approx(coarse.dt / 10)
    np.testing.assert_allclose(fine.position[::10], coarse.position, atol=1e-14)
    np.testing.assert_allclose(fine.angular_velocity[::10], coarse.angular_velocity, atol=1e-14)


@pytest.mark.parametrize("name", sorted(PROFILES))
def test_profiles_start_and_end_at_rest(name):
    """s(0) = 0, s(1) = 1, ds/du(0) = ds/du(1) = 0, and ds/du integrates to s."""
    u = np.linspace(0, 1, 20001)
    s, ds = PROFILES[name](u)
    assert s[0] == 0 and s[-1] == pytest.approx(1)
    assert ds[0] == 0 and ds[-1] == pytest.approx(0, abs=1e-12)
    integral = np.concatenate([[0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(u))])
    np.testing.assert_allclose(integral, s, atol=1e-6)


@pytest.mark.parametrize("profile", ["triangular", "trapezoidal", "quintic"])
def test_waypoint_velocities_match_finite_differences(profile):
    """Waypoint references: velocities are the time derivatives of the poses."""
    ref = waypoint_reference(
        positions=[[0.5, 0, 0.3], [0.6, 0.1, 0.3], [0.5, 0.2, 0.4]],
        quats=[eul2quat([0, np.pi, 0]), eul2quat([0.5, 2.5, 0.2]), eul2quat([1.0, 3.0, -0.3])],
        durations=np.array([1.0, 2.0]),
        dt=1e-3,
        profile=profile,
    )
    assert len(ref) == 3001
    v_fd = (ref.position[2:] - ref.position[:-2]) / (2 * ref.dt)
    np.testing.assert_allclose(ref.linear_velocity[1:-1], v_fd, atol=2e-3)
    w_fd = np.array(
        [
            quat_log(quat_mul(ref.quat[k + 1], ref.quat[k - 1] * [1, -1, -1, -1]))
            for k in range(1, 3000)
        ]
    )
    np.testing.assert_allclose(ref.angular_velocity[1:-1], w_fd / (2 * ref.dt), atol=5e-3)


def test_closed_waypoint_path_returns_to_the_start():
    """closed: the path ends where it started, at rest."""
    ref = waypoint_reference(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0]], [[1, 0, 0, 0]] * 3, np.ones(3), 0.01, closed=True
    )
    np.testing.assert_allclose(ref.position[-1], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(ref.linear_velocity[-1], 0, atol=1e-12)


def test_constant_reference():
    """Reference.constant holds a pose with zero velocity."""
    ref = Reference.constant([0.1, 0.2, 0.3], [1, 0, 0, 0], 5, 0.01)
    assert len(ref) == 5 and np.all(ref.twist == 0)
    np.testing.assert_array_equal(ref.sample(4).position, [0.1, 0.2, 0.3])
