"""The service driver's per-step arithmetic, compiled: the twist stream's target and the
last guard (each was a dozen numpy calls, 17 and 8.5 us a step; see ``qpik/_jit.py``)."""

from __future__ import annotations

import math

import numpy as np

from qpik._jit import kernel

__all__ = ["advance_twist_target", "guard_command"]


@kernel
def advance_twist_target(
    target_p: np.ndarray,
    target_q: np.ndarray,
    twist: np.ndarray,
    tool_twist: np.ndarray,
    R: np.ndarray,
    tool: bool,
    robot_p: np.ndarray,
    robot_q: np.ndarray,
    dt: float,
    max_lead: float,
    max_lead_angle: float,
    out_p: np.ndarray,
    out_q: np.ndarray,
) -> None:
    """The target moved by the streamed twist over one period ``dt``.

    With ``tool``, ``twist = [R v_tool; R w_tool]`` first (the tool frame's twist in the
    world frame at the current pose ``R``). Then ``out_p = target_p + v dt``, pulled back
    to ``max_lead`` [m] from the tool's position ``robot_p`` if it is farther (the arm
    lags where a limit binds: the target must not run away from it), and ``out_q =
    [cos(|w| dt / 2), sin(|w| dt / 2) w / |w|] * target_q`` (Hamilton product, then
    normalised), kept at ``target_q`` when it would lead the tool's orientation
    ``robot_q`` by more than ``max_lead_angle`` [rad] (``2 acos |<out_q, robot_q>|``).
    """
    if tool:
        for i in range(3):
            twist[i] = R[i, 0] * tool_twist[0] + R[i, 1] * tool_twist[1] + R[i, 2] * tool_twist[2]
            twist[3 + i] = (
                R[i, 0] * tool_twist[3] + R[i, 1] * tool_twist[4] + R[i, 2] * tool_twist[5]
            )
    d2 = 0.0
    for i in range(3):
        out_p[i] = target_p[i] + twist[i] * dt
        d = out_p[i] - robot_p[i]
        d2 += d * d
    dist = math.sqrt(d2)
    if dist > max_lead:
        s = max_lead / dist
        for i in range(3):
            out_p[i] = robot_p[i] + (out_p[i] - robot_p[i]) * s
    wx, wy, wz = twist[3], twist[4], twist[5]
    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
    if wn * dt > 0.0:
        h = 0.5 * wn * dt
        a0 = math.cos(h)
        k = math.sin(h) / wn
        a1, a2, a3 = k * wx, k * wy, k * wz
        b0, b1, b2, b3 = target_q[0], target_q[1], target_q[2], target_q[3]
        q0 = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
        q1 = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2
        q2 = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1
        q3 = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0
        n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        out_q[0], out_q[1], out_q[2], out_q[3] = q0 / n, q1 / n, q2 / n, q3 / n
    else:
        for i in range(4):
            out_q[i] = target_q[i]
    dot = 0.0
    for i in range(4):
        dot += out_q[i] * robot_q[i]
    if 2.0 * math.acos(min(abs(dot), 1.0)) > max_lead_angle:
        for i in range(4):
            out_q[i] = target_q[i]  # hold the orientation lead where it is


@kernel
def guard_command(
    q: np.ndarray,
    qd: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    v_max: np.ndarray,
    dt: float,
    out: np.ndarray,
) -> bool:
    """``out = clip(qd, lo, hi)`` with ``lo = clip((q_min - q) / dt, -v_max, v_max)`` and
    ``hi = clip((q_max - q) / dt, -v_max, v_max)`` (as ``np.clip``: the upper bound last):
    inside the velocity limits, never across a position limit in one step. A non-finite
    ``qd`` or ``out`` makes ``out`` zero and returns False."""
    finite = True
    for i in range(q.shape[0]):
        v = v_max[i]
        lo = min(max((q_min[i] - q[i]) / dt, -v), v)
        hi = min(max((q_max[i] - q[i]) / dt, -v), v)
        out[i] = min(max(qd[i], lo), hi)
        if not (math.isfinite(out[i]) and math.isfinite(qd[i])):
            finite = False
    if not finite:
        for i in range(q.shape[0]):
            out[i] = 0.0
    return finite
