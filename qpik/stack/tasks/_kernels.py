"""The frame, posture and objective tasks' rows of one step, compiled: every such task of a stack in
one call (see :class:`~qpik.stack.tasks.compiled.CompiledRows`, which packs the tables).

A frame's geometric Jacobian is built from MuJoCo's joint axes and anchors of the last
``mj_kinematics`` (``xaxis``, ``xanchor``): for a chain joint ``j`` that moves the frame,
column ``j`` is ``[a_j x (p - o_j); a_j]`` for a hinge and ``[a_j; 0]`` for a slide, and
zero otherwise (``p`` the frame's origin). That is the Jacobian ``mj_jacSite`` and
``mj_jacBody`` compute from the dofs' motion vectors, to rounding. The errors and task
velocities are the laws' own kernels (:func:`~qpik.laws._kernels.quaternion_task`, Eq.
24-26, with ``K = 0`` for the open loop, Eq. 2; :func:`~qpik.laws._kernels.angle_axis_task`,
Eq. 16-23; :func:`~qpik.laws._kernels.euler_task`, Eq. 3-5, whose task velocity is mapped
to the angular velocity, so that its Jacobian is the geometric one too).
"""

from __future__ import annotations

import numpy as np

from qpik._jit import floats_at, kernel
from qpik.laws._kernels import angle_axis_task, euler_task, quaternion_task_of
from qpik.model._kernels import manipulability_gradient

__all__ = [
    "FRAME_BODY",
    "FRAME_SITE",
    "GOAL_LIVE",
    "GOAL_OWN",
    "GOAL_PATH",
    "GOAL_TRACK",
    "LAW_ANGLE_AXIS",
    "LAW_EULER",
    "LAW_QUATERNION",
    "OBJECTIVE",
    "OBJ_CENTERING",
    "OBJ_MANIPULABILITY",
    "POSTURE",
    "stack_rows",
]

#: Row kinds of the integer table: a site's or a body's pose, a posture, or a nullspace
#: objective's gradient (Eq. 10; joint centering) on the tool's chain.
FRAME_SITE, FRAME_BODY, POSTURE, OBJECTIVE = 0, 1, 2, 3
#: The objectives an objective row runs (in the law's column).
OBJ_MANIPULABILITY, OBJ_CENTERING = 0, 1
#: The laws a frame row runs (the open loop is the quaternion law with K = 0).
LAW_QUATERNION, LAW_ANGLE_AXIS, LAW_EULER = 0, 1, 2
#: Where a row's goal is: the run's path sample, its own float row, a row of the packed
#: tracks, or the task's own arrays, read in place at their addresses (a frame target's
#: position, quaternion and twist; a posture's joint targets).
GOAL_PATH, GOAL_OWN, GOAL_TRACK, GOAL_LIVE = 0, 1, 2, 3
#: Columns of the integer table: kind, MuJoCo id, law, first row in A, rows kept, whether
#: they are kept in the frame's own axes, the goal's source, its track row and its three
#: addresses, then the kept rows (6 slots), then per chain joint whether it moves the
#: frame (frames) or the kept joints (postures).
I_KIND, I_ID, I_LAW, I_ROW0, I_M, I_LOCAL, I_GOAL, I_TRACK, I_ADDR, I_ROWS, I_CHAIN = (
    0,
    1,
    2,
    3,
    4,
    5,
    6,
    7,
    8,
    11,
    17,
)
#: Columns of a frame's float table: K's diagonal, each kept row's scale, the law's own
#: parameter (the smallest |det L| of the angle-axis law; the Euler law's damping of
#: 1 / cos(pitch)), then its own goal: position, quaternion, twist (as a track row).
F_K, F_SCALE, F_MIN_DET, F_GOAL = 0, 6, 12, 13
G_P, G_Q, G_TWIST = 0, 3, 7
FRAME_FLOATS = 26
#: Columns of the value table: the task velocity (6), its kept rows (6), the error (7).
V_V, V_KEPT, V_E = 0, 6, 12
FRAME_VALUES = 19


@kernel
def stack_rows(
    q: np.ndarray,
    site_xpos: np.ndarray,
    site_xmat: np.ndarray,
    xpos: np.ndarray,
    xmat: np.ndarray,
    xanchor: np.ndarray,
    xaxis: np.ndarray,
    joints: np.ndarray,
    path_p: np.ndarray,
    path_q: np.ndarray,
    path_twist: np.ndarray,
    tracks: np.ndarray,
    itab: np.ndarray,
    ftab: np.ndarray,
    jac: np.ndarray,
    values: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
) -> int:
    """Each table row's task rows at the robot's last update, into ``A`` and ``b``.

    A frame row (Eq. 2, 16-26): its pose ``p, R`` (``site_xpos``/``site_xmat`` or
    ``xpos``/``xmat`` at the row's id), its geometric Jacobian ``J`` (module docstring),
    the law's error ``e`` and ``v = x_d' + K e``; the kept rows ``S (J, v)``, with ``S``
    the row selection in world axes, or of ``blkdiag(R^T, R^T) (J, v)`` in the frame's own;
    ``A = s S J``, ``b = s S v`` with the rows' scales ``s``. A posture row: ``J = I`` on
    the kept joints, ``e = q_t - q``, ``v = K e``, scaled.

    Args:
        q: The joints (n,) [rad]. site_xpos, site_xmat, xpos, xmat, xanchor, xaxis:
            MuJoCo's arrays of the last update. joints: (2, n) each chain joint's MuJoCo
            id and whether it is a slide.
        path_p, path_q, path_twist: The run's path sample of the step: position [m],
            quaternion ``[w, x, y, z]``, twist ``[p_dot; omega]``. tracks: (N, 13) the
            tasks' own paths, each row those three packed.
        itab, ftab: One row per task (the column constants above; a posture's floats are
            its gain [1/s], its n targets [rad] (unless read in place) and its kept rows'
            scales).
        jac: Output (2, T, 6, n): each frame's Jacobian ``J`` and its kept rows ``S J``.
        values: Output (T, >= 19): ``v``, ``S v`` and ``e`` of a frame (see ``V_*``);
            a posture's error ``q_t - q`` on its kept joints [rad].
        A, b: The stack's rows and targets, written at each task's first row.

    Returns:
        -1, or the index of the first angle-axis row whose ``L`` is singular (its rows
        are not written: the caller raises).
    """
    n = q.shape[0]
    quat = np.empty(4)
    for t in range(itab.shape[0]):
        kind = itab[t, I_KIND]
        row0 = itab[t, I_ROW0]
        m = itab[t, I_M]
        f = ftab[t]
        if kind == POSTURE:
            gain = f[0]
            live = itab[t, I_GOAL] == GOAL_LIVE
            target = floats_at(itab[t, I_ADDR], n) if live else f[1 : 1 + n]
            for r in range(m):
                j = itab[t, I_CHAIN + r]
                e = target[j] - q[j]
                values[t, r] = e
                s = f[1 + n + r]
                for c in range(n):
                    A[row0 + r, c] = 0.0
                A[row0 + r, j] = s
                b[row0 + r] = s * (gain * e)
            continue
        oid = itab[t, I_ID]
        if kind == FRAME_BODY:
            p, R = xpos[oid], xmat[oid]
        else:
            p, R = site_xpos[oid], site_xmat[oid]
        J = jac[0, t]
        frame_jacobian(p, itab[t, I_CHAIN : I_CHAIN + n], joints, xanchor, xaxis, J)
        if kind == OBJECTIVE:  # v = sign eta grad f (Eq. 10; joint centering), J = I
            v = values[t, :n]
            if itab[t, I_LAW] == OBJ_MANIPULABILITY:
                manipulability_gradient(J, v)
            else:  # grad D = w (q - qbar)
                for c in range(n):
                    v[c] = f[1 + n + c] * (q[c] - f[1 + c])
            gain = f[0]
            for r in range(n):
                v[r] = gain * v[r]
                s = f[1 + 2 * n + r]
                for c in range(n):
                    A[row0 + r, c] = 0.0
                A[row0 + r, r] = s
                b[row0 + r] = s * v[r]
            continue
        val = values[t]
        v, e = val[V_V : V_V + 6], val[V_E : V_E + 7]
        k = f[F_K : F_K + 6]
        source = itab[t, I_GOAL]
        if source == GOAL_PATH:
            p_d, q_d, twist = path_p, path_q, path_twist
        elif source == GOAL_LIVE:
            p_d = floats_at(itab[t, I_ADDR], 3)
            q_d = floats_at(itab[t, I_ADDR + 1], 4)
            twist = floats_at(itab[t, I_ADDR + 2], 6)
        else:
            g = f[F_GOAL : F_GOAL + 13] if source == GOAL_OWN else tracks[itab[t, I_TRACK]]
            p_d, q_d, twist = g[G_P : G_P + 3], g[G_Q : G_Q + 4], g[G_TWIST : G_TWIST + 6]
        law = itab[t, I_LAW]
        if law == LAW_ANGLE_AXIS:
            if not angle_axis_task(p_d, p, q_d, R, k, twist, f[F_MIN_DET], e, v):
                return t
        elif law == LAW_EULER:
            euler_task(p_d, p, q_d, R, k, twist, f[F_MIN_DET], e, v)
        else:
            quaternion_task_of(p_d, p, q_d, R, quat, k, twist, e, v)
        S = jac[1, t]
        local = itab[t, I_LOCAL] == 1
        for r in range(m):
            i = itab[t, I_ROWS + r]
            if local:  # row i of blkdiag(R^T, R^T) (J, v): R's column i mod 3
                base = 3 * (i // 3)
                ii = i % 3
                r0, r1, r2 = R[ii], R[3 + ii], R[6 + ii]
                for c in range(n):
                    S[r, c] = r0 * J[base, c] + r1 * J[base + 1, c] + r2 * J[base + 2, c]
                val[V_KEPT + r] = r0 * v[base] + r1 * v[base + 1] + r2 * v[base + 2]
            else:
                for c in range(n):
                    S[r, c] = J[i, c]
                val[V_KEPT + r] = v[i]
            s = f[F_SCALE + r]
            for c in range(n):
                A[row0 + r, c] = s * S[r, c]
            b[row0 + r] = s * val[V_KEPT + r]
    return -1


@kernel
def frame_jacobian(
    p: np.ndarray,
    chain: np.ndarray,
    joints: np.ndarray,
    xanchor: np.ndarray,
    xaxis: np.ndarray,
    J: np.ndarray,
) -> None:
    """The geometric Jacobian (6 x n) of the frame at ``p`` (the module docstring) into
    ``J``: column ``c`` from joint ``joints[0, c]``'s axis and anchor where ``chain[c]``
    (the joint moves the frame), else zero."""
    for c in range(J.shape[1]):
        if chain[c] == 0:
            for i in range(6):
                J[i, c] = 0.0
            continue
        a = xaxis[joints[0, c]]
        if joints[1, c]:  # a slide
            J[0, c], J[1, c], J[2, c] = a[0], a[1], a[2]
            J[3, c] = J[4, c] = J[5, c] = 0.0
            continue
        o = xanchor[joints[0, c]]
        d0, d1, d2 = p[0] - o[0], p[1] - o[1], p[2] - o[2]
        J[0, c] = a[1] * d2 - a[2] * d1
        J[1, c] = a[2] * d0 - a[0] * d2
        J[2, c] = a[0] * d1 - a[1] * d0
        J[3, c], J[4, c], J[5, c] = a[0], a[1], a[2]
