"""Open-loop resolved-rate motion control (Eq. 1-2)."""

from __future__ import annotations

import numpy as np

from qpik.laws.quaternion import QuaternionLaw

__all__ = ["OpenLoopLaw"]


class OpenLoopLaw(QuaternionLaw):
    """Resolved rate, Eq. 2: ``q_{k+1} = q_k + J(q_k)^-1 x_d'_k dt``.

    ``v = [p_d'; omega_d]``, no feedback: the gains are ignored. This is the quaternion
    law with ``K = 0``, so the error is still computed (quaternion representation,
    Eq. 25) and the drift can be seen.
    """

    name = "open_loop"
    equations = "Eq. 1-2"
    summary = "open-loop resolved rate: J^-1 x_d' (no feedback)"

    def __init__(self, robot, gains, mask=None) -> None:
        super().__init__(robot, gains, mask)
        self._k = np.zeros(6)  # no feedback: v = x_d'
