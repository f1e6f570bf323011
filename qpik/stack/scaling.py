"""Direction scaling of the path task's level (``resolver.scaling: direction`` with
``tasks:``): the one task's :class:`~qpik.resolvers.qp.scaling.DirectionScaling`, on a
stack level.

One more variable ``alpha`` in ``[0, 1]`` scales the path task's feedforward ``v_ff``
(the path sample's twist on the task's rows, times their scales) and leaves its feedback
whole. The level's equality form (:mod:`qpik.stack.resolver`) becomes, over
``z = [d; alpha]``,

    min 1/2 ||d||^2 + 1/2 delta alpha^2 - W alpha
    s.t. E d = 0,   A_k d - alpha v_ff = r - v_ff,   the box on d,   0 <= alpha <= 1,
         G d <= h - G x,

with ``r = b_k - A_k x``, ``W = 1e4`` and ``delta = 1e-6`` (the single QP's): alpha as
large as the bounds allow, then the smallest step. Where ``alpha = 1`` is feasible this
is the level's equality form (the same minimiser); where the limits bind, the arm keeps
the path and slows along it. The levels below hold what this one achieved. Where even
``alpha = 0`` is infeasible the level takes its strict form and alpha is 0, as the single
QP reports it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from qpik.errors import ConfigError
from qpik.reference import Sample, Target
from qpik.resolvers.qp.backends import QPBackend
from qpik.resolvers.qp.scaling import DirectionScaling
from qpik.stack.tasks import FrameTask

if TYPE_CHECKING:
    from qpik.stack.level import Level

__all__ = ["LevelScaling", "level_scaling"]


class LevelScaling:
    """The direction-scaled QP of the level that holds the path task (module docstring),
    its buffers allocated once.

    Args:
        n: Joints. rows: The level's rows (m). task: The path task. start: Its first row
            in the level. scale: Its rows' scales ``sqrt(weight w_r)``.

    Raises:
        ConfigError: A path task whose rows are in its frame's own axes (the feedforward
            is a world twist).
    """

    def __init__(self, n: int, rows: int, task: FrameTask, start: int, scale: np.ndarray) -> None:
        if task.local_mask is not None:
            raise ConfigError(
                f"resolver.scaling: 'direction' scales the path's twist on world rows; task "
                f"{task.name!r} keeps rows in its frame's axes (mask_axes: local)"
            )
        self.n, self.task = n, task
        self._rows = np.arange(6) if task.law.rows is None else np.asarray(task.law.rows)
        self._span = slice(start, start + task.m)
        self._scale = np.asarray(scale, dtype=float)
        #: The path task's feedforward on the level's rows (zero on the other tasks').
        self.feedforward = np.zeros(rows)
        #: The last step's alpha (1: the feedforward whole).
        self.alpha = 1.0
        self._Hz = np.eye(n + 1)
        self._Hz[n, n] = DirectionScaling.curvature
        self._cz = np.zeros(n + 1)
        self._cz[n] = -DirectionScaling.weight
        self._Az = np.zeros((n, n + 1))  # [E; A_k] and the feedforward column (rows <= n)
        self._bz = np.zeros(n)
        self._lbz, self._ubz = np.zeros(n + 1), np.ones(n + 1)
        self._Gz = np.zeros((0, n + 1))

    def take(self, sample: Sample | Target) -> None:
        """The step's feedforward: the path sample's twist on the task's rows, scaled (alpha
        1 until the level's solve scales it)."""
        self.alpha = 1.0
        np.multiply(
            np.take(sample.twist, self._rows), self._scale, out=self.feedforward[self._span]
        )

    def solve(
        self,
        backend: QPBackend,
        Ak: np.ndarray,
        bk: np.ndarray,
        x: np.ndarray,
        lb: np.ndarray,
        ub: np.ndarray,
        E: np.ndarray,
        locked: int,
        G: np.ndarray | None,
        h: np.ndarray | None,
    ) -> np.ndarray | None:
        """The level's step ``d`` [rad/s] from ``x`` (a view; alpha in :attr:`alpha`), or
        None where even alpha = 0 is infeasible (alpha then 0)."""
        n, m = self.n, len(bk)
        rows = locked + m
        Az, bz, ff = self._Az[:rows], self._bz[:rows], self.feedforward
        Az[:locked, :n], Az[:locked, n] = E[:locked], 0.0
        Az[locked:, :n] = Ak
        np.negative(ff, out=Az[locked:, n])
        bz[:locked] = 0.0
        np.subtract(bk, Ak @ x, out=bz[locked:])
        bz[locked:] -= ff
        np.subtract(lb, x, out=self._lbz[:n])
        np.subtract(ub, x, out=self._ubz[:n])
        Gz = None
        if G is not None:
            if len(self._Gz) < len(G):
                self._Gz = np.zeros((len(G), n + 1))
            Gz = self._Gz[: len(G)]
            Gz[:, :n] = G
        z = backend.solve(self._Hz, self._cz, Az, bz, self._lbz, self._ubz, False, Gz, h)
        if z is None:
            self.alpha = 0.0
            return None
        self.alpha = float(min(max(z[n], 0.0), 1.0))
        return z[:n]


def level_scaling(
    scaling: str, qp: bool, levels: Sequence[Level], n: int
) -> tuple[LevelScaling | None, int]:
    """The stack's :class:`LevelScaling` and the index of its level (None, -1 for
    ``scaling: none``).

    Raises:
        ConfigError: ``direction`` on a closed form, or on a damped level, or not one frame
            task on the path.
    """
    if scaling == "none":
        return None, -1
    if scaling != "direction":
        raise ConfigError(f"resolver.scaling: 'none' or 'direction', got {scaling!r}")
    if not qp:
        raise ConfigError("resolver.scaling: 'direction' is the QP's; use resolver.name: qp")
    for k, lv in enumerate(levels):
        for task, start, scale in lv.placements:
            if isinstance(task, FrameTask) and task.follows_path:
                if lv.damping:
                    raise ConfigError(
                        "resolver.scaling: 'direction' needs the path task's level undamped "
                        f"(priority {lv.priority} has damping {lv.damping:g})"
                    )
                return LevelScaling(n, lv.m, task, start, scale), k
    raise ConfigError("resolver.scaling: 'direction' scales the path task's; no task follows it")
