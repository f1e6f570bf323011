"""The joint box's per-step arithmetic, compiled: the velocity box and the acceleration
window (:class:`~qpik.resolvers.qp.bounds.JointBox`)."""

from __future__ import annotations

import math

import numpy as np

from qpik._jit import kernel

__all__ = ["acceleration_box", "velocity_box"]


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
