"""Tuple construction, access, search, and the higher-order fold and map.

Indices are constants (the same at every row, truncated like C); an index
outside the tuple is a ``PrimitiveShapeError``.
"""

from __future__ import annotations

import functools

from ._base import (PrimitiveShapeError, full, is_tup, quiet, rows_of, select,
                    tree_map, uniform_int)
from .compare import equal_or_false

import numpy as np


def _tuple(v, what: str) -> tuple:
    if not is_tup(v):
        raise PrimitiveShapeError(f"{what} expects a tuple, got a scalar")
    return v


def tup(*vs):
    return tuple(vs)


def nul_tup():
    return ()


def null(v):
    """The zero value shaped like ``v`` (0 for scalars, tuples of nulls)."""
    return tree_map(np.zeros_like, v)


def len_(t):
    t = _tuple(t, "len")
    return full(rows_of(t), float(len(t)))


def elt(t, i):
    t = _tuple(t, "elt")
    k = uniform_int(i, "elt index")
    if not 0 <= k < len(t):
        raise PrimitiveShapeError(
            f"elt index {k} out of range for a tuple of {len(t)} elements")
    return t[k]


def _nth(k: int, name: str):
    def impl(t):
        t = _tuple(t, name)
        if len(t) <= k:
            raise PrimitiveShapeError(
                f"{name} of a tuple of {len(t)} elements")
        return t[k]
    impl.__name__ = name
    return impl


first = _nth(0, "1st")
second = _nth(1, "2nd")
third = _nth(2, "3rd")


def slice_(t, i, j):
    t = _tuple(t, "slice")
    return t[max(uniform_int(i, "slice start"), 0):max(uniform_int(j, "slice end"), 0)]


@quiet
def find(x, t):
    t = _tuple(t, "find")
    hit = np.zeros(rows_of(x, t) or (), dtype=bool)
    for e in t:
        hit = hit | equal_or_false(x, e)
    return hit.astype(np.float64)


@quiet
def position(x, t):
    t = _tuple(t, "position")
    pos = full(rows_of(x, t), -1.0)
    for k in reversed(range(len(t))):
        pos = np.where(equal_or_false(x, t[k]), float(k), pos)
    return pos


@quiet
def assoc(key, t):
    t = _tuple(t, "assoc")
    if not t:
        return ()
    for e in t:
        if not is_tup(e) or not e:
            raise PrimitiveShapeError("assoc expects a tuple of non-empty tuples")
    found = null(t[-1])
    for e in reversed(t):
        found = select(equal_or_false(key, e[0]), e, found)
    return found


def fold(fn, base, t):
    return functools.reduce(fn, _tuple(t, "fold"), base)


def map_(fn, t):
    return tuple(fn(e) for e in _tuple(t, "map"))
