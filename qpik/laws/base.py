"""The law interface: robot state + reference sample -> task-space least-squares problem."""

from __future__ import annotations

import abc
from collections.abc import Sequence
from typing import ClassVar, NamedTuple

import numpy as np

from qpik.errors import ConfigError, InvalidArgument
from qpik.model.frames import Frame
from qpik.model.robot import Robot
from qpik.reference import Sample, Target

__all__ = ["Gains", "Law", "Problem"]


class Problem(NamedTuple):
    """What a law hands a resolver: find ``q_dot`` with ``J q_dot ~= v``.

    Attributes:
        J: Task Jacobian (m x n). For every law here it is in twist coordinates
            ``[linear; angular]``; see each law for how its error enters ``v``.
        v: Desired task velocity (m,) = feedforward + K e (the law's Eq.).
        error: The law's task error e (6,): ``[e_p; e_o]`` in its own representation.
    """

    J: np.ndarray
    v: np.ndarray
    error: np.ndarray


class Gains(NamedTuple):
    """Diagonal proportional gains K = blkdiag(K_p, K_o) [1/s], per axis."""

    position: np.ndarray  # [1/s] (3,)
    orientation: np.ndarray  # [1/s] (3,)

    @classmethod
    def of(
        cls,
        position: float | Sequence[float] | np.ndarray,
        orientation: float | Sequence[float] | np.ndarray,
    ) -> Gains:
        """K_p and K_o [1/s], each one value or three (one per axis).

        Raises:
            ConfigError: A gain that is not a finite non-negative number, or not 1 or 3 of
                them (the message names which).
        """
        return cls(_gain("position", position), _gain("orientation", orientation))


def _gain(name: str, value: float | Sequence[float] | np.ndarray) -> np.ndarray:
    try:
        k = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    except (TypeError, ValueError):
        raise ConfigError(f"Gains.{name}: one number or three [1/s], got {value!r}") from None
    if not np.all(np.isfinite(k)) or np.any(k < 0):
        raise ConfigError(f"Gains.{name}: finite non-negative gains [1/s], got {k.tolist()}")
    return k


class Law(abc.ABC):
    """A closed-loop (or open-loop) IK law: its task error and desired task velocity.

    Subclasses compute, at the state of the last :meth:`Robot.update`, the task
    Jacobian ``J`` and ``v = x_d' + K e`` in their error representation. Buffers are
    allocated once: the returned :class:`Problem` holds arrays that the next call
    overwrites.

    Args:
        robot: The robot (already updated to the measured joint state at each call), whose
            tool the law tracks, or a :class:`~qpik.model.frames.Frame` of it.
        gains: K, see :class:`Gains`.
        mask: Which of the six task rows ``[x, y, z, rx, ry, rz]`` the problem keeps (six
            0/1 values; e.g. ``[1, 1, 1, 0, 0, 0]`` for position only), or None for all.
            The problem's J and v are then those rows (in preallocated buffers); its
            ``error`` stays the full six-vector.
    """

    name: ClassVar[str]
    equations: ClassVar[str]
    summary: ClassVar[str]
    #: Task rows of the problem (``len(mask)`` for a masked law): ``[linear; angular]``.
    m: int = 6
    #: The smallest ``|det L|`` (Eq. 18) the law accepts before it calls the orientation
    #: error singular: the angle-axis law's; 0 for the laws without an L matrix.
    min_det_l: float = 0.0

    def __init__(
        self, robot: Robot | Frame, gains: Gains, mask: Sequence[int] | None = None
    ) -> None:
        if not isinstance(robot, Robot | Frame):
            raise InvalidArgument(
                f"{type(self).__name__}: robot must be a qpik.Robot (its tool) or a "
                "qpik.model.frames.Frame (another frame of it)"
            )
        if not isinstance(gains, Gains):
            raise InvalidArgument(
                f"{type(self).__name__}: gains must be a qpik.Gains (Gains.of(K_p, K_o)), got "
                f"{type(gains).__name__}"
            )
        self.robot = robot
        self.gains = gains
        self._v = np.zeros(6)
        self._e = np.zeros(6)
        self._k = np.concatenate([gains.position, gains.orientation])  # K's diagonal [1/s]
        self.mask = None if mask is None else tuple(int(bool(x)) for x in mask)
        #: The kept task rows (None: all six).
        self.rows: np.ndarray | None = None
        if self.mask is not None:
            if len(self.mask) != 6 or not any(self.mask):
                raise ConfigError(
                    f"law.mask: six 0/1 values with at least one 1 ([x, y, z, rx, ry, rz]), "
                    f"got {list(self.mask)}"
                )
            self._rows = self.rows = np.flatnonzero(self.mask)
            self.m = len(self._rows)
            self._Jm = np.zeros((self.m, robot.n))
            self._vm = np.zeros(self.m)
            # The masked problem in place of the class's (no cost for unmasked laws).
            self._full_problem = self.problem
            self.problem = self._masked_problem  # type: ignore[method-assign]

    def _masked_problem(self, sample: Sample | Target) -> Problem:
        """The full problem's masked rows, in the preallocated buffers."""
        full = self._full_problem(sample)
        np.take(full.J, self._rows, axis=0, out=self._Jm)
        np.take(full.v, self._rows, out=self._vm)
        return Problem(self._Jm, self._vm, full.error)

    @property
    def k(self) -> np.ndarray:
        """K's diagonal ``[K_p; K_o]`` (6,) [1/s] (a read-only view: the gains are fixed at
        construction)."""
        view = self._k.view()
        view.flags.writeable = False
        return view

    @abc.abstractmethod
    def problem(self, sample: Sample | Target) -> Problem:
        """The task problem at the robot's current state for reference ``sample``."""
