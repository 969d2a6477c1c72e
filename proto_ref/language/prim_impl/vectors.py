"""Vector operations: dot, length, normalize, polar conversion, rotation.

A vector is a tuple of scalar arrays. Missing elements count as zero (so
``vdot`` pads), and 2D operations accept a 1D vector as (x, 0).
"""

from __future__ import annotations

import numpy as np

from ._base import (PrimitiveShapeError, arr, full, is_tup, pad, quiet,
                    rows_of, zero_for)


def _vector(v, what: str) -> tuple:
    if not is_tup(v):
        raise PrimitiveShapeError(f"{what} expects a vector, got a scalar")
    return tuple(arr(x) for x in v)


def _planar(v, what: str) -> tuple:
    """(x, y, rest): a vector of at most 3 elements seen in its xy plane."""
    v = _vector(v, what)
    if len(v) > 3:
        raise PrimitiveShapeError(f"{what} expects at most 3 elements, got {len(v)}")
    v = v + (zero_for(v, ()),) * (2 - len(v))
    return v[0], v[1], v[2:]


def _dot(a: tuple, b: tuple) -> np.ndarray:
    a, b = pad(a, b, zero_for(a, b))
    out = full(rows_of(a, b), 0.0)
    for x, y in zip(a, b):
        out = out + x * y
    return out


@quiet
def vdot(a, b):
    return _dot(_vector(a, "vdot"), _vector(b, "vdot"))


@quiet
def vlen(v):
    v = _vector(v, "vlen")
    return np.sqrt(_dot(v, v))


@quiet
def normalize(v):
    v = _vector(v, "normalize")
    n = np.sqrt(_dot(v, v))
    # the zero vector has no direction: MIT Proto returns it unchanged
    safe = np.where(n > 0, n, 1.0)
    return tuple(np.where(n > 0, x / safe, x) for x in v)


@quiet
def polar_to_rect(v):
    v = _vector(v, "polar-to-rect")
    if len(v) != 2:
        raise PrimitiveShapeError(f"polar-to-rect expects (r theta), got {len(v)} elements")
    r, theta = v
    return (r * np.cos(theta), r * np.sin(theta))


@quiet
def rect_to_polar(v):
    x, y, rest = _planar(v, "rect-to-polar")
    if rest:
        raise PrimitiveShapeError("rect-to-polar expects a 2D vector, got 3 elements")
    return (np.hypot(x, y), np.arctan2(y, x))


@quiet
def rotate(angle, v):
    """Counter-clockwise by ``angle`` radians; a 3D vector turns about z."""
    a = arr(angle)
    x, y, rest = _planar(v, "rotate")
    c, s = np.cos(a), np.sin(a)
    return (x * c - y * s, x * s + y * c) + rest
