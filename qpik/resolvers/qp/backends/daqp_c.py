"""DAQP as a QP backend through its C API (:mod:`qpik.resolvers.qp.backends.daqp_api`):
one workspace per problem shape, read in place, two C calls a step."""

from __future__ import annotations

import ctypes

import numpy as np

from qpik.resolvers.qp.backends.base import BackendContext, QPBackend
from qpik.resolvers.qp.backends.daqp_api import (
    UPDATE_BOUNDS,
    UPDATE_COST_LINEAR,
    UPDATE_HESSIAN,
    UPDATE_M,
    Workspace,
    available,
)

__all__ = ["DaqpCBackend"]


# What changes every step: the linear cost and the bounds; with equality rows, their A.
_MASK_BOX = UPDATE_COST_LINEAR | UPDATE_BOUNDS
_MASK_EQUALITY = _MASK_BOX | UPDATE_M


class DaqpCBackend(QPBackend):
    """DAQP through its C API: one :class:`Workspace` per problem shape, warm started
    from the previous working set, two C calls a step (about 1.4 us on UR10). Simple
    bounds come first, then the equality rows, then the inequality rows; the active
    bounds are read from DAQP's multipliers.

    Only where :func:`available` holds (DAQP 0.11, self-checked) and no solver options
    are given (the C settings struct is not exposed here); the registry picks the
    ``daqp.Model`` backend otherwise. For the resolver's main shape (its ``n`` joints, no
    inequality rows) the bound buffer is read in place once :meth:`bind` has been called,
    and ``c``, ``H`` and ``A`` are read in place too (re-pointed when the caller passes
    another array); any other shape (collision rows, the direction-scaling variable) is
    copied into its workspace (well under a microsecond at these sizes). Returns a buffer
    the next solve of the same shape overwrites.
    """

    name = "daqp_c"

    def __init__(self, solver: str, options: dict | None, context: BackendContext) -> None:
        super().__init__("daqp", options, context)
        lib = available()
        if lib is None or self.user_options:
            raise RuntimeError("DAQP's C path is not available here (or options were given)")
        self._lib: ctypes.CDLL = lib
        # Per (n, m, p): [workspace, H source, f source, A source, lam of bounds]
        self._slots: dict[tuple[int, int, int], list] = {}
        self._bound: np.ndarray | None = None
        self._last_lam: np.ndarray | None = None

    @property
    def last_active(self) -> int | None:  # type: ignore[override]
        """Active simple bounds at the last solution (from DAQP's multipliers)."""
        lam = self._last_lam
        return None if lam is None else int(np.count_nonzero(lam))

    def workspace(self, n: int, m: int) -> Workspace:
        """A workspace of its own for a caller that writes its problems in place (``n``
        variables, ``m`` equality rows, no inequality rows): the stack's levels."""
        return Workspace(self._lib, n, m)

    def bind(self, data: np.ndarray) -> None:
        if data.dtype != np.float64 or not data.flags.c_contiguous or data.shape[0] != 2:
            raise ValueError("DAQP: the bound buffer must be a C-contiguous (2, k) float64")
        self._bound = data
        for key, slot in self._slots.items():
            self._bind_slot(slot[0], key)

    def _in_place(self, key: tuple[int, int, int]) -> bool:
        n, m, p = key
        bound = self._bound
        return p == 0 and n == self.context.n and bound is not None and bound.shape[1] >= n + m

    def _bind_slot(self, w: Workspace, key: tuple[int, int, int]) -> None:
        bound = self._bound
        if bound is not None and self._in_place(key):
            w.use("blower", bound[0])
            w.use("bupper", bound[1])

    def _slot(self, key: tuple[int, int, int]) -> list:
        w = Workspace(self._lib, *key)
        self._bind_slot(w, key)
        slot = [w, None, None, None, w.lam[: key[0]]]
        self._slots[key] = slot
        return slot

    def solve(self, H, c, A, b, lb, ub, hessian_changed, G=None, h=None):
        n = len(c)
        m = 0 if A is None else len(A)
        p = 0 if G is None else len(G)
        key = (n, m, p)
        slot = self._slots.get(key) or self._slot(key)
        w = slot[0]
        if p or not self._in_place(key):
            ok = self._solve_copied(w, slot, H, c, A, b, lb, ub, hessian_changed, G, h)
        else:
            ok = self._solve_in_place(w, slot, H, c, A, hessian_changed, lb, ub, b)
        if ok:
            self._last_lam = slot[4]
            return w.x
        self._last_lam = None
        return None

    def _solve_in_place(self, w, slot, H, c, A, hessian_changed, lb, ub, b) -> bool:
        m = w.m
        mask = _MASK_EQUALITY if m else _MASK_BOX
        if m and A is not slot[3]:
            slot[3] = self._point(w, "A", A)
        if hessian_changed or slot[1] is None:
            slot[1] = self._point(w, "H", H)
            mask |= UPDATE_HESSIAN
        if c is not slot[2]:
            slot[2] = self._point(w, "f", c)
        if self._bound is None:  # not bound to the resolver's buffer: copy
            w.box[0], w.box[1] = lb, ub
            if m:
                w.eq[:] = b
        return w.solve(mask)

    @staticmethod
    def _solve_copied(w, slot, H, c, A, b, lb, ub, hessian_changed, G, h) -> bool:
        m, p = w.m, w.p
        mask = _MASK_EQUALITY if m + p else _MASK_BOX
        if hessian_changed or slot[1] is None:
            w.H[:] = H
            slot[1] = True
            mask |= UPDATE_HESSIAN
        w.f[:] = c
        w.box[0], w.box[1] = lb, ub
        if m:
            w.A[:m] = A
            w.eq[:] = b
        if p:
            w.A[m:] = G
            w.ineq[1] = h
        return w.solve(mask)

    @staticmethod
    def _point(w: Workspace, name: str, array: np.ndarray):
        """Read ``array`` in place from now on (or a copy of it, if it is not C float64:
        then copied again next time)."""
        if array.dtype == np.float64 and array.flags.c_contiguous:
            w.use(name, array)
            return array
        getattr(w, name)[:] = array
        w.use(name, getattr(w, name))
        return None
