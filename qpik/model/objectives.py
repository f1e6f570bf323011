"""Secondary objectives for the nullspace term of Eq. 6: value, gradient, velocity q0_dot."""

from __future__ import annotations

import abc
from typing import ClassVar

import numpy as np

from qpik.errors import ConfigError
from qpik.model._kernels import manipulability_gradient
from qpik.model.jacobian_derivative import jacobian_derivative_inner
from qpik.model.robot import Robot, condition_number, manipulability

__all__ = [
    "OBJECTIVES",
    "ConditionNumber",
    "JointCentering",
    "Manipulability",
    "NullspaceObjective",
]


class NullspaceObjective(abc.ABC):
    """A scalar function of the joints whose gradient drives the nullspace velocity.

    ``q0_dot = sign * eta * grad f(q)``: ``sign = +1`` to ascend (manipulability,
    Eq. 10), ``-1`` to descend (condition number, Eq. 11; distance from the joint
    centres).

    Args:
        robot: The robot (its scratch data is used; the control state is untouched).
        gain: eta [1/s per unit of the objective's gradient], positive.
    """

    name: ClassVar[str]
    equation: ClassVar[str]
    summary: ClassVar[str]
    sign: ClassVar[float]

    def __init__(self, robot: Robot, gain: float = 1.0) -> None:
        if not np.isfinite(gain) or gain <= 0.0:
            raise ConfigError(f"resolver.nullspace.gain: must be positive, got {gain}")
        self.robot = robot
        self.gain = float(gain)
        self._h = 1e-6  # [rad] central-difference step
        self._grad = np.zeros(robot.n)
        self._qs = np.zeros(robot.n)
        self._analytic = robot.serial_hinges
        if self._analytic:  # compile (or load) dJ/dq's kernel now, not in the first step
            jacobian_derivative_inner(np.zeros((6, robot.n)), np.zeros((6, robot.n)))

    @property
    def analytic(self) -> bool:
        """Whether the gradient is analytic (a serial hinge chain), not central differences."""
        return self._analytic

    @abc.abstractmethod
    def value(self, q: np.ndarray) -> float:
        """f(q)."""

    def gradient(self, q: np.ndarray, J: np.ndarray | None = None) -> np.ndarray:
        """grad f(q); here by central differences (2 n evaluations of f).

        ``J``, if given, is the geometric Jacobian at ``q`` (the control step's own), which
        the analytic gradients then use instead of computing it again. Returns a buffer
        that the next call overwrites.
        """
        return self.finite_difference_gradient(q)

    def finite_difference_gradient(self, q: np.ndarray) -> np.ndarray:
        """grad f(q) by central differences with step 1e-6 rad (any joint types)."""
        qs = self._qs
        qs[:] = q
        h = self._h
        for i in range(self.robot.n):
            qs[i] = q[i] + h
            f_plus = self.value(qs)
            qs[i] = q[i] - h
            f_minus = self.value(qs)
            qs[i] = q[i]
            self._grad[i] = (f_plus - f_minus) / (2.0 * h)
        return self._grad

    def velocity(self, q: np.ndarray, J: np.ndarray | None = None) -> np.ndarray:
        """The nullspace velocity ``q0_dot = sign * eta * grad f(q)`` [rad/s] (``J``: the
        geometric Jacobian at ``q``, if the caller has it; see :meth:`gradient`). A
        masked task's Jacobian (fewer than six rows) is not the whole geometric one, so
        the objective computes its own then."""
        if J is not None and J.shape[0] != 6:
            J = None
        return (self.sign * self.gain) * self.gradient(q, J)


class Manipulability(NullspaceObjective):
    """Eq. 10: ascend ``w(q) = sqrt(det(J J^T))`` (Yoshikawa; the seed's Eq. 9 corrected)."""

    name = "manipulability"
    equation = "Eq. 9-10"
    summary = "ascend w = sqrt(det(J J^T))"
    sign = 1.0

    def __init__(self, robot: Robot, gain: float = 1.0) -> None:
        super().__init__(robot, gain)
        if self._analytic:  # compile (or load) the kernel now, not in the first step
            self.gradient(robot.q_home())

    def value(self, q: np.ndarray) -> float:
        return float(manipulability(self.robot.jacobian_at(q)))

    def gradient(self, q: np.ndarray, J: np.ndarray | None = None) -> np.ndarray:
        """``dw/dq_i = w tr((J J^T)^-1 J H_i^T)`` with ``H_i = dJ/dq_i`` (analytic for
        serial hinge chains, finite at singularities; central differences otherwise)."""
        if not self._analytic:
            return super().gradient(q)
        # One compiled call (qpik.model._kernels.manipulability_gradient) on J at q.
        manipulability_gradient(self.robot.jacobian_at(q) if J is None else J, self._grad)
        return self._grad


class ConditionNumber(NullspaceObjective):
    """Eq. 11: descend ``cond(J) = sigma_max / sigma_min``."""

    name = "condition"
    equation = "Eq. 11"
    summary = "descend cond(J) = sigma_max / sigma_min"
    sign = -1.0

    def value(self, q: np.ndarray) -> float:
        return float(condition_number(self.robot.jacobian_at(q)))

    def gradient(self, q: np.ndarray, J: np.ndarray | None = None) -> np.ndarray:
        """``d sigma_k / dq_i = u_k^T H_i v_k``, so ``d cond/dq_i = (u_1^T H_i v_1 -
        cond u_m^T H_i v_m) / sigma_m`` (analytic for serial hinge chains)."""
        if not self._analytic:
            return super().gradient(q)
        if J is None:
            J = self.robot.jacobian_at(q)
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        inner = jacobian_derivative_inner
        d_max = inner(J, np.outer(U[:, 0], Vt[0]))
        d_min = inner(J, np.outer(U[:, -1], Vt[-1]))
        self._grad[:] = (d_max - (s[0] / s[-1]) * d_min) / s[-1]
        return self._grad


class JointCentering(NullspaceObjective):
    """Descend ``D(q) = 1/(2n) sum ((q_i - qbar_i) / (q_max_i - q_min_i))^2``.

    Siciliano's distance from the joint-range centres ``qbar`` (his ``w(q)`` with the
    sign turned). The gradient is analytic. Joints without limits do not count.
    """

    name = "joint_centering"
    equation = "Eq. 6 (Siciliano Eq. 3.57)"
    summary = "descend the distance from the joint-range centres"
    sign = -1.0

    def __init__(self, robot: Robot, gain: float = 1.0) -> None:
        super().__init__(robot, gain)
        finite = np.isfinite(robot.q_min) & np.isfinite(robot.q_max)
        span = np.where(finite, robot.q_max - robot.q_min, 1.0)
        self._centre = np.where(finite, 0.5 * (robot.q_min + robot.q_max), 0.0)
        self._w = np.where(finite, 1.0 / span**2, 0.0) / robot.n

    @property
    def centre(self) -> np.ndarray:
        """``qbar`` [rad]: the joint-range centres (0 where a joint has no limits)."""
        return self._centre

    @property
    def weights(self) -> np.ndarray:
        """``1 / (n (q_max - q_min)^2)`` per joint [1/rad^2] (0 where it has no limits)."""
        return self._w

    def value(self, q: np.ndarray) -> float:
        d = q - self._centre
        return float(0.5 * np.sum(self._w * d * d))

    def gradient(self, q: np.ndarray, J: np.ndarray | None = None) -> np.ndarray:
        np.multiply(self._w, q - self._centre, out=self._grad)
        return self._grad


OBJECTIVES: dict[str, type[NullspaceObjective]] = {
    o.name: o for o in (Manipulability, ConditionNumber, JointCentering)
}
