"""MuJoCo's forward kinematics from inside a compiled kernel.

``mujoco.mj_kinematics(model, data)`` from Python costs about 0.4 us of binding and
argument checks around its C work. A kernel that runs a whole control step (the stack's
:func:`~qpik.stack._step.stack_step`) calls the C function itself, through its address
and those of the ``mjModel`` and ``mjData`` (``_address`` of MuJoCo's Python objects),
all given as plain integers: so the kernel stays cacheable (no address is compiled into
it) and the step has no Python between the joints and the command.

:func:`mj_call_at` is a numba intrinsic: an indirect call of ``void f(const mjModel*,
mjData*)`` through the address, as C would make it. Under ``NUMBA_DISABLE_JIT`` it is the
same call through ctypes. :func:`kinematics_address` finds ``mj_kinematics`` in the
MuJoCo library that the Python bindings loaded (0 where it cannot: the caller then runs
the kinematics from Python).
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path
from typing import TYPE_CHECKING

from qpik._jit import JIT_ENABLED

__all__ = ["kinematics_address", "mj_call_at"]


@functools.cache
def kinematics_address() -> int:
    """The address of ``mj_kinematics`` in the loaded MuJoCo library, or 0 where the
    library is not found beside the bindings (another platform's layout)."""
    import mujoco

    found = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*"))
    if not found:
        return 0
    try:  # (the library the bindings loaded: the same file, so the same handle)
        fn = ctypes.CDLL(str(found[0])).mj_kinematics
    except (OSError, AttributeError):
        return 0
    return int(ctypes.cast(fn, ctypes.c_void_p).value or 0)


if TYPE_CHECKING:

    def mj_call_at(fn: int, model: int, data: int) -> None:
        """See the compiled definition below."""

elif JIT_ENABLED:
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def mj_call_at(typingctx, fn, model, data):
        """``f(model, data)`` for the function at address ``fn`` of MuJoCo's ``void
        f(const mjModel*, mjData*)`` kind (``mj_kinematics``); ``model`` and ``data`` are
        the structs' addresses (all int64)."""
        sig = types.void(types.int64, types.int64, types.int64)

        def codegen(context, builder, signature, args):
            fn_addr, model_v, data_v = args
            i8p = ir.IntType(8).as_pointer()
            fn_ty = ir.FunctionType(ir.VoidType(), [i8p, i8p])
            callee = builder.inttoptr(fn_addr, fn_ty.as_pointer())
            builder.call(callee, [builder.inttoptr(model_v, i8p), builder.inttoptr(data_v, i8p)])
            return context.get_dummy_value()

        return sig, codegen

else:
    _CALL = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)

    def mj_call_at(fn: int, model: int, data: int) -> None:
        """The same call through ctypes (pure-Python mode)."""
        _CALL(int(fn))(int(model), int(data))
