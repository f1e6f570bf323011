"""Compilation of the per-step kernels: one decorator, one cache, one warm-up.

On 6-vectors, a numpy call costs 0.3 to 0.5 us of call overhead around a few
nanoseconds of arithmetic, so a control step's time is set by how many calls it makes,
not by what they compute. A kernel replaces a run of numpy calls by one call into machine
code compiled by numba (about 0.2 us of dispatch plus the arithmetic). Kernels live
beside their users (``laws/_kernels.py``, ``resolvers/_kernels.py``,
``resolvers/qp/_kernels.py``, ``model/_kernels.py``, ``service/loop/_kernels.py``,
``stack/_kernels.py``) and write into caller-owned buffers.

:func:`kernel` compiles with ``cache=True`` (next to the source, or in the user's cache
folder where that is not writable). Every class that calls kernels in its step calls
:func:`warm_up` at construction with the argument examples of the kernels it uses, so no
control step pays for compilation or for loading the cache.

Pure-Python mode: with ``NUMBA_DISABLE_JIT=1`` in the environment, numba returns the
Python functions unchanged; the kernels then run as plain Python and numpy (same
results, far slower: for debugging and for platforms without numba's compiler). CI runs
the kernel tests in this mode too.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar, cast

import numba

__all__ = ["JIT_ENABLED", "address_of", "compiled_for", "floats_at", "kernel", "warm_up"]

F = TypeVar("F", bound=Callable[..., Any])

#: False under ``NUMBA_DISABLE_JIT=1``: the kernels run as Python.
JIT_ENABLED: bool = not numba.config.DISABLE_JIT  # type: ignore[attr-defined]

_warm: set[tuple[int, tuple]] = set()


def kernel(fn: F) -> F:
    """Compile ``fn`` with numba (``nopython``, cached on disk, releasing the GIL)."""
    return cast(F, numba.njit(cache=True, nogil=True)(fn))


def _signature(args: tuple) -> tuple:
    return tuple(
        (type(a).__name__, getattr(a, "ndim", None), str(getattr(a, "dtype", ""))) for a in args
    )


def warm_up(fn: Callable[..., Any], *args: Any) -> None:
    """Call kernel ``fn`` once on ``args`` (examples of its step-time argument types), so
    that it is compiled, or loaded from the cache, now; once per type signature."""
    key = (id(fn), _signature(args))
    if key in _warm:
        return
    fn(*args)
    _warm.add(key)


def compiled_for(fn: Callable[..., Any], *args: Any) -> Callable[..., Any]:
    """Kernel ``fn`` compiled for the types of ``args`` (called once, as :func:`warm_up`
    does), as its compiled entry point: a call skips the dispatcher's matching of each
    argument's type (about 30 ns an array here). For a caller whose arguments are always
    buffers of those very types (its own, made once); ``fn`` itself in pure-Python mode or
    where numba gives no entry point."""
    warm_up(fn, *args)
    if not JIT_ENABLED:
        return fn
    try:
        signature = tuple(fn.typeof_pyval(a) for a in args)  # type: ignore[attr-defined]
        return cast(Callable[..., Any], fn.overloads[signature].entry_point)  # type: ignore[attr-defined]
    except (AttributeError, KeyError):
        return fn


def address_of(array: Any) -> int:
    """The address of a float64 C-contiguous array's first element, for
    :func:`floats_at`; -1 for any other array (the caller copies it instead)."""
    import numpy as np

    if (
        not isinstance(array, np.ndarray)
        or array.dtype != np.float64
        or not array.flags.c_contiguous
        or array.ndim != 1
    ):
        return -1
    return int(array.__array_interface__["data"][0])


if TYPE_CHECKING:

    def floats_at(address: int, n: int) -> Any:
        """See the compiled definition below."""

elif JIT_ENABLED:
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def _float_pointer(typingctx, address):
        """The int64 ``address`` as a pointer to float64."""
        sig = types.CPointer(types.float64)(types.int64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

        return sig, codegen

    @numba.njit(cache=True, nogil=True, inline="always")
    def floats_at(address: int, n: int) -> Any:
        """The ``n`` float64 values at ``address`` (:func:`address_of`) as an array, read
        in place: a kernel reads a caller's live array without a copy. The caller keeps
        the array alive."""
        return numba.carray(_float_pointer(address), n)

else:
    import ctypes

    def floats_at(address: int, n: int) -> Any:
        """The same view through ctypes (pure-Python mode)."""
        import numpy as np

        pointer = ctypes.cast(int(address), ctypes.POINTER(ctypes.c_double))
        return np.ctypeslib.as_array(pointer, (int(n),))
