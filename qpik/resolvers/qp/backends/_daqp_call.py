"""DAQP's two per-step C calls from inside a compiled kernel.

:class:`~qpik.resolvers.qp.backends.daqp_api.Workspace` calls ``daqp_update_ldp`` and
``daqp_solve`` through ctypes, about 0.5 us of Python a solve. A kernel that solves
several QPs in a row (the stack's levels) calls them here instead, through the functions'
addresses, which it receives as plain integers: so the kernel stays cacheable (no
address is compiled into it) and has no Python between its solves.

:func:`daqp_solve_at` is a numba intrinsic: an indirect call through the address, as C
would make it. Under ``NUMBA_DISABLE_JIT`` it is the same two calls through ctypes.
"""

from __future__ import annotations

import ctypes
from typing import TYPE_CHECKING

from qpik._jit import JIT_ENABLED

__all__ = ["daqp_solve_at"]

if TYPE_CHECKING:

    def daqp_solve_at(
        update: int, solve: int, mask: int, work: int, problem: int, result: int, exitflag: int
    ) -> bool:
        """See the compiled definition below."""

elif JIT_ENABLED:
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def daqp_solve_at(typingctx, update, solve, mask, work, problem, result, exitflag):
        """``daqp_update_ldp(mask, work, problem) >= 0`` and then ``daqp_solve(result,
        work)`` with ``*exitflag >= 1``: whether DAQP found the optimum. ``update`` and
        ``solve`` are the functions' addresses, ``work``, ``problem``, ``result`` and
        ``exitflag`` those of the workspace, the problem, the result and its exit flag
        (all int64)."""
        sig = types.boolean(
            types.int64,
            types.int64,
            types.int64,
            types.int64,
            types.int64,
            types.int64,
            types.int64,
        )

        def codegen(context, builder, signature, args):
            update_addr, solve_addr, mask_v, work_v, problem_v, result_v, flag_v = args
            i32, i8p = ir.IntType(32), ir.IntType(8).as_pointer()
            update_ty = ir.FunctionType(i32, [i32, i8p, i8p])
            solve_ty = ir.FunctionType(ir.VoidType(), [i8p, i8p])
            update_fn = builder.inttoptr(update_addr, update_ty.as_pointer())
            solve_fn = builder.inttoptr(solve_addr, solve_ty.as_pointer())
            work_p = builder.inttoptr(work_v, i8p)
            status = builder.call(
                update_fn, [builder.trunc(mask_v, i32), work_p, builder.inttoptr(problem_v, i8p)]
            )
            ok = builder.icmp_signed(">=", status, ir.Constant(i32, 0))
            result = cgutils_alloca_bool(builder)
            builder.store(ir.Constant(ir.IntType(1), 0), result)
            with builder.if_then(ok):
                builder.call(solve_fn, [builder.inttoptr(result_v, i8p), work_p])
                flag = builder.load(builder.inttoptr(flag_v, i32.as_pointer()))
                builder.store(builder.icmp_signed(">=", flag, ir.Constant(i32, 1)), result)
            return builder.load(result)

        return sig, codegen

    def cgutils_alloca_bool(builder):
        """A boolean on the function's stack (at its entry block, as LLVM prefers)."""
        from numba.core import cgutils

        return cgutils.alloca_once(builder, ir.IntType(1))

else:
    _UPDATE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)
    _SOLVE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)

    def daqp_solve_at(
        update: int, solve: int, mask: int, work: int, problem: int, result: int, exitflag: int
    ) -> bool:
        """The same two calls through ctypes (pure-Python mode)."""
        work, result = int(work), int(result)  # (numpy integers from the address table)
        if _UPDATE(int(update))(int(mask), work, int(problem)) < 0:
            return False
        _SOLVE(int(solve))(result, work)
        return ctypes.c_int.from_address(int(exitflag)).value >= 1
