"""Compilation of the per-step kernels: one decorator, one cache, one warm-up.

On 6-vectors, a numpy call costs 0.3 to 0.5 us of call overhead around a few
nanoseconds of arithmetic, so a control step's time is set by how many calls it makes,
not by what they compute. A kernel replaces a run of numpy calls by one call into machine
code compiled by numba (about 0.2 us of dispatch plus the arithmetic). Kernels live
beside their users (``laws/_kernels.py``,
``resolvers/qp/_kernels.py``, ``model/_kernels.py``, ``service/loop/_kernels.py``,
``stack/_kernels.py``) and write into caller-owned buffers.

:func:`kernel` compiles with ``cache=True`` into a cache folder keyed by the sources of
every module that defines kernels (:func:`cache_dir`), so an edited kernel, or one a
kernel calls, is compiled anew in the next process. Every class that calls kernels in its step calls
:func:`warm_up` at construction with the argument examples of the kernels it uses, so no
control step pays for compilation or for loading the cache.

Pure-Python mode: with ``NUMBA_DISABLE_JIT=1`` in the environment, numba returns the
Python functions unchanged; the kernels then run as plain Python and numpy (same
results, far slower: for debugging and for platforms without numba's compiler). CI runs
the kernel tests in this mode too.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar, cast

import numba
import numpy as np

__all__ = [
    "JIT_ENABLED",
    "KERNEL_MODULES",
    "NO",
    "YES",
    "address_of",
    "bools_at",
    "cache_dir",
    "compiled_for",
    "floats_at",
    "ints_at",
    "kernel",
    "not_literal",
    "warm_up",
]

#: The modules that define kernels or the intrinsics they inline (relative to qpik/):
#: their sources key the cache.
KERNEL_MODULES = (
    "_jit.py",
    "_linalg.py",
    "_views.py",
    "laws/_kernels.py",
    "model/_kernels.py",
    "model/_mujoco_call.py",
    "model/collision.py",
    "reference/_kernels.py",
    "resolvers/qp/_kernels.py",
    "resolvers/qp/backends/_daqp_call.py",
    "run/_kernels.py",
    "run/franka_limits.py",
    "run/franka_received.py",
    "run/franka_report.py",
    "service/loop/_kernels.py",
    "stack/_kernels.py",
    "stack/_level_qp.py",
    "stack/_levels.py",
    "stack/_step.py",
    "stack/spaces.py",
    "stack/tasks/_kernels.py",
)


#: ``False`` and ``True`` for a flag one kernel hands another. numba compiles a callee
#: once for each literal it is given (``False`` and ``True``: two compiled forms, each
#: seconds of a first run), but once for these, typed ``bool`` as a flag from Python is.
NO, YES = cast(bool, np.bool_(False)), cast(bool, np.bool_(True))  # (typed bool for mypy)


def not_literal(value: int) -> int:
    """``value`` as a numpy integer, for a constant one kernel hands another: numba
    compiles the callee once for it, as for any int, not once more for its literal."""
    return cast(int, np.int64(value))


def cache_dir(sources: Iterable[Path], base: Path) -> Path:
    """The cache folder of kernels compiled from ``sources``: ``base`` / a hash of every
    source's text. numba keys each cached kernel by its own file only (numba issue 1833):
    a kernel calling another file's kernel would keep the callee's old machine code after
    an edit. Keyed by all of them at once, an edit anywhere starts a new folder, and
    nothing compiled from older sources is ever loaded."""
    digest = hashlib.sha256()
    for path in sources:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return base / digest.hexdigest()[:16]


def _use_keyed_cache() -> None:
    """Point numba's cache at :func:`cache_dir` of :data:`KERNEL_MODULES`, under
    ``NUMBA_CACHE_DIR`` when it is set, else the user's cache folder; where that cannot
    be written, numba's own (beside the sources) stays."""
    root = Path(__file__).resolve().parent
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "qpik",
        "numba",
    )
    try:
        folder = cache_dir((root / m for m in KERNEL_MODULES), Path(base))
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError:
        return
    numba.config.CACHE_DIR = str(folder)  # type: ignore[attr-defined]


_use_keyed_cache()

F = TypeVar("F", bound=Callable[..., Any])

#: False under ``NUMBA_DISABLE_JIT=1``: the kernels run as Python.
JIT_ENABLED: bool = not numba.config.DISABLE_JIT  # type: ignore[attr-defined]

_warm: set[tuple[int, tuple]] = set()


class _FirstCompile:
    """Says once, on a terminal, that qpik's kernels are being compiled (a first run on a
    machine, or after an edit: tens of seconds that would otherwise look like a hang)."""

    said = False

    def start(self, event: Any) -> None:
        if self.said or event.kind != "numba:compile":
            return
        fn = getattr(event.data.get("dispatcher"), "py_func", None)
        # (``__module__`` may be None: a function made by exec, or by another tool.)
        if fn is None or not (getattr(fn, "__module__", None) or "").startswith("qpik"):
            return
        type(self).said = True
        import sys

        if sys.stderr.isatty():
            where = numba.config.CACHE_DIR or "numba's cache"  # type: ignore[attr-defined]
            print(
                f"qpik: compiling its kernels for this machine, once (cached in {where}) ...",
                file=sys.stderr,
                flush=True,
            )


def _listen_for_compiles() -> None:
    from numba.core import event

    class Listener(event.Listener):
        def on_start(self, ev: Any) -> None:
            _FirstCompile().start(ev)

        def on_end(self, ev: Any) -> None:
            pass

    event.register("numba:compile", Listener())


if JIT_ENABLED:
    _listen_for_compiles()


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
    if (
        not isinstance(array, np.ndarray)
        or array.dtype != np.float64
        or not array.flags.c_contiguous
        or array.ndim != 1
    ):
        return -1
    return int(array.__array_interface__["data"][0])


if TYPE_CHECKING:

    def floats_at(address: int, n: int | tuple[int, ...]) -> Any:
        """See the compiled definition below."""

    def ints_at(address: int, n: int | tuple[int, ...]) -> Any:
        """See the compiled definition below."""

    def bools_at(address: int, n: int) -> Any:
        """See the compiled definition below."""

elif JIT_ENABLED:
    from numba import types
    from numba.extending import intrinsic

    def _pointer_to(item: Any) -> Any:
        """An intrinsic that takes an int64 address as a pointer to ``item`` values."""

        @intrinsic
        def pointer(typingctx, address):  # type: ignore[no-untyped-def]
            sig = types.CPointer(item)(types.int64)

            def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
                return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

            return sig, codegen

        return pointer

    _float_pointer = _pointer_to(types.float64)
    _int_pointer = _pointer_to(types.int64)
    _bool_pointer = _pointer_to(types.boolean)

    @numba.njit(cache=True, nogil=True, inline="always")
    def floats_at(address: int, n: int | tuple[int, ...]) -> Any:
        """The ``n`` float64 values at ``address`` (:func:`address_of`) as an array, read
        in place: a kernel reads a caller's live array without a copy. The caller keeps
        the array alive. ``n`` a shape tuple: a C-ordered array of that shape (without
        ``reshape``, whose size check is a C call of about 20 ns)."""
        return numba.carray(_float_pointer(address), n)

    @numba.njit(cache=True, nogil=True, inline="always")
    def ints_at(address: int, n: int | tuple[int, ...]) -> Any:
        """The ``n`` int64 values at ``address``, in place (as :func:`floats_at`)."""
        return numba.carray(_int_pointer(address), n)

    @numba.njit(cache=True, nogil=True, inline="always")
    def bools_at(address: int, n: int) -> Any:
        """The ``n`` booleans at ``address``, in place (as :func:`floats_at`)."""
        return numba.carray(_bool_pointer(address), n)

else:
    import ctypes

    def _at(address: int, n: int | tuple[int, ...], item: Any) -> Any:
        pointer = ctypes.cast(int(address), ctypes.POINTER(item))
        shape = tuple(int(d) for d in n) if isinstance(n, tuple) else (int(n),)
        return np.ctypeslib.as_array(pointer, shape)

    def floats_at(address: int, n: int | tuple[int, ...]) -> Any:
        """The same view through ctypes (pure-Python mode)."""
        return _at(address, n, ctypes.c_double)

    def ints_at(address: int, n: int | tuple[int, ...]) -> Any:
        """The same view through ctypes (pure-Python mode)."""
        return _at(address, n, ctypes.c_int64)

    def bools_at(address: int, n: int) -> Any:
        """The same view through ctypes (pure-Python mode)."""
        return _at(address, n, ctypes.c_bool)
