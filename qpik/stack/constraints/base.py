"""The constraint interface: a box on the joint velocity, or inequality rows ``G q_dot <= h``."""

from __future__ import annotations

import abc
from typing import ClassVar

import numpy as np

__all__ = ["Constraint"]


class Constraint(abc.ABC):
    """A hard constraint of every level of the stack, recomputed each step by :meth:`update`.

    A ``box`` constraint sets :attr:`lb` and :attr:`ub` (n,) [rad/s]; a ``rows`` constraint
    sets :attr:`G` (p x n) and :attr:`h` (p,), of which the first :attr:`count` rows hold
    this step. The resolver intersects the boxes and stacks the rows.
    """

    #: The ``type:`` of the constraint in a task file.
    type: ClassVar[str]
    #: ``box`` or ``rows``.
    kind: ClassVar[str]
    name: str

    lb: np.ndarray
    ub: np.ndarray
    G: np.ndarray
    h: np.ndarray
    count: int = 0

    @abc.abstractmethod
    def update(self, q: np.ndarray, previous: np.ndarray | None) -> None:
        """The bounds or rows at joints ``q`` [rad], with the previous command
        ``previous`` [rad/s] (None at rest, before the first step)."""

    def reset(self) -> None:  # noqa: B027 (most constraints keep no state)
        """Start a run."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"
