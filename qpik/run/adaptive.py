"""Adaptive timing: a reference whose clock advances by the QP's alpha each step.

With ``resolver.scaling: direction`` the QP scales the law's feedforward by
``alpha in [0, 1]`` so that the joint limits hold and the path is kept
(:mod:`qpik.stack.scaling`). With ``reference.timing: adaptive`` the reference
follows it: the path clock ``s`` (in samples) starts at 0 and advances by ``alpha`` a
step, ``s_{k+1} = min(s_k + alpha_k, N - 1)``, so the arm tracks the path itself, more
slowly where the limits bind, and never has to catch up what it could not do. Step ``k``
tracks the reference interpolated at ``s_k`` (:func:`~qpik.run._kernels.interpolate_sample`);
the run ends at the step that tracks the path's end (at most ``max_delay`` after its
nominal end; past that the run stops where the clock got to).
The tracked samples are the run's reference for its errors, and the summary's ``timing``
block says how much time the path took beyond its nominal duration.
"""

from __future__ import annotations

import math

import numpy as np

from qpik._jit import warm_up
from qpik.laws import Problem
from qpik.reference import Reference, Sample
from qpik.run._kernels import interpolate_sample
from qpik.run.controller_like import ControllerLike

__all__ = ["AdaptiveTracking"]


class AdaptiveTracking:
    """The :class:`~qpik.run.stepper.Driver` of an adaptive-timing run.

    Args:
        controller: The controller (its resolver's ``last_alpha`` drives the clock).
        reference: The nominal reference (one sample per step at full speed).
        steps: Steps the run will take (the nominal ones plus the allowed delay).
    """

    def __init__(self, controller: ControllerLike, reference: Reference, steps: int) -> None:
        self.controller, self.reference, self.steps = controller, reference, int(steps)
        self.position = np.zeros((steps, 3))  # [m] the tracked samples, per step
        self.quat = np.zeros((steps, 4))
        self.twist = np.zeros((steps, 6))
        self.alpha = np.ones(steps)  # the QP's feedforward scale per step
        self.clock = np.zeros(steps)  # [samples] the path clock s per step
        self._s = 0.0
        self._last = len(reference) - 1.0 - 1e-9  # [samples] the clock at the path's end
        self._pos, self._quat, self._tw = np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(6)
        self._sample = Sample(self._pos, self._quat, self._tw[:3], self._tw[3:], self._tw)
        self._ref = (reference.position, reference.quat, reference.twist)
        warm_up(interpolate_sample, *self._ref, 0.0, self._pos, self._quat, self._tw)

    def reset(self) -> None:
        self.controller.reset()
        self._s = 0.0

    def update(
        self, q: np.ndarray, qvel: np.ndarray, k: int, t: float, period: float
    ) -> np.ndarray:
        s = self._s
        interpolate_sample(*self._ref, s, self._pos, self._quat, self._tw)
        self.controller.at_step(int(s))  # tracks of other tasks: the sample at or before
        qd = self.controller.step(q, self._sample)
        alpha = self.controller.resolver.last_alpha
        if k < self.steps:
            self.position[k], self.quat[k], self.twist[k] = self._pos, self._quat, self._tw
            self.alpha[k], self.clock[k] = alpha, s
        self._s = min(s + alpha, len(self.reference) - 1.0)
        return qd

    def at_end(self, k: int) -> bool:
        """Whether step ``k`` tracked the path's last sample."""
        return bool(self.clock[k] >= self._last)

    def truncate(self, steps: int) -> None:
        """Keep the first ``steps`` rows (the run ended when the path did)."""
        self.steps = steps
        for name in ("position", "quat", "twist", "alpha", "clock"):
            setattr(self, name, getattr(self, name)[:steps])

    def problem(self) -> Problem | None:
        return self.controller.last_problem

    def tracked(self) -> Reference:
        """The samples the run tracked, one per step (its errors are measured to them)."""
        return Reference(
            self.reference.dt, self.position, self.quat, self.twist[:, :3], self.twist[:, 3:]
        )

    def summary(self) -> dict:
        """The path's timing: nominal and actual time to its end, the time lost, how much
        of the path the run covered, alpha's minimum and the steps it scaled."""
        dt, end = self.reference.dt, len(self.reference) - 1.0
        reached = np.flatnonzero(self.clock >= self._last)
        actual = float(reached[0] * dt) if len(reached) else None
        nominal = end * dt
        return {
            "timing": "adaptive",
            "nominal_duration": nominal,
            "path_duration": actual,
            "time_lost": None if actual is None else actual - nominal,
            "path_covered": float(self.clock[-1] / end) if end > 0 else 1.0,
            "min_alpha": float(self.alpha.min()) if len(self.alpha) else 1.0,
            "steps_scaled": int(np.count_nonzero(self.alpha < 1.0 - 1e-9)),
        }


def adaptive_steps(reference: Reference, max_delay: float | None) -> int:
    """Steps of an adaptive run: the nominal ones plus ``max_delay`` [s] (default: the
    path's own duration)."""
    nominal = len(reference)
    delay = (nominal - 1) * reference.dt if max_delay is None else max_delay
    return nominal + math.ceil(delay / reference.dt)
