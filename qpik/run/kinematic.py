"""The kinematic plant: the arm moves exactly as commanded, ``q_{k+1} = q_k + q_dot_k dt``
(Eq. 2, 3, 16 integrated by Euler)."""

from __future__ import annotations

import numpy as np

from qpik._jit import warm_up
from qpik.run._kernels import integrate
from qpik.run.plant import Measurement, PlantBase

__all__ = ["KinematicPlant"]


class KinematicPlant(PlantBase):
    """An ideal arm: joint positions integrate the command over the control period.

    Args:
        q0: Start joint positions [rad].
        dt: Control period [s].
    """

    exact = True

    def __init__(self, q0: np.ndarray, dt: float) -> None:
        self.q = np.array(q0, dtype=float)
        self.dt = float(dt)
        self._qd = np.zeros_like(self.q)  # the last command: the plant's velocity
        self._measurement = Measurement(self.q, self._qd, self.q)
        warm_up(integrate, self.q.copy(), self._qd, self.dt, self._qd.copy())

    def measure(self) -> Measurement:
        return self._measurement

    def apply(self, qd: np.ndarray, k: int) -> None:
        integrate(self.q, qd, self.dt, self._qd)  # q += qd dt; the velocity is qd

    def final_q(self) -> np.ndarray:
        return self.q.copy()

    def record(self) -> None:
        return None
