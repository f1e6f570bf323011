"""Direction scaling (``scaling = "direction"``, strict form only; Drake's
DifferentialInverseKinematics keeps the commanded direction the same way): one more
variable ``alpha`` in ``[0, 1]`` scales the law's feedforward ``v_ff`` (the reference
twist on the path task's rows, :mod:`qpik.stack.scaling`) and leaves its feedback
``v_fb = v - v_ff`` whole,

    min 1/2 ||x - q0_dot||^2 + 1/2 delta alpha^2 - W alpha
    s.t. J x - alpha v_ff = v_fb,   the bounds,   0 <= alpha <= 1,

with ``W = 1e4`` and ``delta = 1e-2``: alpha as large as the bounds allow, then the
smallest command. Where ``alpha = 1`` is feasible this is the strict QP above (the same
minimiser); where the limits bind, the arm keeps the path and slows along it instead of
leaving it. The stack's ``last_alpha`` is the step's alpha (``reference.timing:
adaptive`` advances the reference's clock by it). Where even ``alpha = 0`` is infeasible
(the feedback alone is out of reach) the step falls back to the strict solve above and
reports alpha 0.
"""

from __future__ import annotations

import numpy as np

from qpik.resolvers.qp.backends import QPBackend

__all__ = ["DirectionScaling"]


class DirectionScaling:
    """The direction-scaled QP over ``z = [x; alpha]`` (module docstring), its buffers
    allocated once. A stack's level takes it too (:mod:`qpik.stack.scaling`): its step
    from the solution so far, with the rows the levels above locked.

    Args:
        n: Joints. m: Task rows. locked: Locked rows it may be given beside them (a
            stack level's; none for the one task's QP).
    """

    #: The weight W of -alpha and the curvature delta of alpha^2. (delta was 1e-6: that
    #: Hessian's 1e-6 eigenvalue made DAQP's dual, ``A H^-1 A^T``, so ill-conditioned that
    #: it called a feasible step with a fast feedforward infeasible, and the arm left the
    #: path's direction at its velocity limits. With W >> delta the minimiser is the same:
    #: alpha = 1 where it fits, else the largest the bounds allow.)
    weight = 1e4
    curvature = 1e-2

    def __init__(self, n: int, m: int, locked: int = 0) -> None:
        self.n = n
        #: The law's feedforward v_ff (m,) [m/s, rad/s], written before each solve.
        self.feedforward = np.zeros(m)
        self.alpha = 1.0  # the last solve's feedforward scale
        self._Hz = np.eye(n + 1)
        self._Hz[n, n] = self.curvature
        self._cz = np.zeros(n + 1)
        self._cz[n] = -self.weight
        self._Az = np.zeros((locked + m, n + 1))  # [E; J] and the feedforward column
        self._bz = np.zeros(locked + m)
        self._lbz, self._ubz = np.zeros(n + 1), np.ones(n + 1)
        self._Gz = np.zeros((0, n + 1))

    def solve(
        self,
        backend: QPBackend,
        J: np.ndarray,
        v: np.ndarray,
        q0: np.ndarray | None,
        lb: np.ndarray,
        ub: np.ndarray,
        G: np.ndarray | None = None,
        h: np.ndarray | None = None,
        E: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """The step's ``x`` [rad/s] (a view; alpha in :attr:`alpha`), or None when even
        alpha = 0 is infeasible. ``q0``: the objective's velocity (None: none); ``G``,
        ``h``: the collision rows of this step (None: none); ``E``: rows held at zero
        (a stack level's locked rows; None: none)."""
        n = self.n
        r = 0 if E is None else len(E)
        Az, bz, ff = self._Az[: r + len(v)], self._bz[: r + len(v)], self.feedforward
        if E is not None:
            Az[:r, :n], Az[:r, n], bz[:r] = E, 0.0, 0.0
        Az[r:, :n] = J
        np.negative(ff, out=Az[r:, n])
        np.subtract(v, ff, out=bz[r:])
        self._lbz[:n], self._ubz[:n] = lb, ub
        cz = self._cz
        if q0 is not None:
            np.negative(q0, out=cz[:n])
        Gz = None
        if G is not None:
            count = len(G)
            if len(self._Gz) < count:
                self._Gz = np.zeros((count, n + 1))
            Gz = self._Gz[:count]
            Gz[:, :n] = G
        z = backend.solve(self._Hz, cz, Az, bz, self._lbz, self._ubz, False, Gz, h)
        if z is None:
            return None
        self.alpha = float(min(max(z[n], 0.0), 1.0))
        return z[:n]
