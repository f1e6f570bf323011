"""The kernels' small dense linear algebra (qpik._linalg) against numpy: products, the
Gram matrix (bit for bit the product it halves), Cholesky, triangular and LU solves, and
the rank proof's bound on the smallest eigenvalue."""

from __future__ import annotations

import numpy as np
import pytest

from qpik._linalg import abt_into, atb_into, cholesky, gram_into, lu_solve, solve, well_conditioned

RNG = np.random.default_rng(38)


@pytest.mark.parametrize("shape", [(6, 6), (6, 7), (3, 12), (1, 4)])
def test_gram_is_the_product_it_halves_to_the_bit(shape):
    """``gram_into(A)`` is ``abt_into(A, A)`` to the last bit (so a path may take either),
    exactly symmetric, and ``A A^T`` to rounding."""
    A = RNG.standard_normal(shape)
    G, P = np.full((shape[0],) * 2, np.nan), np.full((shape[0],) * 2, np.nan)
    gram_into(A, G)
    abt_into(A, A, P)
    assert np.array_equal(G, P)
    assert np.array_equal(G, G.T)
    np.testing.assert_allclose(G, A @ A.T, rtol=1e-13, atol=1e-13)
    out = np.zeros((shape[1], shape[1]))
    atb_into(A, A, out)
    np.testing.assert_allclose(out, A.T @ A, rtol=1e-13, atol=1e-13)


def test_factors_and_solves_against_numpy():
    """Cholesky (``L L^T = G``, refused where G is not positive definite), the solve
    through it, and the LU solve with pivoting (a zero first pivot: the rows swapped)."""
    A = RNG.standard_normal((6, 6))
    G = A @ A.T + 1e-3 * np.eye(6)
    L = np.zeros((6, 6))
    assert cholesky(G, L)
    np.testing.assert_allclose(L @ L.T, G, rtol=1e-12, atol=1e-12)
    assert np.array_equal(L, np.tril(L))
    y = RNG.standard_normal(6)
    x = y.copy()
    solve(L, x)
    np.testing.assert_allclose(G @ x, y, rtol=1e-9, atol=1e-9)
    assert not cholesky(-G, L)
    A[0, 0] = 0.0
    x = y.copy()
    assert lu_solve(A, np.zeros((6, 6)), x)
    np.testing.assert_allclose(x, np.linalg.solve(A, y), rtol=1e-10, atol=1e-12)
    assert not lu_solve(np.zeros((6, 6)), np.zeros((6, 6)), y.copy())


@pytest.mark.parametrize("sigma_min", [1e-1, 1e-3, 1e-6])
def test_the_rank_proof_never_claims_more_than_is_true(sigma_min):
    """``well_conditioned(G, floor2)`` says True only where ``lambda_min(G) > floor2``
    (its bound ``1 / ||L^-1||_F^2`` is a lower one), and says it for a floor well below
    ``lambda_min`` (the bound is within the size of G of the truth)."""
    U, _ = np.linalg.qr(RNG.standard_normal((6, 6)))
    s = np.array([1.0, 0.8, 0.5, 0.3, 0.2, sigma_min])
    G = (U * s**2) @ U.T
    lam = np.linalg.eigvalsh(G)[0]
    L, x = np.zeros((6, 6)), np.zeros(6)
    assert not well_conditioned(G, L, lam * 1.0001, x)
    assert well_conditioned(G, L, lam / 7.0, x)
