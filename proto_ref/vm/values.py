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

from ..language.core import Symbol
from ..runtime import symbol_code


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


def constant(c, n: int):
    if isinstance(c, tuple):
        return tuple(constant(x, n) for x in c)
    if isinstance(c, Symbol):
        return np.full(n, symbol_code(c.name))
    return np.full(n, float(c))


def rows(v) -> int | None:
    if isinstance(v, tuple):
        for x in v:
            r = rows(x)
            if r is not None:
                return r
        return None
    return int(np.shape(v)[0])


def take(v, idx):
    if isinstance(v, tuple):
        return tuple(take(x, idx) for x in v)
    return np.asarray(v)[idx]


def scatter(v, idx, n: int):
    if isinstance(v, tuple):
        return tuple(scatter(x, idx, n) for x in v)
    out = np.zeros(n)
    out[idx] = v
    return out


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


def zeros_like(v):
    if isinstance(v, tuple):
        return tuple(zeros_like(x) for x in v)
    return np.zeros_like(np.asarray(v, dtype=float))


def select(mask, a, b, *, pad: bool = False):
    """Row-wise ``a`` where ``mask`` else ``b``; tuples padded with zeros if ``pad``."""
    if isinstance(a, tuple) or isinstance(b, tuple):
        if not (isinstance(a, tuple) and isinstance(b, tuple)):
            raise ValueError("a tuple and a scalar cannot be combined")
        if len(a) != len(b):
            if not pad:
                raise ValueError(f"tuples of lengths {len(a)} and {len(b)} cannot be combined")
            if len(a) < len(b):
                a = a + tuple(zeros_like(x) for x in b[len(a):])
            else:
                b = b + tuple(zeros_like(x) for x in a[len(b):])
        return tuple(select(mask, x, y, pad=pad) for x, y in zip(a, b))
    return np.where(mask, a, b)


def truth(v) -> np.ndarray:
    if isinstance(v, tuple):
        raise ValueError("a tuple is not a boolean")
    return np.asarray(v) != 0


def lift(args, src):
    """Bring arguments to common rows: locals to edges if any is a field.

    Returns (values, validity over edges or None).
    """
    fields = [a for a in args if isinstance(a, FieldValue)]
    if not fields:
        return list(args), None
    valid = fields[0].valid
    for f in fields[1:]:
        valid = valid & f.valid
    return [a.value if isinstance(a, FieldValue) else take(a, src) for a in args], valid
