"""Velocity profiles along a path segment: the path parameter ``s(u)``, ``u = t/T``.

Each profile maps normalised time ``u`` in [0, 1] to the path parameter ``s`` in [0, 1]
and its derivative ``ds/du``; the segment's velocity is ``ds/dt = (ds/du) / T``. All start
and end at rest.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["PROFILES", "quintic", "trapezoidal", "triangular"]

Profile = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def triangular(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The seed's profile: velocity rises linearly to its peak at mid-segment and back.

    ``s = 2 u^2`` for ``u <= 1/2``, ``s = 1 - 2 (1 - u)^2`` after; ``ds/du = 4 u`` and
    ``4 (1 - u)``: the seed's ``qua`` and ``tri`` (its ``tri`` is ``ds/dt`` for T = 2 s).
    """
    u = np.asarray(u, dtype=float)
    first = u <= 0.5
    s = np.where(first, 2.0 * u**2, 1.0 - 2.0 * (1.0 - u) ** 2)
    ds = np.where(first, 4.0 * u, 4.0 * (1.0 - u))
    return s, ds


def trapezoidal(u: np.ndarray, accel_fraction: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Constant acceleration for ``accel_fraction`` of the segment, cruise, then brake.

    Peak ``ds/du = 1 / (1 - a)`` with ``a = accel_fraction``; ``a = 1/2`` is triangular.
    """
    u = np.asarray(u, dtype=float)
    a = accel_fraction
    vp = 1.0 / (1.0 - a)
    s = np.where(
        u < a,
        0.5 * vp * u**2 / a,
        np.where(u <= 1.0 - a, vp * (u - 0.5 * a), 1.0 - 0.5 * vp * (1.0 - u) ** 2 / a),
    )
    ds = np.where(u < a, vp * u / a, np.where(u <= 1.0 - a, vp, vp * (1.0 - u) / a))
    return s, ds


def quintic(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-jerk polynomial ``s = 10 u^3 - 15 u^4 + 6 u^5`` (zero velocity and
    acceleration at both ends)."""
    u = np.asarray(u, dtype=float)
    s = u**3 * (10.0 - 15.0 * u + 6.0 * u**2)
    ds = 30.0 * u**2 * (1.0 - u) ** 2
    return s, ds


PROFILES: dict[str, Profile] = {
    "triangular": triangular,
    "trapezoidal": trapezoidal,
    "quintic": quintic,
}
