"""DAQP through its C API (qpik.resolvers.qp.backends.daqp_c) against the daqp.Model wrapper: the
same solutions and active sets, in-place reads, infeasible steps and recovery."""

from __future__ import annotations

import numpy as np
import pytest

from qpik.resolvers.qp.backends import daqp_c
from qpik.resolvers.qp.backends.registry import DaqpBackend

N, M = 7, 6


def _pair():
    return DaqpBackend(), DaqpBackend(c_api=False)


def test_the_c_path_is_available_with_the_pinned_daqp():
    """With the daqp the project pins (0.11), the C path passes its self-check and is the
    default; the benchmark's DAQP numbers are this path's."""
    assert daqp_c.available() is not None
    fast, wrapped = _pair()
    assert fast.path == "c-api" and wrapped.path == "daqp.Model"
    assert DaqpBackend(options={"primal_tol": 1e-7}).path == "daqp.Model"  # settings: wrapper


def test_equality_task_with_box_matches_the_wrapper(rng):
    """min 1/2 |x - x0|^2 s.t. A x = b, lb <= x <= ub over 50 changing problems, A and the
    box read in place from the same buffers: the same x and number of active bounds as
    daqp.Model, and some steps with active bounds."""
    fast, wrapped = _pair()
    box, lb, ub = fast.bound_buffers(N, M)
    A, b, f, eye = np.empty((M, N)), np.empty(M), np.empty(N), np.eye(N)
    active = 0
    for _ in range(50):
        A[:] = rng.normal(size=(M, N))
        b[:] = A @ rng.uniform(-0.5, 0.5, N)
        f[:] = rng.normal(size=N)
        box[0], box[1] = -0.6, 0.6
        x = fast.solve(eye, f, A, b, lb, ub)
        y = wrapped.solve(eye, f, A, b, lb.copy(), ub.copy())
        assert x is not None and y is not None
        np.testing.assert_allclose(x, y, atol=1e-12)
        np.testing.assert_allclose(A @ x, b, atol=1e-12)
        assert fast.last_active == wrapped.last_active
        active += fast.last_active
    assert active > 0


def test_changing_hessian_without_equalities_matches_the_wrapper(rng):
    """Box-constrained least squares (a new H each call, as the DLS twin passes it): the
    Hessian is refactored each time and the solutions agree."""
    fast, wrapped = _pair()
    for _ in range(30):
        J = rng.normal(size=(M, N))
        H = J.T @ J + 0.05 * np.eye(N)
        c = -(J.T @ rng.normal(size=M))
        lb, ub = np.full(N, -0.3), np.full(N, 0.3)
        x = fast.solve(H, c, None, None, lb, ub)
        y = wrapped.solve(H, c, None, None, lb, ub)
        np.testing.assert_allclose(x, y, atol=1e-10)
        assert fast.last_active == wrapped.last_active


def test_an_empty_box_is_no_solution_and_the_next_step_recovers(rng):
    """lb > ub: None (the resolver's failure policy takes over), at set-up and after it;
    a feasible problem afterwards is solved again."""
    fast = DaqpBackend()
    eye, f = np.eye(N), np.zeros(N)
    A = rng.normal(size=(M, N))
    b = A @ rng.uniform(-0.1, 0.1, N)
    empty_lb, empty_ub = np.full(N, 0.2), np.full(N, -0.2)
    assert fast.solve(eye, f, A, b, empty_lb, empty_ub) is None  # the very first call
    assert fast.last_active is None
    lb, ub = np.full(N, -1.0), np.full(N, 1.0)
    x = fast.solve(eye, f, A, b, lb, ub)
    assert x is not None
    np.testing.assert_allclose(A @ x, b, atol=1e-12)
    assert fast.solve(eye, f, A, b, empty_lb, empty_ub) is None  # after set-up
    np.testing.assert_allclose(fast.solve(eye, f, A, b, lb, ub), x, atol=1e-14)


@pytest.mark.parametrize("bad", ["A", "f"])
def test_non_contiguous_inputs_are_copied_not_misread(rng, bad):
    """A or c given as a strided view (not readable in place) is copied: same solution."""
    fast, wrapped = _pair()
    A = rng.normal(size=(M, 2 * N))[:, ::2]  # strided view
    f = rng.normal(size=2 * N)[::2]
    b = np.ascontiguousarray(A) @ rng.uniform(-0.2, 0.2, N)
    if bad == "A":
        f = np.ascontiguousarray(f)
    else:
        A = np.ascontiguousarray(A)
    lb, ub = np.full(N, -0.5), np.full(N, 0.5)
    for _ in range(2):
        x = fast.solve(np.eye(N), f, A, b, lb, ub)
        y = wrapped.solve(np.eye(N), np.ascontiguousarray(f), np.ascontiguousarray(A), b, lb, ub)
        np.testing.assert_allclose(x, y, atol=1e-12)
        A *= 1.1  # changes in place are seen by the next solve
