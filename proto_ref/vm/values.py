"""Tagged runtime values of the VM and the few operations on them.

The VM's stack holds, per slot, one of: a *local* value (the runtime
representation of ``proto_ref.runtime``: a float64 column over the batch
rows, or a tuple of values), a ``FieldValue`` (a column over the batch's
edges plus a validity mask — a neighbourhood value), a ``Function`` (a
lambda's code address, only ever applied by a higher-order primitive) or
``DEAD`` (the value of a restriction that no device of the batch entered:
never observed, shaped by the compiler as a NaN constant).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

# value operations shared with the other path (one implementation, so the
# reference and the VM agree to the last bit)
from ..runtime import (constant, pad_tuples as _pad, rows, scatter, select,  # noqa: F401
                       take, truth, zeros_like)


@dataclass(frozen=True)
class FieldValue:
    value: Any            # over edges
    valid: np.ndarray     # (E,) bool


@dataclass(frozen=True)
class Function:
    start: int            # instruction index of the body
    arity: int


def tag(v) -> str:
    if isinstance(v, FieldValue):
        return "field"
    if isinstance(v, Function):
        return "function"
    if isinstance(v, tuple):
        return "tuple"
    return "scalar"


def describe(v) -> str:
    if isinstance(v, FieldValue):
        return f"a neighbourhood field of {describe(v.value)}"
    if isinstance(v, Function):
        return "a function"
    if isinstance(v, tuple):
        return f"a tuple of {len(v)}"
    return "a scalar"


def assign(dst, idx, src):
    """A copy of ``dst`` with rows ``idx`` replaced by ``src``."""
    if isinstance(dst, tuple):
        if not isinstance(src, tuple) or len(src) != len(dst):
            raise ValueError("tuple shapes differ")
        return tuple(assign(d, idx, s) for d, s in zip(dst, src))
    if isinstance(src, tuple):
        raise ValueError("tuple shapes differ")
    out = np.array(dst, dtype=float, copy=True)
    out[idx] = src
    return out


def assign_in_place(dst, idx, src):
    """``dst`` (arrays the caller owns) with rows ``idx`` replaced by ``src``."""
    if isinstance(dst, tuple):
        if not isinstance(src, tuple) or len(src) != len(dst):
            raise ValueError("tuple shapes differ")
        return tuple(assign_in_place(d, idx, s) for d, s in zip(dst, src))
    if isinstance(src, tuple):
        raise ValueError("tuple shapes differ")
    if not (isinstance(dst, np.ndarray) and dst.dtype == np.float64 and dst.flags.writeable):
        return assign(dst, idx, src)
    dst[idx] = src
    return dst


def lift(args, src, to_edges=None):
    """Bring arguments to common rows: locals to edges if any is a field.

    ``to_edges(v)`` lifts a local (default ``take(v, src)``). Returns
    (values, validity over edges or None).
    """
    fields = [a for a in args if isinstance(a, FieldValue)]
    if not fields:
        return list(args), None
    valid = fields[0].valid
    for f in fields[1:]:
        valid = valid & f.valid
    up = to_edges if to_edges is not None else (lambda a: take(a, src))
    return [a.value if isinstance(a, FieldValue) else up(a) for a in args], valid
