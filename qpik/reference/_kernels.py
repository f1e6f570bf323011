"""A target's update, compiled: copy, normalise and check in one call."""

from __future__ import annotations

import math

import numpy as np

from qpik._jit import kernel

__all__ = ["set_target"]


@kernel
def set_target(
    position: np.ndarray,
    quat: np.ndarray,
    twist: np.ndarray,
    out_p: np.ndarray,
    out_q: np.ndarray,
    out_twist: np.ndarray,
) -> int:
    """``out_p = position``, ``out_q = quat / |quat|``, ``out_twist = twist``.

    Returns 0, or (writing nothing) 1 for a non-finite value, 2 for a zero quaternion.
    """
    s = 0.0
    for i in range(3):
        if not math.isfinite(position[i]):
            return 1
    for i in range(6):
        if not math.isfinite(twist[i]):
            return 1
    for i in range(4):
        if not math.isfinite(quat[i]):
            return 1
        s += quat[i] * quat[i]
    if s < 1e-18:
        return 2
    inv = 1.0 / math.sqrt(s)
    for i in range(3):
        out_p[i] = position[i]
    for i in range(4):
        out_q[i] = quat[i] * inv
    for i in range(6):
        out_twist[i] = twist[i]
    return 0
