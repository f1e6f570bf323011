"""DAQP's C API, called through ctypes on the library that the ``daqp`` package ships: the
library (version-checked and self-checked, :func:`available`) and one problem's
:class:`Workspace`. The QP backend on it is :mod:`qpik.resolvers.qp.backends.daqp_c`.

``daqp.Model`` (the package's Cython wrapper) costs about 3 us per control step around a
solve that takes well under one: each ``update`` re-wraps every array it is given, and
each ``solve`` builds a dict and copies ``x`` and the multipliers. This module keeps one
DAQP workspace per problem shape and drives it with two C calls per step,
``daqp_update_ldp(mask, work, qp)`` and ``daqp_solve(result, work)``, on arrays allocated
once: the problem struct points into them, and DAQP writes ``x`` and the multipliers into
them. Measured on UR10's 6 x 6 equality task with a 6-joint box: about 1.4 us for both
calls, against 4.6 for ``Model.update`` + ``Model.solve`` (``qpik bench``'s breakdown
has the latest figures).

The struct layouts (``DAQPProblem``, ``DAQPResult``) are those of DAQP 0.11 (the
``daqp`` package's own ``csrc/include/types.h`` and ``api.h``); the workspace is opaque
here (a zeroed block, larger than DAQP's ``DAQPWorkspace``, that ``setup_daqp`` fills).
:func:`available` gives the path only for a ``daqp`` 0.11 whose library exports these
functions and passes a solve checked against ``daqp.solve``; anywhere else qpik uses
``daqp.Model``.
"""

from __future__ import annotations

import ctypes
import functools
import importlib.metadata

import numpy as np

__all__ = [
    "UPDATE_BOUNDS",
    "UPDATE_COST_LINEAR",
    "UPDATE_HESSIAN",
    "UPDATE_M",
    "Workspace",
    "available",
]

#: ``daqp_update_ldp`` mask bits (DAQP's ``DAQP_UPDATE_*``).
UPDATE_HESSIAN = 1  # Rinv from H
UPDATE_M = 2  # M from A
UPDATE_COST_LINEAR = 4  # v from f
UPDATE_BOUNDS = 8  # d from bupper, blower

_EQUALITY = 5  # DAQP's ACTIVE + IMMUTABLE: an equality row
_WORKSPACE_BYTES = 4096  # DAQPWorkspace is about 400 bytes in DAQP 0.11
_SUPPORTED_VERSIONS = ("0.11.",)


class _Problem(ctypes.Structure):
    """DAQP's ``DAQPProblem``: ``min 1/2 x'Hx + f'x`` s.t. ``blower <= [x_1..ms; A x] <= bupper``."""

    _fields_ = [
        ("n", ctypes.c_int),
        ("m", ctypes.c_int),
        ("ms", ctypes.c_int),
        ("H", ctypes.c_void_p),
        ("f", ctypes.c_void_p),
        ("A", ctypes.c_void_p),
        ("bupper", ctypes.c_void_p),
        ("blower", ctypes.c_void_p),
        ("sense", ctypes.c_void_p),
        ("break_points", ctypes.c_void_p),
        ("nh", ctypes.c_int),
        ("problem_type", ctypes.c_int),
    ]


class _Result(ctypes.Structure):
    """DAQP's ``DAQPResult``."""

    _fields_ = [
        ("x", ctypes.c_void_p),
        ("lam", ctypes.c_void_p),
        ("fval", ctypes.c_double),
        ("soft_slack", ctypes.c_double),
        ("exitflag", ctypes.c_int),
        ("iter", ctypes.c_int),
        ("nodes", ctypes.c_int),
        ("solve_time", ctypes.c_double),
        ("setup_time", ctypes.c_double),
    ]


def _address(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


class Workspace:
    """One DAQP problem of fixed shape: ``n`` variables, all with simple bounds, ``m``
    equality rows ``A x = b`` and ``p`` inequality rows ``G x <= h``.

    The caller writes the data into the arrays :attr:`H`, :attr:`f`, :attr:`A` (the
    equality rows, then the inequality rows), :attr:`box` (rows ``[lower; upper]`` of the
    simple bounds), :attr:`eq` (both rows ``b``) and :attr:`ineq` (row 1 ``h``; row 0 stays
    ``-inf``), or points the problem at its own buffers with :meth:`use`, then calls
    :meth:`solve` with the mask of what changed. ``x`` and ``lam`` (the multipliers, simple
    bounds first) are overwritten by each solve.

    Args:
        lib: The DAQP shared library.
        n: Number of variables. m: Number of equality rows. p: Number of inequality rows.
    """

    def __init__(self, lib: ctypes.CDLL, n: int, m: int, p: int = 0) -> None:
        self._lib = lib
        self.n, self.m, self.p = n, m, p
        self.H = np.eye(n)
        self.f = np.zeros(n)
        self.A = np.zeros((m + p, n))
        self.bounds = np.zeros((2, n + m + p))  # rows: blower, bupper
        self.bounds[0, :n], self.bounds[1, :n] = -np.inf, np.inf
        self.bounds[0, n + m :], self.bounds[1, n + m :] = -np.inf, np.inf
        self.box = self.bounds[:, :n]
        self.eq = self.bounds[:, n : n + m]
        self.ineq = self.bounds[:, n + m :]
        self.lower, self.upper = self.bounds[0], self.bounds[1]
        self.sense = np.zeros(n + m + p, dtype=np.intc)
        self.sense[n : n + m] = _EQUALITY
        self.x = np.zeros(n)
        self.lam = np.zeros(n + m + p)
        self._keep: dict[str, np.ndarray] = {}  # caller buffers the problem points into
        self._problem = _Problem(
            n,
            n + m + p,
            n,
            _address(self.H),
            _address(self.f),
            _address(self.A) if m + p else None,
            _address(self.upper),
            _address(self.lower),
            _address(self.sense),
            None,
            0,
            0,
        )
        self._result = _Result(_address(self.x), _address(self.lam), 0.0, 0.0, 0, 0, 0, 0.0, 0.0)
        self._problem_ref = ctypes.byref(self._problem)
        self._result_ref = ctypes.byref(self._result)
        self._work = ctypes.create_string_buffer(_WORKSPACE_BYTES)
        self._update, self._solve = lib.daqp_update_ldp, lib.daqp_solve
        self._ready = False

    @property
    def ready(self) -> bool:
        """Whether DAQP is set up on this workspace (one :meth:`solve` succeeded)."""
        return self._ready

    def use(self, name: str, array: np.ndarray) -> None:
        """Point the problem's ``H``, ``f``, ``A``, ``blower`` or ``bupper`` at the caller's
        C-contiguous float64 ``array`` (kept alive here), so that later solves read it in
        place (the bounds: the ``n`` simple bounds, then the ``m`` equality rows); or the
        result's ``x`` or ``lam``, which DAQP then writes there."""
        if array.dtype != np.float64 or not array.flags.c_contiguous:
            raise ValueError(f"DAQP workspace: {name} must be C-contiguous float64")
        self._keep[name] = array
        if name in ("x", "lam"):  # the result's: DAQP writes them there
            setattr(self._result, name, _address(array))
            setattr(self, name, array)
            return
        setattr(self._problem, name, _address(array))

    def addresses(self) -> np.ndarray:
        """``[daqp_update_ldp, daqp_solve, workspace, problem, result, its exit flag]``:
        the addresses a compiled caller passes to
        :func:`~qpik.resolvers.qp.backends._daqp_call.daqp_solve_at` (int64). The
        workspace must be set up (one :meth:`solve`) first."""
        if not self._ready:
            raise RuntimeError("DAQP workspace: solve once before taking its addresses")
        fn = [ctypes.cast(f, ctypes.c_void_p).value for f in (self._update, self._solve)]
        result = ctypes.addressof(self._result)
        return np.array(
            [
                *fn,
                ctypes.addressof(self._work),
                ctypes.addressof(self._problem),
                result,
                result + _Result.exitflag.offset,
            ],
            dtype=np.int64,
        )

    def solve(self, mask: int) -> bool:
        """Refresh DAQP's internal problem for the data in ``mask`` and solve it.

        The first call sets DAQP up (and so reads everything). Returns whether DAQP found
        the optimum (exit flag >= 1); the solution is then in :attr:`x`.
        """
        if self._ready:
            if self._update(mask, self._work, self._problem_ref) < 0:
                return False
        elif self._lib.setup_daqp(self._problem_ref, self._work, None) < 0:
            # setup_daqp has freed what it allocated; set up again next time.
            ctypes.memset(self._work, 0, _WORKSPACE_BYTES)
            return False
        else:
            self._ready = True
        self._solve(self._result_ref, self._work)
        return self._result.exitflag >= 1

    def __del__(self) -> None:
        if getattr(self, "_ready", False):
            self._lib.free_daqp_workspace(self._work)
            self._lib.free_daqp_ldp(self._work)
            self._ready = False


def _load() -> ctypes.CDLL | None:
    try:
        import daqp

        version = importlib.metadata.version("daqp")
    except (ImportError, importlib.metadata.PackageNotFoundError):
        return None
    if not version.startswith(_SUPPORTED_VERSIONS):
        return None
    try:
        lib = ctypes.CDLL(daqp.__file__)
        for name in ("setup_daqp", "daqp_update_ldp", "daqp_solve"):
            getattr(lib, name).restype = ctypes.c_int
        lib.daqp_solve.restype = None
        lib.free_daqp_workspace.restype = None
        lib.free_daqp_ldp.restype = None
    except (OSError, AttributeError):
        return None
    return lib


def _self_check(lib: ctypes.CDLL) -> bool:
    """Solve two small QPs (one with an active bound, then an update) and compare with
    ``daqp.solve``; any difference disables this path."""
    import daqp

    rng = np.random.default_rng(7)
    n, m = 4, 2
    w = Workspace(lib, n, m)
    active = 0
    for _ in range(3):
        A = rng.normal(size=(m, n))
        b = A @ rng.uniform(-0.2, 0.2, n)  # feasible: a point inside the box solves A x = b
        f = rng.normal(size=n)  # pulls the optimum onto the box
        lb, ub = np.full(n, -0.3), np.full(n, 0.3)
        w.A[:], w.f[:], w.eq[:] = A, f, b
        w.box[0], w.box[1] = lb, ub
        if not w.solve(UPDATE_M | UPDATE_COST_LINEAR | UPDATE_BOUNDS):
            return False
        sense = np.zeros(n + m, dtype=np.intc)
        sense[n:] = _EQUALITY
        x, _, flag, info = daqp.solve(np.eye(n), f, A, np.r_[ub, b], np.r_[lb, b], sense)
        if flag < 1 or not np.allclose(w.x, x, rtol=0.0, atol=1e-12):
            return False
        if not np.allclose(w.lam, info["lam"], rtol=0.0, atol=1e-10):
            return False
        active += int(np.count_nonzero(w.lam[:n]))
    return active > 0  # the check exercised an active bound


@functools.cache
def available() -> ctypes.CDLL | None:
    """The DAQP library, if the direct C path works here (else None: use ``daqp.Model``)."""
    lib = _load()
    if lib is None:
        return None
    try:
        return lib if _self_check(lib) else None
    except Exception:  # any surprise in the check: the wrapper path is always correct
        return None
