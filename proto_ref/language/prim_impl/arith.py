"""Arithmetic, powers, rounding, trigonometry and random numbers.

Vector rules as MIT Proto computes them: ``+``/``-`` pad the shorter
vector with zeros; ``*`` multiplies scalars and scales one vector; ``/``
divides a vector by scalars. Scalar-only primitives raise
``PrimitiveShapeError`` on tuples.
"""

from __future__ import annotations

import functools

import numpy as np

from ._base import (PrimitiveShapeError, arr, describe, is_tup, pad, quiet,
                    rows_of, tree_map, zero_for)


def _add2(a, b):
    if is_tup(a) and is_tup(b):
        a, b = pad(a, b, zero_for(a, b))
        return tuple(_add2(x, y) for x, y in zip(a, b))
    if is_tup(a) or is_tup(b):
        raise PrimitiveShapeError(f"cannot add {describe(a)} and {describe(b)}")
    return arr(a) + arr(b)


def _neg(a):
    return tree_map(np.negative, a)


@quiet
def add(*vs):
    return functools.reduce(_add2, vs)


def _sub2(a, b):
    if not is_tup(a) and not is_tup(b):
        # (a subtraction, not an addition of the negation: the same number
        # for every operand but a nan, whose sign x86 keeps in a subtraction
        # and flips in a negation; numpy's subtract, the compiled backends'
        # and MIT Proto's C++ keep it)
        return arr(a) - arr(b)
    return _add2(a, _neg(b))


@quiet
def sub(*vs):
    if len(vs) == 1:
        return _neg(vs[0])
    return functools.reduce(_sub2, vs)


@quiet
def neg(v):
    return _neg(v)


def _mul2(a, b):
    if is_tup(a) and is_tup(b):
        raise PrimitiveShapeError(
            f"cannot multiply two tuples ({len(a)} and {len(b)} elements); use vdot")
    if is_tup(a):
        return tree_map(lambda x: x * arr(b), a)
    if is_tup(b):
        return tree_map(lambda x: arr(a) * x, b)
    return arr(a) * arr(b)


@quiet
def mul(*vs):
    return functools.reduce(_mul2, vs)


def _div2(a, b):
    if is_tup(b):
        raise PrimitiveShapeError(f"cannot divide by {describe(b)}")
    if is_tup(a):
        return tree_map(lambda x: x / arr(b), a)
    return arr(a) / arr(b)


@quiet
def div(*vs):
    if len(vs) == 1:
        return _div2(np.ones(rows_of(vs[0]) or ()), vs[0])
    return functools.reduce(_div2, vs)


@quiet
def mod(x, d):
    """MIT Proto's modulo: always in [0, |d|), whatever the signs."""
    x, d = arr(x), arr(d)
    m = np.abs(d)
    r = np.fmod(x, d)
    r = np.where(r < 0, r + m, r)
    # a tiny negative remainder plus |d| can round up to |d| itself
    return np.where(r >= m, 0.0, r)


@quiet
def rem(x, d):
    return np.fmod(arr(x), arr(d))


def _scalar(ufunc):
    @quiet
    def impl(x):
        return ufunc(arr(x))
    impl.__name__ = getattr(ufunc, "__name__", "scalar_op")
    return impl


exp = _scalar(np.exp)
log = _scalar(np.log)
log10 = _scalar(np.log10)
floor = _scalar(np.floor)
ceil = _scalar(np.ceil)
sqrt = _scalar(np.sqrt)


@quiet
def pow_(x, y):
    return np.power(arr(x), arr(y))


@quiet
def logn(x, b):
    return np.log(arr(x)) / np.log(arr(b))


@quiet
def round_(x):
    """C ``round``: halves go away from zero (numpy rounds them to even)."""
    x = arr(x)
    a = np.abs(x)
    f = np.floor(a)
    return np.copysign(np.where(a - f >= 0.5, f + 1.0, f), x)


@quiet
def abs_(v):
    return tree_map(np.abs, v)


@quiet
def denormalize(x, lo, hi):
    lo = arr(lo)
    return lo + arr(x) * (arr(hi) - lo)


@quiet
def denormalize_n(x, n):
    n = arr(n)
    return np.clip(np.floor(arr(x) * n), 0.0, n - 1.0)


UNARY_TRIG = {name: _scalar(f) for name, f in (
    ("sin", np.sin), ("cos", np.cos), ("tan", np.tan), ("asin", np.arcsin),
    ("acos", np.arccos), ("sinh", np.sinh), ("cosh", np.cosh),
    ("tanh", np.tanh), ("asinh", np.arcsinh), ("acosh", np.arccosh),
    ("atanh", np.arctanh))}


@quiet
def atan2(y, x):
    return np.arctan2(arr(y), arr(x))


def _draws(rng: np.random.Generator, *args) -> np.ndarray:
    shape = np.broadcast_shapes(*(np.shape(arr(a)) for a in args))
    return rng.random(shape)


@quiet
def rnd(rng, lo, hi):
    """Uniform in [lo, hi): one draw per row from the caller's generator."""
    lo, hi = arr(lo), arr(hi)
    return lo + _draws(rng, lo, hi) * (hi - lo)


@quiet
def rndint(rng, n):
    """Uniform integer in 0..n-1 (floor of a uniform draw in [0, n))."""
    n = arr(n)
    return np.floor(_draws(rng, n) * n)
