"""A target that moves: one preallocated sample, updated in place each control step."""

from __future__ import annotations

import numpy as np

from qpik._jit import warm_up
from qpik.errors import InvalidTarget
from qpik.reference._kernels import set_target

__all__ = ["Target"]


class Target:
    """The target of a control loop that is not a precomputed path (a teleoperation
    device, a planner, a service): the same fields as :class:`~qpik.reference.Sample`,
    in buffers that :meth:`set` overwrites, so ``Controller.step(q, target)`` takes it
    and a step pays no allocation.

    Args:
        position: [m] (3,), world frame. quat: ``[w, x, y, z]`` (normalised here).
        twist: ``[p_dot; omega]`` [m/s, rad/s] (6,) feedforward, default zero.

    Raises:
        InvalidTarget: A non-finite value or a zero quaternion (the target is unchanged).
    """

    def __init__(
        self, position: np.ndarray, quat: np.ndarray, twist: np.ndarray | None = None
    ) -> None:
        self.position = np.zeros(3)  # [m]
        self.quat = np.array([1.0, 0.0, 0.0, 0.0])  # [w, x, y, z]
        self.twist = np.zeros(6)  # [p_dot; omega]
        self.linear_velocity = self.twist[:3]  # [m/s]
        self.angular_velocity = self.twist[3:]  # [rad/s]
        self._zero_twist = np.zeros(6)
        warm_up(
            set_target, self.position, self.quat, self.twist, np.zeros(3), np.zeros(4), np.zeros(6)
        )
        self.set(position, quat, twist)

    def set(self, position: np.ndarray, quat: np.ndarray, twist: np.ndarray | None = None) -> None:
        """Move the target (float64 arrays are read without a copy; lists are converted).

        Raises:
            InvalidTarget: A non-finite value or a zero quaternion; the target keeps its
                last value.
        """
        p = position if type(position) is np.ndarray else _floats("position", position)
        q = quat if type(quat) is np.ndarray else _floats("quat", quat)
        tw = self._zero_twist if twist is None else twist
        if type(tw) is not np.ndarray:
            tw = _floats("twist", tw)
        if p.shape != (3,) or q.shape != (4,) or tw.shape != (6,):
            raise InvalidTarget("Target: position (3,), quat (4,), twist (6,)")
        if p.dtype.kind != "f" or q.dtype.kind != "f" or tw.dtype.kind != "f":
            p, q, tw = p.astype(float), q.astype(float), tw.astype(float)
        code = set_target(p, q, tw, self.position, self.quat, self.twist)
        if code == 1:
            raise InvalidTarget("Target: non-finite position, orientation or twist")
        if code == 2:
            raise InvalidTarget("Target: the quaternion is zero")


def _floats(name: str, value: object) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidTarget(f"Target.{name}: numbers, got {value!r}") from None
