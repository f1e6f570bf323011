"""The derivative of a serial hinge chain's geometric Jacobian, dJ/dq, from J alone: what
the manipulability objective's gradient (Eq. 10) reads (:class:`~qpik.model.objectives.Manipulability`;
:attr:`~qpik.model.robot.Robot.serial_hinges` says where it applies)."""

from __future__ import annotations

import numpy as np

from qpik.model._kernels import jacobian_derivative_inner as _jacobian_derivative_inner

__all__ = ["jacobian_derivative", "jacobian_derivative_inner"]


def jacobian_derivative(J: np.ndarray) -> np.ndarray:
    """``H[i] = dJ / dq_i`` (n x 6 x n) of a serial hinge chain, from J alone.

    With ``J_j = [J_v,j; z_j]``: for ``i <= j``, ``dJ_j/dq_i = [z_i x J_v,j; z_i x z_j]``;
    for ``i > j``, ``dJ_j/dq_i = [z_j x J_v,i; 0]`` (the point moves, the axis does not).
    """
    n = J.shape[1]
    Jv, z = J[:3].T, J[3:].T  # (n, 3)
    before = np.cross(z[:, None, :], Jv[None, :, :])  # [i, j] = z_i x Jv_j
    turn = np.cross(z[:, None, :], z[None, :, :])  # [i, j] = z_i x z_j
    after = np.cross(z[None, :, :], Jv[:, None, :])  # [i, j] = z_j x Jv_i
    upper = np.triu(np.ones((n, n), dtype=bool))[:, :, None]  # j >= i
    H = np.empty((n, 6, n))
    H[:, :3, :] = np.where(upper, before, after).transpose(0, 2, 1)
    H[:, 3:, :] = np.where(upper, turn, 0.0).transpose(0, 2, 1)
    return H


def jacobian_derivative_inner(J: np.ndarray, A: np.ndarray) -> np.ndarray:
    """``g_i = <A, dJ/dq_i>`` (sum of elementwise products) for all i, in O(n).

    The same formulas as :func:`jacobian_derivative`, contracted with ``A`` through
    scalar triple products: ``g_i = z_i . sum_{j >= i} (J_v,j x A_v,j + z_j x A_w,j)
    + J_v,i . sum_{j < i} (A_v,j x z_j)`` (one compiled call,
    :func:`qpik.model._kernels.jacobian_derivative_inner`).
    """
    g = np.empty(J.shape[1])
    _jacobian_derivative_inner(np.ascontiguousarray(J), np.ascontiguousarray(A), g)
    return g
