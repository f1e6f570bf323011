"""The resolver interface: task problem -> joint velocity."""

from __future__ import annotations

import abc
import math
from typing import Any, ClassVar

import numpy as np

from qpik.errors import InvalidArgument
from qpik.laws import Problem
from qpik.model.robot import Robot

__all__ = ["Resolver"]


class Resolver(abc.ABC):
    """Turns a :class:`~qpik.laws.Problem` ``(J, v)`` into a joint velocity ``q_dot``.

    Every resolver is built the same way, ``Resolver(robot, dt, m=..., **options)``, with
    the options it names in :attr:`options` (the ``resolver:`` config fields that apply
    to it).

    Args:
        robot: The robot (number of joints, limits).
        dt: Control step [s].
        m: Task dimension (rows of the law's problem).

    The returned array is a buffer that the next call overwrites.
    """

    name: ClassVar[str]
    equations: ClassVar[str]
    summary: ClassVar[str]
    #: The ``resolver:`` config fields this resolver takes (constructor keywords).
    options: ClassVar[tuple[str, ...]] = ()
    #: Whether :meth:`solve` itself guarantees a finite command (else the controller checks).
    checks_finite: ClassVar[bool] = False
    #: The law's feedforward v_ff (m,) [m/s, rad/s], which the controller writes before each
    #: solve into a resolver that scales it (the QP's direction scaling); None: not asked.
    feedforward: np.ndarray | None = None
    #: The feedforward scale alpha of the last solve (1: not scaled).
    last_alpha: float = 1.0

    def __init__(self, robot: Robot, dt: float, m: int = 6) -> None:
        if not isinstance(robot, Robot):
            raise InvalidArgument(f"{type(self).__name__}: robot must be a qpik.Robot")
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            dt = math.nan
        if not math.isfinite(dt) or dt <= 0:
            raise InvalidArgument(f"{type(self).__name__}: dt must be a positive time step [s]")
        self.robot = robot
        self.n = robot.n
        self.m = m
        self.dt = dt
        self._qd = np.zeros(self.n)

    @abc.abstractmethod
    def solve(self, problem: Problem, q: np.ndarray) -> np.ndarray:
        """Joint velocity [rad/s] for ``problem`` at joint position ``q``."""

    def reset(self, last: np.ndarray | None = None) -> None:  # noqa: B027 (no state)
        """Start a run from the command ``last`` [rad/s] that was sent before (None: at
        rest). A resolver with memory, e.g. acceleration limits, takes it as its previous
        command."""

    def recorder(self, steps: int) -> Any:
        """A per-step diagnostics recorder for ``steps`` steps, or None (see
        :class:`~qpik.resolvers.qp.record.QPRecord`)."""
        return None
