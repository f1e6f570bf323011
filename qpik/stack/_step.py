"""A stack's whole step in one compiled call: its tasks' rows, the joint box and every
level (or the closed form), its buffers read through one address table
(:mod:`qpik._views`, :class:`~qpik.stack.one_call.OneCall`).

The arithmetic is the separate calls' own, kernel for kernel and in their order: the
robot's ``mj_kinematics`` (called by address, :mod:`qpik.model._mujoco_call`),
:func:`~qpik.stack.tasks._kernels.stack_rows`,
:func:`~qpik.resolvers.qp._kernels.velocity_box` (and
:func:`~qpik.resolvers.qp._kernels.acceleration_box` after a previous command), then
:func:`~qpik.stack._levels.solve_levels`, or, for the closed form alone,
:func:`~qpik.stack._kernels.stack_setup` without the QP's matrices of the last level.
"""

from __future__ import annotations

import numpy as np

from qpik._jit import YES, kernel
from qpik._views import b1, f1, f2, f4, i1, i2
from qpik.model._mujoco_call import mj_call_at
from qpik.resolvers.qp._kernels import acceleration_box, velocity_box
from qpik.stack._kernels import stack_setup
from qpik.stack._levels import NON_FINITE, SOLVED_ALONE, solve_levels
from qpik.stack.tasks._kernels import stack_rows

__all__ = ["CLOSED_FORM_NOT_FINITE", "ROWS_FAILED", "stack_step"]

#: :func:`stack_step`'s return when a task's rows failed (the task's index in ``res[0]``).
ROWS_FAILED = -3
#: ... and when the closed form is not finite (no command written).
CLOSED_FORM_NOT_FINITE = -4

# The address table's rows, in this order (OneCall adds them so).
(
    SITE_XPOS,
    SITE_XMAT,
    XPOS,
    XMAT,
    XANCHOR,
    XAXIS,
    JOINTS,
    TRACKS,
    ITAB,
    FTAB,
    JAC,
    VALUES,
    A,
    B,
    Q_LOHI,
    FLOOR,
    CEIL,
    BOX,
    Q_LO,
    Q_HI,
    A_STEP,
    PREV,
    STARTS,
    LAM2,
    P0,
    E,
    CF,
    MATS,
    G,
    COUNTS,
    WORK,
    X,
    FREE,
    SPACES,
    ADDRESSES,
    STATUS,
    RES,
    INTS,
    FLOATS,
    QD,
    QPOS,
    MJ,
    STALE,
) = range(43)
#: ``INTS``' entries: whether the QP runs, the acceleration box applies (a previous
#: command and acceleration limits), the setup's ``free0`` and ``locked0``, the level
#: status of the closed form alone, and whether the command is kept as the previous one.
K_QP, K_ACCEL, K_FREE0, K_LOCKED0, K_CLOSED_FORM, K_KEEP = range(6)
#: ``FLOATS``' entries: 1/dt, dt, mu, rcond, the active tolerance, the second mu.
P_INV_DT, P_DT, P_MU, P_RCOND, P_TOL, P_MU_ACTIVE = range(6)


@kernel
def stack_step(
    q: np.ndarray,
    path_p: np.ndarray,
    path_q: np.ndarray,
    path_twist: np.ndarray,
    t: np.ndarray,
) -> int:
    """One control step of a stack at joints ``q`` for the path sample ``(path_p, path_q,
    path_twist)``, every buffer read from table ``t``. Where ``MJ[0]`` is an address (of
    ``mj_kinematics``: :meth:`~qpik.model.robot.Robot.kinematics_call`) the step first
    updates the robot at ``q`` itself (``QPOS = q``, the call, then the robot's ``STALE``
    cell set); else the robot was updated there before.

    Returns :data:`ROWS_FAILED` when a task's rows failed (its index in ``RES[0]``); with
    the QP, :func:`~qpik.stack._levels.solve_levels`' return (the box's ``recovering`` in
    ``RES[1]``), the command ``QD = x`` where the first level solved; for the closed form,
    :func:`~qpik.stack._kernels.stack_setup`' count of levels, or
    :data:`~qpik.stack._levels.SOLVED_ALONE` where every level was set up of the rank of
    its rows (nothing left to check: ``inverse``'s refusal of a rank loss reads the
    ranks) (:data:`~qpik.stack._levels.NON_FINITE` for a row that is not finite,
    :data:`CLOSED_FORM_NOT_FINITE`), ``x`` zeroed, every level's status
    ``INTS[K_CLOSED_FORM]`` and the command ``QD`` the closed form. A command written is
    also the previous one (``PREV``) where ``INTS[K_KEEP]``."""
    res, ks, ps = i1(t, RES), i1(t, INTS), f1(t, FLOATS)
    mj = i1(t, MJ)
    if mj[0] != 0:  # the robot's update at q: qpos[:n] = q, then mj_kinematics
        f1(t, QPOS)[:] = q
        mj_call_at(mj[0], mj[1], mj[2])
        i1(t, STALE)[0] = 1  # (the robot's mj_comPos is due)
    A_, b_ = f2(t, A), f1(t, B)
    bad = stack_rows(
        q,
        f2(t, SITE_XPOS),
        f2(t, SITE_XMAT),
        f2(t, XPOS),
        f2(t, XMAT),
        f2(t, XANCHOR),
        f2(t, XAXIS),
        i2(t, JOINTS),
        path_p,
        path_q,
        path_twist,
        f2(t, TRACKS),
        i2(t, ITAB),
        f2(t, FTAB),
        f4(t, JAC),
        f2(t, VALUES),
        A_,
        b_,
    )
    if bad >= 0:
        res[0] = bad
        return ROWS_FAILED
    n = len(q)
    setup = (
        A_,
        b_,
        i1(t, STARTS),
        f1(t, LAM2),
        ps[P_MU],
        ps[P_RCOND],
        f2(t, P0),
        ks[K_FREE0],
        f2(t, E),
        ks[K_LOCKED0],
        f1(t, CF),
        f4(t, MATS),
        f2(t, G),
        i2(t, COUNTS),
        f1(t, WORK),
    )
    qd = f1(t, QD)
    if not ks[K_QP]:  # (the levels' QPs idle: x zero, each level's status the closed form's)
        count = stack_setup(*setup, YES)  # (the closed form's figures alone)
        f1(t, X)[:] = 0.0
        i1(t, STATUS)[:] = ks[K_CLOSED_FORM]
        if count < 0:
            return NON_FINITE
        cf = f1(t, CF)
        for i in range(n):
            if not np.isfinite(cf[i]):
                return CLOSED_FORM_NOT_FINITE
        qd[:] = cf
        _keep(t, ks, qd)
        return SOLVED_ALONE if _full_rank(i1(t, STARTS), i2(t, COUNTS), count) else count
    box = f2(t, BOX)
    lb, ub = box[0, :n], box[1, :n]
    res[1] = velocity_box(q, f2(t, Q_LOHI), f2(t, FLOOR), f2(t, CEIL), ps[P_INV_DT], box)
    if ks[K_ACCEL]:
        acceleration_box(q, f1(t, Q_LO), f1(t, Q_HI), f1(t, A_STEP), ps[P_DT], f1(t, PREV), lb, ub)
    x = f1(t, X)
    failed = solve_levels(
        *setup,
        x,
        lb,
        ub,
        b1(t, FREE),
        ps[P_TOL],
        ps[P_MU_ACTIVE],
        f2(t, SPACES),
        i2(t, ADDRESSES),
        i1(t, STATUS),
    )
    if failed != 0 and failed != NON_FINITE:  # (the first level solved: x is the command)
        qd[:] = x
        _keep(t, ks, qd)
    return failed


@kernel
def _keep(t: np.ndarray, ks: np.ndarray, qd: np.ndarray) -> None:
    """The command ``qd`` as the previous one (``PREV``), where the box needs it."""
    if ks[K_KEEP]:
        f1(t, PREV)[:] = qd


@kernel
def _full_rank(starts: np.ndarray, counts: np.ndarray, count: int) -> bool:
    """Whether all levels were set up (``count`` of them), each of the rank of its rows."""
    if count != len(starts) - 1:
        return False
    for k in range(count):  # noqa: SIM110 (a loop numba compiles)
        if counts[0, k] != starts[k + 1] - starts[k]:
            return False
    return True
