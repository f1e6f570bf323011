"""The strict QP's control step in one compiled call, where nothing else is asked of it.

The default QP (``resolver: qp``, DAQP, strict, no damping, no nullspace objective, no
collision rows, no direction scaling, no acceleration limits) spends most of its step
between DAQP's two C calls and around them: the box kernel, the equality's right-hand
side, the two calls through ctypes, the clip kernel, each one dispatch from Python.
:func:`~qpik.resolvers.qp._kernels.strict_qp_step` makes them one call, DAQP's functions
called through their addresses (:func:`~qpik.resolvers.qp.backends._daqp_call.daqp_solve_at`,
as the stack's levels call them). It works on the very workspace and buffers the Python
path set up, so both give the same command to the last bit; a step it cannot finish (the
strict task infeasible in the box, a non-finite solution) goes the Python way, with its
relaxation and failure policy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from qpik._jit import JIT_ENABLED, compiled_for
from qpik.laws import Problem
from qpik.resolvers.qp._kernels import strict_qp_step
from qpik.resolvers.qp.backends.daqp_c import UPDATE_BOUNDS, UPDATE_COST_LINEAR, UPDATE_M

if TYPE_CHECKING:
    from qpik.resolvers.qp.resolver import QPResolver

__all__ = ["StrictStep"]

#: What changes each step: the bounds, the equality rows' J and right-hand side (the cost
#: ``1/2 ||x||^2`` never does).
_MASK = UPDATE_COST_LINEAR | UPDATE_BOUNDS | UPDATE_M


class StrictStep:
    """The compiled step of ``resolver`` (see the module docstring). Built with the
    resolver, it compiles (or loads) its kernel on a scratch DAQP workspace of the same
    shape, so that no control step pays for it; it takes over from the second step, once
    the Python path has set the resolver's workspace up on the law's Jacobian buffer."""

    def __init__(self, resolver: QPResolver) -> None:
        self.resolver = resolver
        self.J: np.ndarray | None = None  # the Jacobian buffer the workspace reads
        self._args: tuple = ()
        self._lam: np.ndarray | None = None
        n, m = resolver.n, resolver.m
        scratch = np.zeros((2, n + m))  # as the box's buffer: [lower; upper] of x, then rows
        scratch[0, :n], scratch[1, :n] = -1.0, 1.0
        w = resolver.backend.workspace(n, m)  # type: ignore[attr-defined]
        w.use("blower", scratch[0])
        w.use("bupper", scratch[1])
        w.A[:] = np.eye(m, n)
        w.solve(0)  # DAQP's set-up, on a feasible problem
        q = np.zeros(n)
        box = resolver.box
        self._warm = (w, scratch)  # (kept alive: the kernel was handed their addresses)
        compiled_for(
            strict_qp_step,
            q,
            box._q_lohi,
            box._floor,
            box._ceil,
            box._inv_dt,
            scratch[:, :n],
            np.zeros(m),
            scratch[:, n:],
            w.addresses(),
            _MASK,
            w.x,
            np.zeros(n),
        )

    @staticmethod
    def applies(resolver: QPResolver) -> bool:
        """Whether the resolver's step is the plain strict one this call makes."""
        return (
            JIT_ENABLED
            and resolver._strict
            and resolver.objective is None
            and resolver.collision is None
            and resolver.scaling == "none"
            and resolver.box.a_step is None
            and resolver.backend.name == "daqp_c"
        )

    def _arm(self, problem: Problem, q: np.ndarray) -> bool:
        """Take the workspace the Python path solved ``problem`` on, if it reads
        ``problem.J``, the box and the right-hand side in place (no call is made here)."""
        r = self.resolver
        backend = r.backend
        slot = backend._slots.get((r.n, problem.J.shape[0], 0))  # type: ignore[attr-defined]
        if slot is None or slot[3] is not problem.J or backend._bound is not r.box.data:  # type: ignore[attr-defined]
            return False
        box, workspace = r.box, slot[0]
        if not workspace._ready:  # its set-up has not succeeded yet: the Python path again
            return False
        self._args = (
            box._q_lohi,
            box._floor,
            box._ceil,
            box._inv_dt,
            box._box,
            problem.v,
            box.rhs,
            workspace.addresses(),
            _MASK,
            workspace.x,
            r._qd,
        )
        self._lam = slot[4]
        self._call = compiled_for(strict_qp_step, q, *self._args)  # (compiled already)
        self.J = problem.J
        return True

    def step(self, problem: Problem, q: np.ndarray) -> bool:
        """The step at joints ``q`` into the resolver's command buffer; False where it
        could not (the Python path not yet run on this Jacobian, or no finite optimum)."""
        if (problem.J is not self.J or problem.v is not self._args[5]) and not self._arm(
            problem, q
        ):
            return False
        code = self._call(q, *self._args)
        if code < 0:
            return False
        r = self.resolver
        r.box.recovering = code == 1
        r._solved, r._relaxed, r._scaled = True, False, False
        r.backend._last_lam = self._lam  # type: ignore[attr-defined]
        return True
