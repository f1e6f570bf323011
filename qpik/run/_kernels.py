"""The kinematic plant's step, compiled: one call integrates and keeps the velocity."""

from __future__ import annotations

import numpy as np

from qpik._jit import kernel

__all__ = ["integrate"]


@kernel
def integrate(q: np.ndarray, qd: np.ndarray, dt: float, qvel: np.ndarray) -> None:
    """``q += qd dt`` (Euler, Eq. 2) and ``qvel = qd``, in place."""
    for i in range(q.shape[0]):
        q[i] += qd[i] * dt
        qvel[i] = qd[i]
