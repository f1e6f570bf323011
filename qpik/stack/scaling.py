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

with ``r = b_k - A_k x``, ``W = 1e4`` and ``delta = 1e-2`` (DirectionScaling's): alpha as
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
        self._rows = np.arange(6) if task.law.rows is None else np.asarray(task.law.rows)
        self._span = slice(start, start + task.m)
        self._scale = np.asarray(scale, dtype=float)
        #: The scaled QP, the one task's (the level's rows with those locked above it).
        self._qp = DirectionScaling(n, rows, locked=n - rows)
        #: The path task's feedforward on the level's rows (zero on the other tasks').
        self.feedforward = self._qp.feedforward
        self._twist_rows = np.zeros(task.m)
        self._r = np.zeros(rows)  # the level's residual b_k - A_k x
        self._lb, self._ub = np.zeros(n), np.zeros(n)  # the box on the step from x

    @property
    def alpha(self) -> float:
        """The last step's alpha (1: the feedforward whole)."""
        return self._qp.alpha

    def take(self, sample: Sample | Target) -> None:
        """The step's feedforward: the path sample's twist on the task's rows, scaled (alpha
        1 until the level's solve scales it)."""
        self._qp.alpha = 1.0
        np.take(sample.twist, self._rows, out=self._twist_rows)
        np.multiply(self._twist_rows, self._scale, out=self.feedforward[self._span])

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
        np.subtract(bk, Ak @ x, out=self._r)
        np.subtract(lb, x, out=self._lb)
        np.subtract(ub, x, out=self._ub)
        d = self._qp.solve(backend, Ak, self._r, None, self._lb, self._ub, G, h, E[:locked])
        if d is None:
            self._qp.alpha = 0.0
        return d


def level_scaling(
    scaling: str, backend: QPBackend | None, levels: Sequence[Level], n: int
) -> tuple[LevelScaling | None, int]:
    """The stack's :class:`LevelScaling` and the index of its level (None, -1 for
    ``scaling: none``); ``backend`` is the QP's (None: a closed form).

    Raises:
        ConfigError: ``direction`` on a closed form, with mink, or on a damped level, or
            not one frame task on the path.
    """
    if scaling == "none":
        return None, -1
    if scaling != "direction":
        raise ConfigError(f"resolver.scaling: 'none' or 'direction', got {scaling!r}")
    if backend is None:
        raise ConfigError("resolver.scaling: 'direction' is the QP's; use resolver.name: qp")
    if backend.name == "mink":
        raise ConfigError(
            "resolver.scaling: 'direction' adds a variable mink's displacement does not "
            "have; use backend 'auto', 'direct' or 'qpsolvers'"
        )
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
