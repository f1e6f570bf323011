"""Compiled kernels against the numpy expressions they replace (the kernels beside their users: laws, resolvers, resolvers/qp, model, run, service)."""

from __future__ import annotations

import numpy as np
import pytest

from qpik.laws._kernels import angle_axis_task, euler_task, quaternion_task
from qpik.model.rotations import (
    angle_axis_error,
    euler_rate_matrix,
    l_matrix,
    quat2eul,
    quat2mat,
    quat_conj,
    quat_mul,
)
from qpik.resolvers.qp._kernels import acceleration_box, velocity_box


def _unit(rng, size):
    v = rng.normal(size=size)
    return v / np.linalg.norm(v)


@pytest.mark.parametrize("trial", range(40))
def test_quaternion_task_is_eq24_to_26(rng, trial):
    """e = [p_d - p; Delta eps] with Delta eta >= 0, v = K e + twist, and slot 6 holds
    -|Delta eta|, for random poses of both signs of Delta eta."""
    p_d, p, twist = rng.normal(size=3), rng.normal(size=3), rng.normal(size=6)
    q_d, q_e = _unit(rng, 4), _unit(rng, 4)
    k = rng.uniform(0.5, 20.0, 6)
    e, v = np.full(7, np.nan), np.full(6, np.nan)
    quaternion_task(p_d, p, q_d, q_e, k, twist, e, v)
    delta = quat_mul(q_d, quat_conj(q_e))
    sign = 1.0 if delta[0] >= 0.0 else -1.0
    expected = np.concatenate([p_d - p, sign * delta[1:]])
    np.testing.assert_allclose(e[:6], expected, atol=1e-15)
    assert e[6] == pytest.approx(-abs(delta[0]), abs=1e-15)
    np.testing.assert_allclose(v, k * expected + twist, atol=1e-14)


def test_velocity_box_is_the_numpy_clip(rng):
    """box = clip([q_lo; q_hi] - q, -v dt, v dt) / dt, with unlimited joints (infinite
    limits) and joints outside their range (the box stays inside the velocity limits and
    is not empty, and the kernel says a position bound gave way), into a strided view."""
    n, dt = 7, 1e-3
    q_lim = np.vstack([np.full(n, -2.0), np.full(n, 2.0)])
    q_lim[:, 3] = [-np.inf, np.inf]
    v_max = rng.uniform(1.0, 3.0, n)
    v_max[3] = v_max[5] = np.inf
    floor = np.vstack([-v_max, -v_max]) * dt
    ceil = np.vstack([v_max, v_max]) * dt
    q = rng.uniform(-1.9, 1.9, n)
    q[0] = 1.9999  # near the upper limit: the position bound binds
    box = np.zeros((2, 2 * n))[:, :n]  # a strided view, as DAQP's bound arrays are
    assert not velocity_box(q, q_lim, floor, ceil, 1.0 / dt, box)
    expected = np.clip(q_lim - q, floor, ceil) / dt
    np.testing.assert_allclose(box, expected, rtol=1e-15)
    assert box[1, 0] == pytest.approx(0.1)
    assert box[0, 3] == -np.inf and box[1, 3] == np.inf  # no limit at all
    assert box[1, 5] == pytest.approx((2.0 - q[5]) / dt)  # position limit only
    # Past a limit by less than one step at v_max: feasible, the position bound holds.
    q[1] = 2.0 + 0.5 * v_max[1] * dt
    assert not velocity_box(q, q_lim, floor, ceil, 1.0 / dt, box)
    assert box[1, 1] == pytest.approx(-0.5 * v_max[1]) and box[0, 1] == -v_max[1]
    # Past it by more: both ends at -v_max (back at the limit), the kernel reports it.
    for i, side in ((1, 1.0), (2, -1.0)):
        q[i] = side * (2.5 + v_max[i] * dt)
        assert velocity_box(q, q_lim, floor, ceil, 1.0 / dt, box)
        np.testing.assert_allclose(box[:, i], -side * v_max[i], rtol=1e-15)
        q[i] = 0.0
    assert np.all(box[0] <= box[1])
    assert np.all(np.abs(box[:, np.isfinite(v_max)]) <= v_max[np.isfinite(v_max)] + 1e-12)


def test_acceleration_box_is_braking_then_the_clipped_window(rng):
    """The kernel equals the numpy formulation: braking-distance caps toward each position
    limit, then [prev - a dt, prev + a dt] clipped into the box, for joints near, far from
    and without limits."""
    n, dt = 7, 1e-3
    q_lo, q_hi = np.full(n, -1.0), np.full(n, 1.0)
    q_lo[6], q_hi[6] = -np.inf, np.inf
    q = rng.uniform(-1.0, 1.0, n)
    q[0], q[1] = 0.9999, -0.99995  # within braking distance of a limit
    a_dt = rng.uniform(5.0, 50.0, n) * dt
    a_dt[:2] = 10.0 * dt  # 10 rad/s^2 for the two joints near their limits
    prev = rng.uniform(-2.0, 2.0, n)
    lb, ub = np.full(n, -2.0), np.full(n, 2.0)
    lb_k, ub_k = lb.copy(), ub.copy()
    acceleration_box(q, q_lo, q_hi, a_dt, dt, prev, lb_k, ub_k)
    to_hi = np.maximum(q_hi - q - a_dt * dt / 8.0, 0.0)
    to_lo = np.maximum(q - q_lo - a_dt * dt / 8.0, 0.0)
    hi = np.minimum(ub, a_dt * (np.sqrt(0.25 + 2.0 * to_hi / (a_dt * dt)) - 0.5))
    lo = np.maximum(lb, -a_dt * (np.sqrt(0.25 + 2.0 * to_lo / (a_dt * dt)) - 0.5))
    np.testing.assert_allclose(lb_k, np.clip(prev - a_dt, lo, hi), rtol=1e-14)
    np.testing.assert_allclose(ub_k, np.clip(prev + a_dt, lo, hi), rtol=1e-14)
    # Braking caps near the limits: 1e-4 rad to go at 10 rad/s^2 allows 0.04 rad/s, 5e-5
    # rad allows 0.027 rad/s (whole steps of 1 ms).
    assert ub_k[0] <= 0.0401 and lb_k[1] >= -0.0271


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@pytest.mark.parametrize("trial", range(30))
def test_euler_task_is_eq4_and_5(rng, trial):
    """e_o = phi_d - phi_e wrapped (Eq. 5), phi_e the ZYX triple nearer phi_d, and
    v_o = T(phi_e)(T(phi_d)^-1 omega_d + K_o e_o) (Eq. 4 with J_A = blkdiag(I, T^-1) J),
    from qpik.model.rotations' numpy functions, away from the representation singularity."""
    while True:  # a pose pair away from pitch +-pi/2
        q_d, q_e = _unit(rng, 4), _unit(rng, 4)
        phi_d, phi_e = quat2eul(q_d), quat2eul(q_e)
        if min(abs(np.cos(phi_d[1])), abs(np.cos(phi_e[1]))) > 0.05:
            break
    p_d, p, twist, k = rng.normal(size=3), rng.normal(size=3), rng.normal(size=6), np.full(6, 3.0)
    e, v = np.empty(6), np.empty(6)
    euler_task(p_d, p, q_d, quat2mat(q_e).ravel(), k, twist, 1e-4, e, v)
    other = np.array([phi_e[0] + np.pi, np.pi - phi_e[1], phi_e[2] + np.pi])
    errors = [_wrap(phi_d - phi_e), _wrap(phi_d - other)]
    best = int(np.argmin([x @ x for x in errors]))
    phi = [phi_e, other][best]
    np.testing.assert_allclose(e[3:], errors[best], atol=1e-12)
    rates = np.linalg.solve(euler_rate_matrix(phi_d), twist[3:])
    np.testing.assert_allclose(
        v[3:], euler_rate_matrix(phi) @ (rates + 3.0 * errors[best]), rtol=1e-6, atol=1e-9
    )
    np.testing.assert_allclose(v[:3], 3.0 * (p_d - p) + twist[:3], atol=1e-14)


@pytest.mark.parametrize("trial", range(30))
def test_angle_axis_task_is_eq17_18_23(rng, trial):
    """e_o = r sin(theta) (Eq. 17), v_o = L^-1 (L^T omega_d + K_o e_o) (Eq. 23) with L of
    Eq. 18, from qpik.model.rotations; False beyond 90 degrees of error (L singular)."""
    q_e = _unit(rng, 4)
    axis = _unit(rng, 3)
    angle = rng.uniform(0.0, 1.4)  # below 90 degrees
    q_d = quat_mul(np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis]), q_e)
    R_d, R = quat2mat(q_d), quat2mat(q_e)
    p_d, p, twist, k = rng.normal(size=3), rng.normal(size=3), rng.normal(size=6), np.full(6, 2.0)
    e, v = np.empty(6), np.empty(6)
    assert angle_axis_task(p_d, p, q_d, R.ravel(), k, twist, 1e-9, e, v)
    e_o = angle_axis_error(R_d, R)
    np.testing.assert_allclose(e[3:], e_o, atol=1e-14)
    np.testing.assert_allclose(e[3:], np.sin(angle) * axis, atol=1e-12)
    L = l_matrix(R_d, R)
    np.testing.assert_allclose(
        v[3:], np.linalg.solve(L, L.T @ twist[3:] + 2.0 * e_o), rtol=1e-9, atol=1e-12
    )
    half_turn = quat_mul(np.array([0.0, *axis]), q_e)  # 180 degrees: L is singular
    assert not angle_axis_task(p_d, p, half_turn, R.ravel(), k, twist, 1e-9, e, v)


def test_rotation_kernels_match_scipy(rng):
    """The laws' compiled rotation helpers against scipy's Rotation: the quaternion's
    matrix, the ZYX Euler angles (pitch in [-pi/2, pi/2]) and the angle wrap."""
    from scipy.spatial.transform import Rotation

    from qpik.laws._kernels import _quat_to_matrix, euler_zyx_of_matrix, wrap_angle

    for _ in range(50):
        r = Rotation.random(random_state=int(rng.integers(1 << 31)))
        q = r.as_quat(scalar_first=True)
        R = np.empty(9)  # row-major, flat
        _quat_to_matrix(q, R)
        np.testing.assert_allclose(R.reshape(3, 3), r.as_matrix(), atol=1e-15)
        z, y, x = euler_zyx_of_matrix(r.as_matrix().ravel())
        np.testing.assert_allclose([z, y, x], r.as_euler("ZYX"), atol=1e-12)
    for a in rng.uniform(-20.0, 20.0, 50):
        w = wrap_angle(a)
        assert -np.pi <= w <= np.pi and abs(np.exp(1j * w) - np.exp(1j * a)) < 1e-12


def test_broadphase_keeps_exactly_the_near_bounding_spheres(rng):
    """The collision broadphase keeps a pair iff its bounding spheres lie within reach
    (or a geom has no bounding sphere), in pair order."""
    from qpik.model.collision import broadphase

    xpos = rng.uniform(-1.0, 1.0, (12, 3))
    rbound = rng.uniform(0.0, 0.3, 12)
    rbound[3] = 0.0  # a plane: never culled
    ids = np.array([(a, b) for a in range(12) for b in range(a + 1, 12)], dtype=np.int64)
    out = np.zeros(len(ids), dtype=np.int64)
    k = broadphase(ids, xpos, rbound, 0.2, out)
    gap = np.linalg.norm(xpos[ids[:, 0]] - xpos[ids[:, 1]], axis=1)
    keep = (gap <= rbound[ids[:, 0]] + rbound[ids[:, 1]] + 0.2) | (rbound[ids].min(axis=1) <= 0)
    np.testing.assert_array_equal(out[:k], np.flatnonzero(keep))


def test_damper_row_is_the_normal_times_the_point_jacobians(rng):
    """One damper row: n . (J_p2 - J_p1) with hinge columns z x (p - o) (slides: z), its
    negation, and h = scale (d - d_min) floored at -recovery."""
    from qpik.model.collision import damper_row

    njnt, n = 5, 4
    xaxis, xanchor = rng.normal(size=(njnt, 3)), rng.normal(size=(njnt, 3))
    joints = np.array([0, 1, 3, 4], dtype=np.int64)
    slide = np.array([False, True, False, False])
    moves = rng.uniform(size=(2, 2, n)) < 0.6
    ft = rng.normal(size=6)
    bufs = [np.zeros((2, n)), np.zeros((2, n)), np.zeros(2), np.zeros(2)]
    index, fromto = np.zeros(2, dtype=np.int64), np.zeros((2, 6))
    for d, r in ((0.05, 0), (-0.01, 1)):
        damper_row(
            xaxis,
            xanchor,
            joints,
            slide,
            moves,
            1,
            ft,
            d,
            0.02,
            100.0,
            0.05,
            r,
            *bufs,
            index,
            fromto,
        )
        normal = (ft[3:] - ft[:3]) / np.linalg.norm(ft[3:] - ft[:3]) * (1 if d >= 0 else -1)
        want = np.zeros(n)
        for j, jid in enumerate(joints):
            for k, sign in ((0, -1.0), (1, 1.0)):
                if moves[1, k, j]:
                    p = ft[3 * k : 3 * k + 3]
                    col = xaxis[jid] if slide[j] else np.cross(xaxis[jid], p - xanchor[jid])
                    want[j] += sign * normal @ col
        jac, G, h, dist = bufs
        np.testing.assert_allclose(jac[r], want, atol=1e-12)
        np.testing.assert_array_equal(G[r], -jac[r])
        assert h[r] == pytest.approx(max(100.0 * (d - 0.02), -0.05))
        assert dist[r] == d and index[r] == 1
        np.testing.assert_array_equal(fromto[r], ft)


def test_interpolate_sample_is_lerp_and_nlerp(rng):
    """The adaptive clock's sample: positions and twists linear between neighbours, the
    quaternion normalised linear, the last sample at the end."""
    from qpik.run._kernels import interpolate_sample

    N = 5
    pos, tw = rng.normal(size=(N, 3)), rng.normal(size=(N, 6))
    quat = np.array([_unit(rng, 4) for _ in range(N)])
    p, q, t = np.zeros(3), np.zeros(4), np.zeros(6)
    for s in (0.0, 1.25, 2.5, 3.999, 4.0):
        interpolate_sample(pos, quat, tw, s, p, q, t)
        i = min(int(s), N - 1)
        f, j = s - i, min(i + 1, N - 1)
        np.testing.assert_allclose(p, (1 - f) * pos[i] + f * pos[j], atol=1e-12)
        np.testing.assert_allclose(t, (1 - f) * tw[i] + f * tw[j], atol=1e-12)
        mix = (1 - f) * quat[i] + f * quat[j]
        np.testing.assert_allclose(q, mix / np.linalg.norm(mix), atol=1e-12)


def test_collision_scale_takes_the_tightest_closing_pair():
    """The collision slow-down kernel: the tightest closing pair sets the scale."""
    from qpik.run._kernels import collision_scale

    jac = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    dist = np.array([0.06, 0.03, 0.5])
    s, code = collision_scale(jac, dist, 2, np.array([-0.01, -0.01]), 0.02, 0.1, 0.002)
    assert s == pytest.approx(0.125) and code == 8  # pair 1: (0.03 - 0.02) / 0.08
    s, code = collision_scale(jac, dist, 2, np.array([0.01, 0.01]), 0.02, 0.1, 0.002)
    assert s == 1.0 and code == 0


@pytest.mark.parametrize("shape", [(6, 6), (6, 7), (3, 7)])
def test_singular_direction_is_the_svd_cold_and_warm(rng, shape):
    """cond(J), sigma_min^2 and the smallest left singular vector (up to sign) equal
    numpy's SVD, from scratch and warm-started from a nearby J's vectors."""
    from qpik.run._kernels import singular_direction

    m = shape[0]
    u, V = np.zeros(m), np.eye(m)
    J = rng.normal(size=shape)
    for warm in (False, True, True):
        cond, lam_min = singular_direction(J, u, V, warm)
        U, s, _ = np.linalg.svd(J)
        assert cond == pytest.approx(s[0] / s[-1], rel=1e-9)
        assert lam_min == pytest.approx(s[-1] ** 2, rel=1e-9)
        assert abs(abs(u @ U[:, -1]) - 1.0) < 1e-9
        np.testing.assert_allclose(V.T @ V, np.eye(m), atol=1e-12)  # still orthonormal
        J = J + 1e-3 * rng.normal(size=shape)  # the next step's J, a little further on


#: Joint limits for the safety kernels' tests: q in [-1, 1] [rad], |q_dot| <= 0.5 [rad/s].
LIMITS = (-np.ones(6), np.ones(6), np.full(6, 0.5))


def _composed(qd, s0, st0, q, limits, margin, cs, cst, velocity):
    """The safety filter's command composed by hand from its kernels: the singularity's
    (s0, st0), then the joint-limit margin's, then the collision's (cs, cst) scale, the
    earlier winning a tie; applied; then the velocity limits. (command, scale, status)."""
    from qpik.run._kernels import joint_limit_scale, limit_velocity

    q_min, q_max, v_max = limits
    ref, s_ref, st_ref = qd.copy(), s0, st0
    if margin >= 0:
        s, code = joint_limit_scale(q, qd, q_min, q_max, margin, 0.01)
        if s < s_ref:
            s_ref, st_ref = s, code
    if cs < s_ref:
        s_ref, st_ref = cs, cst
    if s_ref < 1.0:
        ref *= s_ref
    if velocity:
        s = limit_velocity(ref, v_max, velocity == 2)
        if s < 1.0:
            s_ref = s_ref * s if velocity == 1 else s_ref
            st_ref = st_ref or (4 if velocity == 1 else 5)
    return ref, s_ref, st_ref


def test_safety_common_is_the_filters_general_path(rng):
    """The compiled common case (no singularity near) gives the general path's command,
    scale and status to the bit, with joint-limit margins and velocity scaling binding."""
    from qpik.run._kernels import safety_common

    n = 6
    q_min, q_max, v_max = LIMITS
    for trial in range(200):
        q = rng.uniform(-1.0, 1.0, size=n)
        qd = rng.normal(scale=0.6, size=n)
        margin = (-1.0, 0.1, 0.3)[trial % 3]
        velocity = trial % 3  # off, scale, clip
        out = np.zeros(n)
        done, scale, status, cond, _ = safety_common(
            np.eye(6, n),
            np.zeros(6),
            np.eye(6),
            False,
            True,
            17.0,
            q,
            qd,
            out,
            q_min,
            q_max,
            margin,
            0.01,
            v_max,
            velocity,
        )
        assert done and cond == pytest.approx(1.0)
        ref, s_ref, st_ref = _composed(qd, 1.0, 0, q, LIMITS, margin, 1.0, 0, velocity)
        np.testing.assert_array_equal(out, ref)
        assert (scale, status) == (s_ref, st_ref)
    # Past the lower threshold it stops before touching the command.
    out = np.full(n, 7.0)
    J = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 1e-3])
    done, *_ = safety_common(
        J,
        np.zeros(6),
        np.eye(6),
        False,
        True,
        17.0,
        q,
        qd,
        out,
        q_min,
        q_max,
        0.1,
        0.01,
        v_max,
        1,
    )
    assert not done and (out == 7.0).all()


def test_finish_command_takes_the_smallest_scale_in_order(rng):
    """The filter's combination: the singularity's scale, then the joint-limit margin's,
    then the collision's (the earlier wins a tie), applied to the command, then the
    velocity limits; the same as composing the kernels by hand."""
    from qpik.run._kernels import finish_command

    n = 6
    q_min, q_max, v_max = LIMITS
    for trial in range(200):
        q, qd = rng.uniform(-1.0, 1.0, size=n), rng.normal(scale=0.6, size=n)
        s0, st0 = (1.0, 0) if trial % 4 == 0 else (float(rng.uniform(0, 1)), 1 + trial % 3)
        cs, cst = (1.0, 0) if trial % 5 == 0 else (float(rng.uniform(0, 1)), 8)
        if trial % 7 == 0:
            s0, st0, cs, cst = 0.0, 3, 0.0, 9  # both halt: the singularity's status stands
        margin, velocity = (-1.0, 0.1, 0.3)[trial % 3], trial % 3
        out = np.zeros(n)
        scale, status = finish_command(
            qd, out, s0, st0, q, q_min, q_max, margin, 0.01, cs, cst, v_max, velocity
        )
        ref, s_ref, st_ref = _composed(qd, s0, st0, q, LIMITS, margin, cs, cst, velocity)
        np.testing.assert_array_equal(out, ref)
        assert (scale, status) == (s_ref, st_ref)
        if trial % 7 == 0:
            assert status == st0 and not out.any()


def _twist_target_numpy(p_t, q_t, twist, tool_twist, R, tool, p_r, q_r, dt, lead, lead_angle):
    """The service driver's twist target as numpy and scipy computed it before the kernel."""
    from qpik.model.rotations import quat_angle

    tw = twist.copy()
    if tool:
        tw[:3], tw[3:] = R @ tool_twist[:3], R @ tool_twist[3:]
    p = p_t + tw[:3] * dt
    d = p - p_r
    if np.linalg.norm(d) > lead:
        p = p_r + d * (lead / np.linalg.norm(d))
    angle = np.linalg.norm(tw[3:]) * dt
    q = q_t
    if angle > 0.0:
        axis = tw[3:] / np.linalg.norm(tw[3:])
        q = quat_mul(np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis]), q_t)
    if quat_angle(q, q_r) > lead_angle:
        q = q_t
    return p, q, tw


@pytest.mark.parametrize("trial", range(60))
def test_advance_twist_target_is_the_numpy_target(rng, trial):
    """The twist's next target (tool or base frame, the position lead clipped or not, the
    orientation lead held or not, no rotation at all) equals the numpy and scipy
    expressions it replaces, to 1e-12, and a tool twist is rotated into the world frame."""
    from qpik.model.rotations import quat2mat
    from qpik.service.loop._kernels import advance_twist_target

    tool, still = trial % 2 == 0, trial % 5 == 0
    q_t = _unit(rng, 4)
    q_r = _unit(rng, 4) if trial % 3 == 0 else q_t + rng.normal(scale=0.01, size=4)
    q_r /= np.linalg.norm(q_r)
    R = quat2mat(q_r)
    p_t, p_r = rng.normal(size=3), rng.normal(size=3) * 0.01
    p_r = p_t + (p_r if trial % 4 else p_r * 10)
    twist, tool_twist = rng.normal(size=6), rng.normal(size=6)
    if still:
        twist[3:] = tool_twist[3:] = 0.0
    dt, lead, lead_angle = 0.001 * (1 + 50 * (trial % 2)), 0.02, 0.1
    p, q, tw = _twist_target_numpy(
        p_t, q_t, twist, tool_twist, R, tool, p_r, q_r, dt, lead, lead_angle
    )
    out_p, out_q, out_tw = np.full(3, np.nan), np.full(4, np.nan), twist.copy()
    advance_twist_target(
        p_t, q_t, out_tw, tool_twist, R, tool, p_r, q_r, dt, lead, lead_angle, out_p, out_q
    )
    np.testing.assert_allclose(out_p, p, atol=1e-12)
    np.testing.assert_allclose(out_q, q, atol=1e-12)
    np.testing.assert_allclose(out_tw, tw, atol=1e-12)


@pytest.mark.parametrize("trial", range(60))
def test_guard_command_is_the_numpy_clip(rng, trial):
    """The last guard equals np.clip of the command to the velocity limits and the one-step
    position margin, joints inside and outside their range; a non-finite command (NaN,
    inf) is all zero and reported."""
    from qpik.service.loop._kernels import guard_command

    n = 6 + trial % 2
    q_min, q_max = -rng.uniform(0.5, 3, n), rng.uniform(0.5, 3, n)
    q = rng.uniform(-3.5, 3.5, n)
    v_max, dt = rng.uniform(0.5, 3, n), 0.001 * (1 + 100 * (trial % 3))
    qd = rng.normal(scale=4, size=n)
    if trial % 7 == 0:
        qd[trial % n] = (np.nan, np.inf, -np.inf)[trial % 3]
    out = np.full(n, np.nan)
    finite = guard_command(q, qd, q_min, q_max, v_max, dt, out)
    expected = np.clip(
        qd, np.clip((q_min - q) / dt, -v_max, v_max), np.clip((q_max - q) / dt, -v_max, v_max)
    )
    if np.isfinite(qd).all():
        assert finite and np.array_equal(out, expected)
    else:
        assert not finite and not out.any()
