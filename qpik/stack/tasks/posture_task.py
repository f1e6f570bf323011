"""Joint targets with per-joint weights: a posture, or a subset of joints held."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from qpik.config.stack import PostureTaskConfig
from qpik.errors import ConfigError, InvalidTarget
from qpik.model.robot import Robot
from qpik.reference import Sample
from qpik.stack.context import BuildContext, refield
from qpik.stack.tasks._kernels import I_CHAIN, I_KIND, POSTURE
from qpik.stack.tasks.base import CompiledOut, Task

__all__ = ["PostureTask"]


class PostureTask(Task):
    """``J = I``, ``v = K (q_t - q)``: each joint driven to its target, ``e' = -K e``.

    Args:
        name: The task's name (in the summary and the messages).
        priority: Its level, 0 the highest (see :class:`~qpik.stack.tasks.base.Task`).
        weight: Its weight inside its level, positive.
        n: Joints.
        target: q_t [rad] (n,), or None: the joints at :meth:`reset` (hold the start).
        gain: K [1/s], positive.
        joint_weights: Per-joint weights w_j >= 0 (n,) (0: the joint is free of this task).
    """

    type = "posture"
    config = PostureTaskConfig
    error_names = ("e_q_max", "e_q")

    @classmethod
    def from_config(cls, tc: PostureTaskConfig, ctx: BuildContext) -> PostureTask:
        """A task file's ``{type: posture}``: home, the start, or joint values [rad], with
        weights in chain order or by joint name (a joint left out: 0)."""
        where = f"tasks.{tc.name}"
        robot = ctx.robot
        target: Sequence[float] | np.ndarray | None
        if tc.target == "home":
            target = robot.q_home()
        elif tc.target == "start":
            target = None
        else:
            if len(tc.target) != robot.n:
                raise ConfigError(f"{where}.target: needs {robot.n} joint positions [rad]")
            outside = robot.outside_limits(np.asarray(tc.target, dtype=float))
            if outside:
                raise ConfigError(f"{where}.target: {outside}")
            target = tc.target
        weights = tc.joint_weights
        if isinstance(weights, dict):
            unknown = [j for j in weights if j not in robot.joint_names]
            if unknown:
                raise ConfigError(
                    f"{where}.joint_weights: unknown joint {unknown[0]!r}; the robot's joints "
                    f"are {', '.join(robot.joint_names)}"
                )
            weights = [weights.get(j, 0.0) for j in robot.joint_names]
        elif weights is not None and len(weights) != robot.n:
            raise ConfigError(f"{where}.joint_weights: needs {robot.n} values, one per joint")
        try:
            return cls(tc.name, robot.n, target, tc.gain, weights, tc.priority, tc.weight)
        except ConfigError as exc:
            raise refield(where, exc) from None

    def __init__(
        self,
        name: str,
        n: int,
        target: Sequence[float] | np.ndarray | None = None,
        gain: float = 1.0,
        joint_weights: Sequence[float] | None = None,
        priority: int = 0,
        weight: float = 1.0,
    ) -> None:
        super().__init__(name, priority, weight)
        if not math.isfinite(gain) or gain <= 0:
            raise ConfigError(f"task {name!r}: gain must be positive [1/s], got {gain!r}")
        self.n = self.m = n
        self.gain = float(gain)  # [1/s]
        self._given = None if target is None else np.asarray(target, dtype=float)
        if self._given is not None and self._given.shape != (n,):
            raise ConfigError(f"task {name!r}: target needs {n} joint positions [rad]")
        self.target = np.zeros(n) if self._given is None else self._given.copy()  # [rad]
        w = np.ones(n) if joint_weights is None else np.asarray(joint_weights, dtype=float)
        if w.shape != (n,) or not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w):
            raise ConfigError(
                f"task {name!r}: joint_weights needs {n} finite values >= 0, not all zero"
            )
        keep = np.flatnonzero(w)
        self._keep = keep
        self.m = len(keep)
        self.row_weights = w[keep]
        self._J = np.eye(n)[keep]
        self._v = np.zeros(self.m)
        self.error = np.zeros(self.m)  # [rad]

    def set_target(self, q: Sequence[float] | np.ndarray) -> None:
        """Move the posture to ``q`` [rad] (n finite values), copied into the task's own
        target (the rows read that buffer in place).

        Raises:
            InvalidTarget: Not ``n`` finite values (the target unchanged).
        """
        try:
            value = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise InvalidTarget(f"task {self.name!r}: target must be {self.n} numbers") from None
        if value.shape != (self.n,) or not np.all(np.isfinite(value)):
            raise InvalidTarget(
                f"task {self.name!r}: target needs {self.n} finite joint positions [rad]"
            )
        self.target[:] = value

    def compiled(self, robot: Robot) -> bool:
        """A posture task has compiled rows (a subclass with rows of its own has not)."""
        return type(self).rows is PostureTask.rows

    def pack_row(
        self, robot: Robot, it: np.ndarray, f: np.ndarray, scale: np.ndarray, out: CompiledOut
    ) -> None:
        """The task's compiled row: the joints it drives, its gain [1/s] and row scales;
        its error [rad] is read from the kernel's values from now on."""
        n = robot.n
        it[I_KIND] = POSTURE
        it[I_CHAIN : I_CHAIN + self.m] = self.keep
        f[0] = self.gain
        f[1 + n : 1 + n + self.m] = scale
        self.error = out.values[: self.m]

    @property
    def keep(self) -> np.ndarray:
        """The joints the task drives (those of positive weight), indices."""
        return self._keep

    def reset(self, q: np.ndarray) -> None:
        if self._given is None:
            self.target[:] = q

    def rows(self, q: np.ndarray, sample: Sample) -> tuple[np.ndarray, np.ndarray]:
        np.subtract(self.target[self._keep], q[self._keep], out=self.error)
        np.multiply(self.error, self.gain, out=self._v)
        return self._J, self._v

    def error_norms(self) -> tuple[float, float]:
        return float(np.max(np.abs(self.error))), float(np.linalg.norm(self.error))
