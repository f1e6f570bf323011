"""The stack's setup kernel: each of its three paths (Cholesky on the rows, Cholesky on
every free direction, the SVD near a rank loss) against the SVD recursion in numpy."""

from __future__ import annotations

import numpy as np
import pytest

from qpik.stack._kernels import FAST_SIGMA, stack_setup, work_size
from qpik.stack._level_qp import advance

RCOND = 1e-10
MU = 1.0


def _reference(A, b, starts, lam2, free):
    """The recursion of :mod:`qpik.stack.resolver` on an orthonormal basis ``Z`` and numpy's
    SVD: per level (H, P_N, rank), and the closed form."""
    n = A.shape[1]
    Z = np.eye(n)[:, free]
    E = [np.eye(n)[i] for i in range(n) if not free[i]]
    cf = np.zeros(n)
    out = []
    for k in range(len(starts) - 1):
        if Z.shape[1] == 0:
            break
        Ak, bk = A[starts[k] : starts[k + 1]], b[starts[k] : starts[k + 1]]
        U, sv, Vt = np.linalg.svd(Ak @ Z)
        r = int(np.count_nonzero(sv > RCOND * np.linalg.norm(Ak)))
        V = Vt.T
        R, N = Z @ V[:, :r], Z @ V[:, r:]
        cf = cf + R @ ((sv[:r] / (sv[:r] ** 2 + lam2[k])) * (U[:, :r].T @ (bk - Ak @ cf)))
        EtE = np.array(E).T @ np.array(E) if E else np.zeros((n, n))
        mu = lam2[k] if lam2[k] > 0 else MU  # (a damped level: lambda^2 on every direction)
        H = Ak.T @ Ak + lam2[k] * R @ R.T + mu * N @ N.T + EtE
        out.append((H, N @ N.T, r))
        E += list(R.T)
        Z = N
    return out, cf


def _setup(A, b, starts, lam2, free, cf_only=False):
    n, L = A.shape[1], len(starts) - 1
    E = np.zeros((n, n))
    frozen = np.flatnonzero(~free)
    E[: len(frozen)] = np.eye(n)[frozen]
    mats, counts = np.zeros((3, L, n, n)), np.zeros((3, L), dtype=np.int64)
    g, cf = np.zeros((L, n)), np.zeros(n)
    count = stack_setup(
        A,
        b,
        np.asarray(starts),
        np.asarray(lam2, dtype=float),
        MU,
        RCOND,
        np.diag(free.astype(float)),
        int(free.sum()),
        E,
        len(frozen),
        cf,
        mats,
        g,
        counts,
        np.full(work_size(len(A), n), np.nan),  # scratch: nothing read before written
        cf_only,
    )
    return count, mats[0], mats[1], counts[0], cf


def _rows(rng, n, sizes, rank_loss=False):
    A = rng.normal(size=(sum(sizes), n))
    if rank_loss:  # the second level's last row repeats its first: rank m - 1
        s = sizes[0]
        A[s + sizes[1] - 1] = A[s]
    return A, rng.normal(size=len(A)), np.cumsum([0, *sizes])


@pytest.mark.parametrize(
    "n, sizes, lam2, frozen, rank_loss",
    [
        (7, [3, 3, 7], [0.0, 0.0, 0.0], [], False),  # rows, rows, every free direction
        (7, [3, 3, 7], [0.01, 0.04, 0.09], [], False),  # ... each level damped
        (12, [12, 12], [0.0, 0.0], [], False),  # a square first level takes all
        (12, [6, 6, 12], [1e-4, 0.0, 0.0], [2, 9], False),  # with frozen joints
        (7, [2, 3, 7], [0.0, 0.0, 0.0], [], True),  # a rank loss: the SVD decides
    ],
)
def test_every_path_gives_the_svd_recursion(rng, n, sizes, lam2, frozen, rank_loss):
    """H, P_N, the ranks and the closed form of each level equal the SVD recursion on a
    basis (1e-10 relative), whichever path the kernel takes."""
    free = np.ones(n, dtype=bool)
    free[frozen] = False
    for _ in range(5):
        A, b, starts = _rows(rng, n, sizes, rank_loss)
        count, H, PN, ranks, cf = _setup(A, b, starts, lam2, free)
        ref, ref_cf = _reference(A, b, starts, lam2, free)
        assert count == len(ref)
        for k, (Hk, PNk, r) in enumerate(ref):
            assert ranks[k] == r
            scale = np.linalg.norm(Hk)
            np.testing.assert_allclose(H[k], Hk, atol=1e-10 * scale)
            np.testing.assert_allclose(PN[k], PNk, atol=1e-10)
        np.testing.assert_allclose(cf, ref_cf, atol=1e-10 * np.linalg.norm(ref_cf))


@pytest.mark.parametrize(
    "n, sizes, lam2, frozen, rank_loss",
    [
        (6, [6], [0.0], [], False),  # J^-1 (Eq. 4): the square level's LU
        (7, [6], [0.0], [], False),  # pinv (Eq. 7): the rows' Cholesky
        (7, [6], [0.0025], [], False),  # dls (Eq. 15)
        (7, [6, 7], [0.0, 0.0], [], False),  # Eq. 6: a gradient on what is left
        (12, [6, 6, 12], [1e-4, 0.0, 0.0], [2, 9], False),  # frozen joints
        (7, [2, 3], [0.0, 0.0], [], True),  # the last level's rank lost: its SVD
    ],
)
def test_the_closed_form_alone_is_the_whole_set_ups_to_the_bit(
    rng, n, sizes, lam2, frozen, rank_loss
):
    """``cf_only`` (the closed form's figures alone, no QP matrix on the last level): the
    closed form, the count and every level's rank those of the whole set-up, to the
    bit."""
    free = np.ones(n, dtype=bool)
    free[frozen] = False
    for _ in range(5):
        A, b, starts = _rows(rng, n, sizes, rank_loss)
        count, _, _, ranks, cf = _setup(A, b, starts, lam2, free)
        alone = _setup(A, b, starts, lam2, free, cf_only=True)
        assert alone[0] == count and np.array_equal(alone[3], ranks)
        assert np.array_equal(alone[4], cf) and np.all(np.isfinite(cf))


def test_an_ill_conditioned_level_keeps_its_rank_and_the_svds_figures(rng):
    """A level whose smallest singular value is below FAST_SIGMA ||A||_F (the SVD path)
    but above rcond keeps its full rank and the SVD recursion's figures."""
    n = 7
    U, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    V, _ = np.linalg.qr(rng.normal(size=(n, 3)))
    A = U @ np.diag([1.0, 0.5, 0.1 * FAST_SIGMA]) @ V.T
    b = rng.normal(size=3)
    free = np.ones(n, dtype=bool)
    count, H, PN, ranks, cf = _setup(A, b, [0, 3], [0.0], free)
    ((Hk, PNk, r),), ref_cf = _reference(A, b, [0, 3], [0.0], free)
    assert (count, ranks[0], r) == (1, 3, 3)
    np.testing.assert_allclose(H[0], Hk, atol=1e-12)
    np.testing.assert_allclose(PN[0], PNk, atol=1e-12)
    np.testing.assert_allclose(cf, ref_cf, atol=1e-9 * np.linalg.norm(ref_cf))


def test_advance_clips_and_refuses_a_non_finite_step():
    """x <- clip(x + step, lb, ub); a NaN step leaves x as it was and returns False."""
    x = np.array([0.0, 0.5, -0.5])
    lb, ub = np.full(3, -1.0), np.full(3, 1.0)
    assert advance(x, np.array([0.2, 0.7, -0.2]), lb, ub)
    np.testing.assert_array_equal(x, [0.2, 1.0, -0.7])
    assert not advance(x, np.array([0.0, np.nan, 0.0]), lb, ub)
    np.testing.assert_array_equal(x, [0.2, 1.0, -0.7])


def test_a_square_level_is_solved_to_its_condition_number_not_its_square(rng):
    """An undamped square level with every joint free (the UR10's tool, the ``inverse``
    resolver's Eq. 4 as a stack) is ``A^-1 b`` by LU on ``A`` itself: at a condition
    number just inside the Cholesky path (sigma_min = 2 FAST_SIGMA ||A||_F) its closed
    form meets LAPACK's ``dgesv`` to 10 cond(A) eps, where a solve through ``A^T A``
    is off by up to cond(A)^2 eps."""
    n = 6
    worst = 0.0
    for _ in range(20):
        U, _ = np.linalg.qr(rng.normal(size=(n, n)))
        V, _ = np.linalg.qr(rng.normal(size=(n, n)))
        s = np.array([1.0, 0.8, 0.5, 0.3, 0.1, 0.0])
        s[-1] = 2.0 * FAST_SIGMA * np.linalg.norm(s[:-1])  # (about: ||A||_F grows by it)
        A = U @ np.diag(s) @ V.T
        b = rng.normal(size=n)
        count, _, _, ranks, cf = _setup(A, b, [0, n], [0.0], np.ones(n, dtype=bool))
        assert (count, ranks[0]) == (1, n)
        x = np.linalg.solve(A, b)
        worst = max(worst, np.linalg.norm(cf - x) / np.linalg.norm(x))
    cond = s[0] / s[-1]
    assert worst <= 10 * cond * np.finfo(float).eps
