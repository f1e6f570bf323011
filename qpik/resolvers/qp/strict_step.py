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
from qpik.resolvers.qp.backends.daqp_api import UPDATE_BOUNDS, UPDATE_COST_LINEAR, UPDATE_M
from qpik.resolvers.qp.backends.daqp_c import DaqpCBackend

if TYPE_CHECKING:
    from qpik.resolvers.qp.bounds import JointBox
    from qpik.resolvers.qp.resolver import QPResolver

__all__ = ["StrictStep"]

#: What changes each step: the bounds, the equality rows' J and right-hand side (the cost
#: ``1/2 ||x||^2`` never does).
_MASK = UPDATE_COST_LINEAR | UPDATE_BOUNDS | UPDATE_M


class StrictStep:
    """The compiled step of a plain strict QP resolver (see the module docstring) on its
    DAQP ``backend``, joint ``box`` (``m`` equality rows) and command buffer ``out``.
    Built with the resolver, it compiles (or loads) its kernel on a scratch DAQP workspace
    of the same shape, so that no control step pays for it; it takes over from the second
    step, once the Python path has set the backend's workspace up on the law's Jacobian
    buffer (:meth:`~qpik.resolvers.qp.backends.daqp_c.DaqpCBackend.in_place`)."""

    def __init__(self, backend: DaqpCBackend, box: JointBox, m: int, out: np.ndarray) -> None:
        self.backend, self.box, self.out = backend, box, out
        self.J: np.ndarray | None = None  # the Jacobian buffer the workspace reads
        self._args: tuple = ()
        self._lam = np.zeros(0)  # the workspace's bound multipliers
        n = len(out)
        scratch = np.zeros((2, n + m))  # as the box's buffer: [lower; upper] of x, then rows
        scratch[0, :n], scratch[1, :n] = -1.0, 1.0
        w = backend.workspace(n, m)
        w.use("blower", scratch[0])
        w.use("bupper", scratch[1])
        w.A[:] = np.eye(m, n)
        w.solve(0)  # DAQP's set-up, on a feasible problem
        self._warm = (w, scratch)  # (kept alive: the kernel was handed their addresses)
        q_lohi, floor, ceil, inv_dt, _ = box.kernel_args
        args = (q_lohi, floor, ceil, inv_dt, scratch[:, :n], np.zeros(m), scratch[:, n:])
        compiled_for(strict_qp_step, np.zeros(n), *args, w.addresses(), _MASK, w.x, np.zeros(n))

    @classmethod
    def of(cls, resolver: QPResolver, out: np.ndarray) -> StrictStep | None:
        """The compiled step of ``resolver`` (writing its command into ``out``), where its
        step is the plain strict one this call makes: DAQP's C path, no damping,
        objective, collision rows, scaling or acceleration limits; else None."""
        backend = resolver.backend
        plain = (
            JIT_ENABLED
            and resolver.damping == 0.0
            and resolver.objective is None
            and resolver.collision is None
            and resolver.scaling == "none"
            and resolver.box.a_step is None
        )
        if not plain or not isinstance(backend, DaqpCBackend):
            return None
        return cls(backend, resolver.box, resolver.m, out)

    def _arm(self, problem: Problem, q: np.ndarray) -> bool:
        """Take the workspace the Python path solved ``problem`` on, if it reads
        ``problem.J``, the box and the right-hand side in place (no call is made here)."""
        box = self.box
        found = self.backend.in_place(problem.J, box.data)
        if found is None:  # not set up on this J yet: the Python path again
            return False
        workspace, self._lam = found
        self._args = (
            *box.kernel_args,
            problem.v,
            box.rhs,
            workspace.addresses(),
            _MASK,
            workspace.x,
            self.out,
        )
        self._call = compiled_for(strict_qp_step, q, *self._args)  # (compiled already)
        self.J = problem.J
        return True

    def step(self, problem: Problem, q: np.ndarray) -> bool:
        """The step at joints ``q`` into the command buffer; False where it could not (the
        Python path not yet run on this Jacobian, or no finite optimum)."""
        if (problem.J is not self.J or problem.v is not self._args[5]) and not self._arm(
            problem, q
        ):
            return False
        code = self._call(q, *self._args)
        if code < 0:
            return False
        self.box.recovering = code == 1
        self.backend.solved_in_place(self._lam)
        return True
