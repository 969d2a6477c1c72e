"""Comparison, logic, selection.

Vectors compare lexicographically with missing elements as zero (MIT
Proto); ``=`` pads the same way and compares symbols by their codes. A
scalar against a tuple is a shape error. Booleans come back as 1.0/0.0.
"""

from __future__ import annotations

import functools

import numpy as np

from ._base import (PrimitiveShapeError, arr, as_float, boolean, describe,
                    is_tup, pad, quiet, rows_of, select, zero_for)


def _check_same_kind(a, b, what: str):
    if is_tup(a) != is_tup(b):
        raise PrimitiveShapeError(f"cannot {what} {describe(a)} and {describe(b)}")


def _equal(a, b) -> np.ndarray:
    """Boolean array: a = b, tuples padded with zeros."""
    _check_same_kind(a, b, "compare")
    if not is_tup(a):
        return arr(a) == arr(b)
    a, b = pad(a, b, zero_for(a, b))
    out = np.ones(rows_of(a, b) or (), dtype=bool)
    for x, y in zip(a, b):
        out = out & _equal(x, y)
    return out


def equal_or_false(a, b) -> np.ndarray:
    """Like ``_equal`` but values of different kinds are simply unequal."""
    if is_tup(a) != is_tup(b):
        return np.zeros(rows_of(a, b) or (), dtype=bool)
    if is_tup(a):
        a, b = pad(a, b, zero_for(a, b))
        out = np.ones(rows_of(a, b) or (), dtype=bool)
        for x, y in zip(a, b):
            out = out & equal_or_false(x, y)
        return out
    return arr(a) == arr(b)


def lex(a, b) -> tuple[np.ndarray, np.ndarray]:
    """(a < b, a > b) lexicographically; tuples padded with zeros.

    The first differing element decides; nan compares neither way, so it
    falls through to the next element.
    """
    _check_same_kind(a, b, "compare")
    if not is_tup(a):
        a, b = arr(a), arr(b)
        return a < b, a > b
    a, b = pad(a, b, zero_for(a, b))
    shape = rows_of(a, b) or ()
    lt = np.zeros(shape, dtype=bool)
    gt = np.zeros(shape, dtype=bool)
    for x, y in reversed(list(zip(a, b))):
        xl, xg = lex(x, y)
        lt, gt = xl | (~xg & lt), xg | (~xl & gt)
    return lt, gt


@quiet
def eq(a, b):
    return as_float(_equal(a, b))


@quiet
def lt(a, b):
    return as_float(lex(a, b)[0])


@quiet
def gt(a, b):
    return as_float(lex(a, b)[1])


@quiet
def le(a, b):
    if not is_tup(a) and not is_tup(b):
        return as_float(arr(a) <= arr(b))   # keeps nan <= x false
    return as_float(~lex(a, b)[1])


@quiet
def ge(a, b):
    if not is_tup(a) and not is_tup(b):
        return as_float(arr(a) >= arr(b))
    return as_float(~lex(a, b)[0])


def _max2(a, b):
    if not is_tup(a) and not is_tup(b):
        return np.maximum(arr(a), arr(b))   # nan propagates
    return select(lex(a, b)[1], a, b)


def _min2(a, b):
    if not is_tup(a) and not is_tup(b):
        return np.minimum(arr(a), arr(b))
    return select(lex(a, b)[0], a, b)


@quiet
def maximum(*vs):
    return functools.reduce(_max2, vs)


@quiet
def minimum(*vs):
    return functools.reduce(_min2, vs)


@quiet
def is_zero(x):
    return as_float(arr(x) == 0.0)


@quiet
def is_neg(x):
    return as_float(arr(x) < 0.0)


@quiet
def is_pos(x):
    return as_float(arr(x) > 0.0)


@quiet
def not_(x):
    return as_float(~boolean(x))


@quiet
def xor(a, b):
    return as_float(boolean(a) != boolean(b))


@quiet
def muxand(*vs):
    return as_float(functools.reduce(np.logical_and, (boolean(v) for v in vs)))


@quiet
def muxor(*vs):
    return as_float(functools.reduce(np.logical_or, (boolean(v) for v in vs)))


@quiet
def mux(test, a, b):
    if is_tup(test):
        raise PrimitiveShapeError("mux test must be a boolean, got a tuple")
    return select(boolean(test), a, b)


def all_(*vs):
    return vs[-1]
