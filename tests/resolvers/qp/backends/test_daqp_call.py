"""DAQP's two C calls from compiled code (qpik.resolvers.qp.backends._daqp_call): the same
solution as the workspace's own ctypes calls, to the last bit, and a failure reported."""

from __future__ import annotations

import numpy as np

from qpik._jit import kernel
from qpik.resolvers.qp.backends import BackendContext
from qpik.resolvers.qp.backends._daqp_call import daqp_solve_at
from qpik.resolvers.qp.backends.daqp_api import UPDATE_BOUNDS, UPDATE_COST_LINEAR, UPDATE_M
from qpik.resolvers.qp.backends.daqp_c import DaqpCBackend

N, M = 5, 2
MASK = UPDATE_COST_LINEAR | UPDATE_BOUNDS | UPDATE_M


@kernel
def _solve(a: np.ndarray, mask: int) -> bool:
    return daqp_solve_at(a[0], a[1], mask, a[2], a[3], a[4], a[5])


def _workspace():
    backend = DaqpCBackend("daqp", None, BackendContext(N, N, 0.01))
    return backend.workspace(N, M)


def _problem(w, rng):
    """A random equality task in a box that some steps leave."""
    w.A[:] = rng.normal(size=(M, N))
    w.eq[:] = w.A @ rng.uniform(-0.2, 0.2, N)
    w.f[:] = rng.normal(size=N)
    w.box[0], w.box[1] = -0.3, 0.3


def test_the_compiled_call_solves_as_the_workspace_does(rng):
    """30 problems solved through the compiled call on one workspace and through ctypes on
    another: the same x and multipliers exactly, with bounds active in some."""
    ours, theirs = _workspace(), _workspace()
    _problem(ours, rng)
    theirs.A[:], theirs.eq[:], theirs.f[:], theirs.bounds[:] = ours.A, ours.eq, ours.f, ours.bounds
    assert ours.solve(MASK) and theirs.solve(MASK)  # (both set up)
    addresses = ours.addresses()
    active = 0
    for _ in range(30):
        _problem(ours, rng)
        theirs.A[:], theirs.eq[:], theirs.f[:] = ours.A, ours.eq, ours.f
        theirs.bounds[:] = ours.bounds
        assert _solve(addresses, MASK)
        assert theirs.solve(MASK)
        np.testing.assert_array_equal(ours.x, theirs.x)
        np.testing.assert_array_equal(ours.lam, theirs.lam)
        active += int(np.count_nonzero(ours.lam[:N]))
    assert active > 0


def test_an_infeasible_problem_is_false(rng):
    """Equality rows that the box cannot meet: the compiled call returns False."""
    w = _workspace()
    _problem(w, rng)
    assert w.solve(MASK)
    w.eq[:] = 10.0 * np.abs(w.A).sum(axis=1)[None, :]  # beyond any x in the box
    assert not _solve(w.addresses(), MASK)
