"""Prefetch hints for compiled loops: a hint changes no value, it only asks
for a line to be brought into the caches before the loop reads it.

A loop over a CSR's edges reading a device-sized array at each edge's
neighbour (``pos[dst[e]]``) at 10^6 devices waits on memory at almost
every edge: the neighbours' ids are spread over the swarm, so their lines
are rarely in the caches. Hinting the line of an edge some way ahead
overlaps those waits. The kernel layer's loops (``kernel.compiled``) take
their hints from here too.
"""

from __future__ import annotations


def prefetcher(write: bool, locality: int):
    """A numba intrinsic issuing LLVM's prefetch of row ``i`` of a 1-D or 2-D
    array (for writing, or for reading into the caches of ``locality``: 3
    every level, 1 the outer ones); None if this numba cannot make one."""
    try:
        from llvmlite import ir
        from numba import types
        from numba.extending import intrinsic

        def hint(typingctx, arr, idx):
            def codegen(context, builder, signature, args):
                ary = context.make_array(signature.args[0])(context, builder, args[0])
                stride = builder.extract_value(ary.strides, 0)
                base = builder.ptrtoint(ary.data, ir.IntType(64))
                at = builder.add(base, builder.mul(args[1], stride))
                byte = ir.IntType(8).as_pointer()
                i32 = ir.IntType(32)
                fn = builder.module.declare_intrinsic(
                    "llvm.prefetch", [byte], ir.FunctionType(ir.VoidType(), [byte, i32, i32, i32]))
                builder.call(fn, [builder.inttoptr(at, byte), ir.Constant(i32, int(write)),
                                  ir.Constant(i32, locality), ir.Constant(i32, 1)])
                return context.get_dummy_value()

            return types.void(arr, idx), codegen

        hint.__name__ = "prefetch_write" if write else "prefetch"
        return intrinsic(hint)
    except Exception:   # (an API this numba does not have: no hint)
        return None


def _no_hint(a, i) -> None:
    """No hint (a numba without the API): nothing."""


def read_hint():
    """The read hint into the outer caches (locality 1) compiled loops call
    (a compiled no-op where the intrinsic cannot be made)."""
    from numba import njit

    return prefetcher(False, 1) or njit(inline="always")(_no_hint)
