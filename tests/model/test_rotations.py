"""Rotations: eul2quat convention, Euler round trip, quaternion and angle-axis errors,
the L matrix (Eq. 17-19, 22, 24-25)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from qpik.model.rotations import (
    angle_axis_error,
    eul2quat,
    euler_rate_matrix,
    l_matrix,
    quat2eul,
    quat2mat,
    quat_angle,
    quat_conj,
    quat_error,
    quat_error_matrix,
    quat_log,
    quat_mul,
    skew,
    slerp,
)

angles = st.floats(-np.pi, np.pi, allow_nan=False)
unit_quats = (
    st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4)
    .filter(lambda v: np.linalg.norm(v) > 0.1)
    .map(lambda v: np.asarray(v) / np.linalg.norm(v))
)


def _rz(a):
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def _ry(a):
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _rx(a):
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def _small_rotation(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


@given(angles, angles, angles)
def test_eul2quat_is_matlab_zyx(z, y, x):
    """eul2quat([z y x]) is R = Rz(z) Ry(y) Rx(x), MATLAB's default 'ZYX'."""
    np.testing.assert_allclose(quat2mat(eul2quat([z, y, x])), _rz(z) @ _ry(y) @ _rx(x), atol=1e-12)


def test_seed_corner_quaternions():
    """The seed's corners: eul2quat([0 pi 0]) = [0 0 1 0], eul2quat([pi/2 pi/2 0]) = [1/2 -1/2 1/2 1/2]."""
    np.testing.assert_allclose(eul2quat([0, np.pi, 0]), [0, 0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(
        eul2quat([np.pi / 2, np.pi / 2, 0]), [0.5, -0.5, 0.5, 0.5], atol=1e-15
    )


@given(unit_quats)
def test_quat2eul_round_trip(q):
    """quat2eul then eul2quat gives back the same rotation (also at gimbal lock)."""
    assert quat_angle(eul2quat(quat2eul(q)), q) < 1e-6


def test_quat2eul_at_gimbal_lock():
    """At pitch pi/2 the decomposition sets x = 0 and keeps z - x."""
    e = quat2eul(eul2quat([0.3, np.pi / 2, -0.4]))
    np.testing.assert_allclose(e, [0.7, np.pi / 2, 0.0], atol=1e-7)


@given(angles, angles, angles)
def test_euler_rate_matrix_maps_euler_rates_to_omega(z, y, x):
    """omega = T(phi) phi_dot, checked by finite differences of R(phi)."""
    phi = np.array([z, y, x])
    rate = np.array([0.3, -0.2, 0.5])
    h = 1e-6
    dq = quat_mul(eul2quat(phi + h * rate), eul2quat(phi - h * rate) * [1, -1, -1, -1])
    omega_fd = quat_log(dq) / (2 * h)
    np.testing.assert_allclose(euler_rate_matrix(phi) @ rate, omega_fd, atol=1e-6)


def test_skew_is_cross_product():
    """S(w) v = w x v (Eq. 19)."""
    w, v = np.array([0.1, -2.0, 0.3]), np.array([1.0, 0.5, -0.7])
    np.testing.assert_allclose(skew(w) @ v, np.cross(w, v))


@given(unit_quats)
def test_errors_vanish_at_the_reference(q):
    """Both orientation errors are zero when actual equals reference (any sign of q)."""
    R = quat2mat(q)
    assert np.abs(quat_error(q, q)).max() < 1e-12
    assert np.abs(quat_error(q, -q)).max() < 1e-12
    assert np.abs(angle_axis_error(R, R)).max() < 1e-12


@given(
    unit_quats,
    st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda a: np.linalg.norm(a) > 0.1),
    st.floats(1e-4, 1e-2),
)
@settings(max_examples=50)
def test_quaternion_and_angle_axis_errors_agree_for_small_errors(q_e, axis, angle):
    """For R_d = R(theta, r) R_e: Eq. 25 gives sin(theta/2) r, Eq. 17 gives sin(theta) r,
    so e_aa = 2 e_quat up to O(theta^3)."""
    q_d = quat_mul(_small_rotation(axis, angle), q_e)
    e_q = quat_error(q_d, q_e)
    e_aa = angle_axis_error(quat2mat(q_d), quat2mat(q_e))
    r = np.asarray(axis) / np.linalg.norm(axis)
    np.testing.assert_allclose(e_q, np.sin(angle / 2) * r, atol=1e-12)
    np.testing.assert_allclose(e_aa, np.sin(angle) * r, atol=1e-12)
    np.testing.assert_allclose(e_aa, 2 * e_q, atol=angle**3)


def test_quaternion_error_is_eq25_formula():
    """e_o = eta_e eps_d - eta_d eps_e - S(eps_d) eps_e (Eq. 25)."""
    q_d = eul2quat([0.4, -0.3, 1.0])
    q_e = eul2quat([0.1, 0.2, 0.9])
    eta_d, eps_d, eta_e, eps_e = q_d[0], q_d[1:], q_e[0], q_e[1:]
    expected = eta_e * eps_d - eta_d * eps_e - skew(eps_d) @ eps_e
    np.testing.assert_allclose(quat_error(q_d, q_e), expected, atol=1e-15)


@given(unit_quats, unit_quats)
@settings(max_examples=50)
def test_quat_error_matrix_is_the_error_product(q_d, q_e):
    """E(q_d) @ q_e = [Delta eps; -Delta eta] for Delta Q = Q_d * Q_e^-1, also in stacks."""
    delta = quat_mul(q_d, quat_conj(q_e))
    expected = np.concatenate([delta[1:], [-delta[0]]])
    np.testing.assert_allclose(quat_error_matrix(q_d) @ q_e, expected, atol=1e-15)
    stack = quat_error_matrix(np.stack([q_d, q_e]))
    np.testing.assert_allclose(stack[0] @ q_e, expected, atol=1e-15)
    np.testing.assert_allclose(stack[1] @ q_e, [0, 0, 0, -1], atol=1e-15)


@given(unit_quats, unit_quats)
@settings(max_examples=50)
def test_l_matrix_gives_error_dynamics_eq22(q_d, q_e):
    """L of Eq. 18 satisfies e_o' = L^T omega_d - L omega_e (Eq. 22), by finite differences."""
    R_d, R_e = quat2mat(q_d), quat2mat(q_e)
    w_d, w_e = np.array([0.3, -0.1, 0.2]), np.array([-0.2, 0.4, 0.1])
    h = 1e-6

    def rotate(R, w, t):
        angle = np.linalg.norm(w) * t
        return quat2mat(_small_rotation(w, angle)) @ R

    e1 = angle_axis_error(rotate(R_d, w_d, h), rotate(R_e, w_e, h))
    e0 = angle_axis_error(rotate(R_d, w_d, -h), rotate(R_e, w_e, -h))
    L = l_matrix(R_d, R_e)
    np.testing.assert_allclose((e1 - e0) / (2 * h), L.T @ w_d - L @ w_e, atol=1e-6)


def test_slerp_ends_and_constant_axis():
    """slerp hits both ends and turns about one fixed axis."""
    q0, q1 = eul2quat([0, np.pi, 0]), eul2quat([np.pi / 2, np.pi / 2, 0])
    s = np.linspace(0, 1, 11)
    qs = slerp(q0, q1, s)
    assert quat_angle(qs[0], q0) < 1e-12 and quat_angle(qs[-1], q1) < 1e-7
    steps = np.array([quat_log(quat_mul(qs[k + 1], qs[k] * [1, -1, -1, -1])) for k in range(10)])
    np.testing.assert_allclose(steps, np.tile(steps[0], (10, 1)), atol=1e-12)
