"""DAQP through its C API (qpik.resolvers.qp.backends.daqp_c) against the daqp.Model wrapper: the
same solutions and active sets, in-place reads, infeasible steps and recovery."""

from __future__ import annotations

import numpy as np
import pytest

from qpik.resolvers.qp.backends import BackendContext, daqp_c, make_backend
from qpik.resolvers.qp.backends.daqp import DaqpModelBackend
from qpik.resolvers.qp.backends.daqp_c import DaqpCBackend

N, M = 7, 6
CONTEXT = BackendContext(N, M, 0.01)


def _pair():
    return DaqpCBackend("daqp", None, CONTEXT), DaqpModelBackend("daqp", None, CONTEXT)


def test_the_c_path_is_available_with_the_pinned_daqp():
    """With the daqp the project pins (0.11), the C path passes its self-check and is the
    default direct backend; with solver options the registry picks daqp.Model."""
    assert daqp_c.available() is not None
    assert make_backend("daqp", "auto", None, CONTEXT).name == "daqp_c"
    assert make_backend("daqp", "direct", {"primal_tol": 1e-7}, CONTEXT).name == "daqp"


def test_equality_task_with_box_matches_the_wrapper(rng):
    """min 1/2 |x - x0|^2 s.t. A x = b, lb <= x <= ub over 50 changing problems, A and the
    box read in place from the same buffers: the same x and number of active bounds as
    daqp.Model, and some steps with active bounds."""
    fast, wrapped = _pair()
    data = np.zeros((2, N + M))  # the resolver's bound buffer, bound to the C path
    fast.bind(data)
    lb, ub, rhs = data[0, :N], data[1, :N], data[:, N:]
    A, f, eye = np.empty((M, N)), np.empty(N), np.eye(N)
    active = 0
    for _ in range(50):
        A[:] = rng.normal(size=(M, N))
        rhs[:] = A @ rng.uniform(-0.5, 0.5, N)
        b = rhs[0]
        f[:] = rng.normal(size=N)
        lb[:], ub[:] = -0.6, 0.6
        x = fast.solve(eye, f, A, b, lb, ub, False)
        y = wrapped.solve(eye, f, A, b.copy(), lb.copy(), ub.copy(), False)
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
        x = fast.solve(H, c, None, None, lb, ub, True)
        y = wrapped.solve(H, c, None, None, lb, ub, True)
        np.testing.assert_allclose(x, y, atol=1e-10)
        assert fast.last_active == wrapped.last_active


def test_an_empty_box_is_no_solution_and_the_next_step_recovers(rng):
    """lb > ub: None (the resolver's failure policy takes over), at set-up and after it;
    a feasible problem afterwards is solved again."""
    fast = DaqpCBackend("daqp", None, CONTEXT)
    eye, f = np.eye(N), np.zeros(N)
    A = rng.normal(size=(M, N))
    b = A @ rng.uniform(-0.1, 0.1, N)
    empty_lb, empty_ub = np.full(N, 0.2), np.full(N, -0.2)
    assert fast.solve(eye, f, A, b, empty_lb, empty_ub, False) is None  # the very first call
    assert fast.last_active is None
    lb, ub = np.full(N, -1.0), np.full(N, 1.0)
    x = fast.solve(eye, f, A, b, lb, ub, False)
    assert x is not None
    x = x.copy()
    np.testing.assert_allclose(A @ x, b, atol=1e-12)
    assert fast.solve(eye, f, A, b, empty_lb, empty_ub, False) is None  # after set-up
    np.testing.assert_allclose(fast.solve(eye, f, A, b, lb, ub, False), x, atol=1e-14)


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
        x = fast.solve(np.eye(N), f, A, b, lb, ub, False)
        y = wrapped.solve(
            np.eye(N), np.ascontiguousarray(f), np.ascontiguousarray(A), b, lb, ub, False
        )
        np.testing.assert_allclose(x, y, atol=1e-12)
        A *= 1.1  # changes in place are seen by the next solve
