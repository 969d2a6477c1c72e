"""Values of the reference interpreter: local values, neighbourhood fields,
domains and function values.

The representation is the one of ``proto_ref.runtime``: a scalar, boolean or
symbol over ``n`` rows is a float64 array of shape ``(n,)``; a tuple is a
Python tuple of values. Here the rows of a *local* value are the medium's
points. A *neighbourhood field* (the value of ``nbr e`` or of a measure
such as ``nbr-range``) is a ``Field``: a value whose rows are the edges of
the neighbourhood in CSR order, plus a ``valid`` mask over edges saying
which neighbours are present (a neighbour outside the domain of the ``nbr``
at its evaluation is absent). A *domain* is a boolean mask over points.

Pointwise primitives lift over fields: when a local value meets a field,
the local value is broadcast to the edges by indexing with ``hood.src`` —
at edge (x, y) a local value means x's own value.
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
class Field:
    """A neighbourhood field: ``value`` over edges, ``valid`` (E,) bool."""

    value: Any
    valid: np.ndarray


@dataclass(frozen=True)
class Closure:
    """A function value: a lambda (or a ``Def``) with its captured bindings.

    Never exported or stored in feedback: it can only be applied.
    """

    params: tuple
    body: Any
    env: dict
    name: str = "<lambda>"


def is_field(v) -> bool:
    return isinstance(v, Field)


def assign(dst, idx, src, *, in_place: bool = False):
    """Write ``src`` into rows ``idx`` of a copy of ``dst`` (or of ``dst``
    itself with ``in_place``, when the caller owns it)."""
    if isinstance(dst, tuple):
        if not isinstance(src, tuple) or len(src) != len(dst):
            raise ValueError("tuple shapes differ")
        return tuple(assign(d, idx, s, in_place=in_place) for d, s in zip(dst, src))
    if isinstance(src, tuple):
        raise ValueError("tuple shapes differ")
    own = (in_place and isinstance(dst, np.ndarray) and dst.dtype == np.float64
           and dst.flags.writeable)
    out = dst if own else np.array(dst, dtype=float, copy=True)
    out[idx] = src
    return out


def same_shape(a, b) -> bool:
    """Whether two values have the same tuple structure."""
    if isinstance(a, tuple) or isinstance(b, tuple):
        return (isinstance(a, tuple) and isinstance(b, tuple) and len(a) == len(b)
                and all(same_shape(x, y) for x, y in zip(a, b)))
    return True


class EdgeBroadcast:
    """Broadcast local values to the edges of one neighbourhood, cheaply.

    At edge (x, y) a local value is x's own, i.e. ``v[hood.src]``. In CSR
    order ``src`` is ``repeat(arange(n), degree)``, and ``np.repeat`` is
    several times faster than a gather; a value equal at every point (a
    constant, a reset state) becomes a read-only stride-0 view, so no edge
    array is allocated at all. Implementations never write to their inputs.
    """

    def __init__(self, hood):
        self.hood = hood
        self.n_edges = hood.n_edges
        indptr = np.asarray(hood.indptr)
        self.degree = np.diff(indptr)
        # a neighbourhood built in CSR order may say so (``csr = True``)
        self.csr = bool(getattr(hood, "csr", False)) or (
            indptr.shape[0] == hood.n + 1 and int(indptr[-1]) == self.n_edges and
            np.array_equal(np.asarray(hood.src), np.repeat(np.arange(hood.n), self.degree)))

    def __call__(self, v):
        if isinstance(v, Field):
            return v.value
        if isinstance(v, tuple):
            return tuple(self(x) for x in v)
        a = np.asarray(v, dtype=float)
        if a.shape[0] and a[0] == a[0] and (a == a[0]).all():
            return np.broadcast_to(a[0], (self.n_edges,))
        if self.csr:
            return np.repeat(a, self.degree)
        return a[self.hood.src]


def lift_args(args, broadcast):
    """Bring a primitive's arguments to common rows.

    If any argument is a field, local arguments are broadcast to edges
    (``broadcast``: an ``EdgeBroadcast``) and the result validity is the
    conjunction of the fields' validity; otherwise the arguments are
    returned unchanged and validity is None.
    """
    fields = [a for a in args if isinstance(a, Field)]
    if not fields:
        return list(args), None
    valid = fields[0].valid
    for f in fields[1:]:
        if f.valid is not valid:
            valid = valid & f.valid
    return [a.value if isinstance(a, Field) else broadcast(a) for a in args], valid


def describe(v) -> str:
    """A short type description for error messages."""
    if isinstance(v, Field):
        return f"a neighbourhood field of {describe(v.value)}"
    if isinstance(v, Closure):
        return "a function"
    if isinstance(v, tuple):
        return f"a tuple of {len(v)}"
    return "a scalar"
