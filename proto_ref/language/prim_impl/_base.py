"""Helpers every implementation module shares: shapes, padding, selection.

A value is a float64 array over rows or a (nested) tuple of values (see
``proto_ref.runtime``). Rows may be points or edges; nothing here cares.
"""

from __future__ import annotations

import functools

import numpy as np

from ...runtime import quiet_off, quiet_on


class PrimitiveShapeError(Exception):
    """A primitive got values of shapes it cannot combine.

    Not a ProtoError: implementations know no source spans. The evaluator
    catches it and raises ProtoTypeError with the span of the form.
    """


def quiet(fn):
    """Run ``fn`` with numpy's float warnings off: inf and nan flow silently
    (``runtime.quiet_on``: nothing set where they already are off, as in a
    VM step)."""
    @functools.wraps(fn)
    def wrapper(*args):
        token = quiet_on()
        try:
            return fn(*args)
        finally:
            quiet_off(token)
    return wrapper


def is_tup(v) -> bool:
    return isinstance(v, tuple)


def arr(v) -> np.ndarray:
    """A scalar leaf as a float64 array (accepts Python numbers too)."""
    if is_tup(v):
        raise PrimitiveShapeError(f"expected a scalar, got a tuple of {len(v)}")
    return np.asarray(v, dtype=np.float64)


def boolean(v) -> np.ndarray:
    """Truth of a scalar leaf: non-zero is true."""
    return arr(v) != 0.0


def as_float(b) -> np.ndarray:
    return np.asarray(b, dtype=np.float64)


def rows_of(*values):
    """The shape of the first scalar leaf among ``values``, or None.

    None means only empty tuples were given: a scalar result then has no
    rows of its own and is returned 0-d (it broadcasts to any row count).
    """
    for v in values:
        if is_tup(v):
            s = rows_of(*v)
            if s is not None:
                return s
        else:
            return np.shape(v)
    return None


def full(shape, x: float) -> np.ndarray:
    return np.full(() if shape is None else shape, x, dtype=np.float64)


def zeros_like_leaf(*values) -> np.ndarray:
    return full(rows_of(*values), 0.0)


def pad(a: tuple, b: tuple, zero) -> tuple[tuple, tuple]:
    """Pad the shorter tuple with ``zero`` so both have the same length."""
    n = max(len(a), len(b))
    return a + (zero,) * (n - len(a)), b + (zero,) * (n - len(b))


def zero_for(a, b):
    return zeros_like_leaf(a, b)


def describe(v) -> str:
    return f"a tuple of {len(v)}" if is_tup(v) else "a scalar"


def select(mask: np.ndarray, a, b):
    """Per row: ``a`` where ``mask``, else ``b``; tuples elementwise, padded."""
    if is_tup(a) and is_tup(b):
        a, b = pad(a, b, zero_for(a, b))
        return tuple(select(mask, x, y) for x, y in zip(a, b))
    if is_tup(a) or is_tup(b):
        raise PrimitiveShapeError(
            f"cannot choose between {describe(a)} and {describe(b)}")
    return np.where(mask, arr(a), arr(b))


def leaves(v) -> list:
    """The scalar leaves of a value, depth first."""
    if is_tup(v):
        out = []
        for x in v:
            out.extend(leaves(x))
        return out
    return [v]


def rebuild(like, flat: list):
    """A value shaped like ``like`` whose leaves are taken from ``flat``."""
    it = iter(flat)

    def build(v):
        if is_tup(v):
            return tuple(build(x) for x in v)
        return next(it)
    return build(like)


def tree_map(fn, v):
    """Apply ``fn`` to every scalar leaf of ``v``."""
    if is_tup(v):
        return tuple(tree_map(fn, x) for x in v)
    return fn(arr(v))


def uniform_int(v, what: str) -> int:
    """A constant integer argument (same at every row), truncated like C."""
    a = np.atleast_1d(arr(v))
    if a.size == 0:
        return 0        # no rows: any index gives the same (empty) result
    if not np.all(a == a[0]):
        raise PrimitiveShapeError(f"{what} must be the same at every point")
    if not np.isfinite(a[0]):
        raise PrimitiveShapeError(f"{what} must be finite, got {a[0]}")
    return int(a[0])
