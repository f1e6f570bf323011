"""The QP resolver's per-step arithmetic, compiled: the velocity box, the acceleration
window, the clip into the box and the least-squares cost."""

from __future__ import annotations

import math

import numpy as np

from qpik._jit import kernel
from qpik.resolvers.qp.backends._daqp_call import daqp_solve_at

__all__ = [
    "acceleration_box",
    "clip_finite",
    "least_squares_qp",
    "strict_qp_step",
    "velocity_box",
]


@kernel
def velocity_box(
    q: np.ndarray,
    q_limits: np.ndarray,
    floor: np.ndarray,
    ceil: np.ndarray,
    inv_dt: float,
    box: np.ndarray,
) -> bool:
    """Joint-velocity bounds over one step: ``box = clip(q_limits - q, floor, ceil) / dt``.

    Row 0 of ``q_limits`` holds ``q_min + margin``, row 1 ``q_max - margin`` [rad];
    ``floor`` and ``ceil`` hold ``-v_max dt`` and ``+v_max dt`` in both rows [rad], so
    that row 0 of ``box`` is ``clip((q_min - q) / dt, -v_max, v_max)`` and row 1
    ``clip((q_max - q) / dt, -v_max, v_max)`` [rad/s] (clip as numpy's: maximum, then
    minimum). Both ends lie inside the velocity limits, and the box is never empty while
    ``q_min + margin <= q_max - margin``.

    Returns:
        Whether a position bound had to give way to the velocity limits: a joint so far
        outside its range (start outside, noise at a limit) that it cannot get back in one
        step at its velocity limit. It then moves back at no more than that limit.
    """
    n = q.shape[0]
    overridden = False
    for r in range(2):
        for i in range(n):
            d = q_limits[r, i] - q[i]
            if d < floor[r, i]:
                d = floor[r, i]
                if r == 1:  # q above q_max by more than v_max dt
                    overridden = True
            if d > ceil[r, i]:
                d = ceil[r, i]
                if r == 0:  # q below q_min by more than v_max dt
                    overridden = True
            box[r, i] = d * inv_dt
    return overridden


@kernel
def acceleration_box(
    q: np.ndarray,
    q_lo: np.ndarray,
    q_hi: np.ndarray,
    a_dt: np.ndarray,
    dt: float,
    prev: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
) -> None:
    """Narrow the velocity box ``[lb, ub]`` in place by acceleration limits.

    Braking distance first: no faster toward a limit than what decelerating at
    ``a_max = a_dt / dt`` can stop in time in whole steps,
    ``v <= a dt (sqrt(1/4 + 2 d' / (a dt^2)) - 1/2)`` with ``d' = d - a dt^2 / 8`` (the
    worst case of the last, partial step) and ``d`` the distance to the limit. Then the
    change from the previous command, ``|qd - prev| <= a_dt``, clipped into that box:
    where the two conflict, the position and velocity limits win.
    """
    for i in range(q.shape[0]):
        a = a_dt[i]
        to_hi = max(q_hi[i] - q[i] - a * dt / 8.0, 0.0)
        to_lo = max(q[i] - q_lo[i] - a * dt / 8.0, 0.0)
        hi = min(ub[i], a * (math.sqrt(0.25 + 2.0 * to_hi / (a * dt)) - 0.5))
        lo = max(lb[i], -a * (math.sqrt(0.25 + 2.0 * to_lo / (a * dt)) - 0.5))
        # Both ends of the acceleration window, each clipped into [lo, hi] (as np.clip).
        ub[i] = min(max(prev[i] + a, lo), hi)
        lb[i] = min(max(prev[i] - a, lo), hi)


@kernel
def clip_finite(x: np.ndarray, lb: np.ndarray, ub: np.ndarray, out: np.ndarray) -> bool:
    """``out = clip(x, lb, ub)`` (numpy's order: maximum, then minimum); returns whether
    every entry is finite (NaN passes through the clip, and then returns False)."""
    finite = True
    for i in range(x.shape[0]):
        value = x[i]
        if value < lb[i]:
            value = lb[i]
        if value > ub[i]:
            value = ub[i]
        out[i] = value
        if not math.isfinite(value):
            finite = False
    return finite


@kernel
def least_squares_qp(
    J: np.ndarray, v: np.ndarray, q0: np.ndarray, diagonal: float, reg: float
) -> tuple[np.ndarray, np.ndarray]:
    """Cost ``(H, c)`` of ``1/2 ||J x - v||^2 + 1/2 lambda^2 ||x||^2 + 1/2 w ||x - q0||^2``
    (Eq. 12 with a secondary objective): ``H = J^T J + (lambda^2 + w) I`` (``diagonal``),
    ``c = -J^T v - w q0`` (``reg = w``). Fresh arrays (a QP backend takes a new H object
    as a new Hessian)."""
    H = J.T @ J
    for i in range(H.shape[0]):
        H[i, i] += diagonal
    c = -(J.T @ v) - reg * q0
    return H, c


@kernel
def strict_qp_step(
    q: np.ndarray,
    q_limits: np.ndarray,
    floor: np.ndarray,
    ceil: np.ndarray,
    inv_dt: float,
    box: np.ndarray,
    v: np.ndarray,
    rhs: np.ndarray,
    addresses: np.ndarray,
    mask: int,
    x: np.ndarray,
    out: np.ndarray,
) -> int:
    """The strict QP's step (Eq. 7's twin, :class:`~qpik.resolvers.qp.QPResolver`) in one
    call: the box (:func:`velocity_box` into ``box``, rows ``[lb; ub]``), the equality's
    right-hand side ``J x = v`` into both rows of ``rhs``, DAQP's update and solve on the
    workspace at ``addresses`` (which reads ``J``, the box and ``rhs`` in place), and
    ``out = clip(x, lb, ub)`` (:func:`clip_finite`): the same calls on the same data as the
    resolver's Python path, so the same command to the last bit.

    Returns:
        0, or 1 where a position bound gave way to the velocity limits (``recovering``);
        -1 when DAQP found no optimum (the strict task infeasible in the box), -2 when its
        solution is not finite: the caller then takes its Python path for the step.
    """
    recovering = velocity_box(q, q_limits, floor, ceil, inv_dt, box)
    for i in range(v.shape[0]):
        rhs[0, i] = v[i]
        rhs[1, i] = v[i]
    a = addresses
    if not daqp_solve_at(a[0], a[1], mask, a[2], a[3], a[4], a[5]):
        return -1
    if not clip_finite(x, box[0], box[1], out):
        return -2
    return 1 if recovering else 0
