"""The resolver interface: task problem -> joint velocity."""

from __future__ import annotations

import abc
from typing import ClassVar

import numpy as np

from qpik.laws import Problem

__all__ = ["Resolver"]


class Resolver(abc.ABC):
    """Turns a :class:`~qpik.laws.Problem` ``(J, v)`` into a joint velocity ``q_dot``.

    Args:
        n: Number of joints. m: Task dimension (6).

    The returned array is a buffer that the next call overwrites.
    """

    name: ClassVar[str]
    equations: ClassVar[str]
    summary: ClassVar[str]
    #: Whether :meth:`solve` itself guarantees a finite command (else the controller checks).
    checks_finite: ClassVar[bool] = False

    def __init__(self, n: int, m: int = 6) -> None:
        self.n = n
        self.m = m
        self._qd = np.zeros(n)

    @abc.abstractmethod
    def solve(self, problem: Problem, q: np.ndarray) -> np.ndarray:
        """Joint velocity [rad/s] for ``problem`` at joint position ``q``."""
