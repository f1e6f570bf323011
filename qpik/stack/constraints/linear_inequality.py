"""A user's own linear inequality ``A q_dot <= b``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from qpik.config.stack import LinearConstraintConfig
from qpik.errors import ConfigError
from qpik.stack.constraints.base import Constraint
from qpik.stack.context import BuildContext

__all__ = ["LinearInequality"]


class LinearInequality(Constraint):
    """Rows ``A q_dot <= b`` (A: p x n over the robot's joints in chain order, b [rad/s]).

    Args:
        n: Joints. A: The rows. b: Their right-hand sides. name: For messages.
    """

    type = "linear"
    kind = "rows"

    @classmethod
    def from_config(
        cls, cc: LinearConstraintConfig, ctx: BuildContext, where: str
    ) -> LinearInequality:
        """A task file's ``{type: linear, A, b}``."""
        try:
            return cls(ctx.robot.n, cc.A, cc.b, cc.name)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None

    def __init__(
        self, n: int, A: Sequence[Sequence[float]], b: Sequence[float], name: str = "linear"
    ) -> None:
        self.name = name
        A_ = np.atleast_2d(np.asarray(A, dtype=float))
        b_ = np.atleast_1d(np.asarray(b, dtype=float))
        if A_.ndim != 2 or A_.shape[1] != n or b_.shape != (A_.shape[0],):
            raise ConfigError(
                f"{name}: A must be p rows of {n} values (one per joint) and b p values; got "
                f"A {A_.shape}, b {b_.shape}"
            )
        if not (np.all(np.isfinite(A_)) and np.all(np.isfinite(b_))):
            raise ConfigError(f"{name}: A and b must be finite")
        if np.any(np.linalg.norm(A_, axis=1) == 0):
            raise ConfigError(f"{name}: a row of A is all zeros")
        if np.any(b_ < 0):
            # 0 is then outside: the arm could not even stop. Refused, not left to the solver.
            raise ConfigError(f"{name}: b must be >= 0 (q_dot = 0, stopping, must be allowed)")
        self.G, self.h = A_, b_
        self.count = len(b_)

    def update(self, q: np.ndarray, previous: np.ndarray | None) -> None:
        pass
