"""Runtime values as flat columns, so tables can hold them as arrays.

A runtime value (``proto_ref.runtime``) is a float64 array over rows or a
(nested) tuple of them. The kernel stores exports, received data and VM
state as a 2-D column block ``(rows, width)`` plus the value's *shape*
(its tuple nesting), and rebuilds the value for any subset of rows.
"""

from __future__ import annotations

import numpy as np


def shape_of(value):
    """The nesting of a runtime value: ``None`` for an array, a tuple of shapes otherwise."""
    if isinstance(value, tuple):
        return tuple(shape_of(v) for v in value)
    return None


def width(shape) -> int:
    if shape is None:
        return 1
    return sum(width(s) for s in shape)


def flatten(value, n: int) -> np.ndarray:
    """A runtime value over ``n`` rows as an ``(n, width)`` float64 block."""
    cols = []

    def walk(v):
        if isinstance(v, tuple):
            for x in v:
                walk(x)
        else:
            a = np.asarray(v, dtype=np.float64)
            cols.append(np.broadcast_to(a, (n,)) if a.ndim == 0 else a)

    walk(value)
    if not cols:
        return np.zeros((n, 0))
    return np.stack(cols, axis=1)


def unflatten(block: np.ndarray, shape):
    """Inverse of ``flatten``: columns back into a (nested) runtime value."""
    pos = 0

    def build(s):
        nonlocal pos
        if s is None:
            col = block[:, pos]
            pos += 1
            return np.ascontiguousarray(col)
        return tuple(build(x) for x in s)

    return build(shape)


class SlotStore:
    """Values by key over a fixed set of rows, each with a validity mask.

    Used for per-device VM state (rows = devices) and for the latest export
    of each device (its outbox). Keys are whatever the VM names its slots.
    """

    def __init__(self, n: int):
        self.n = n
        self.blocks: dict = {}
        self.valid: dict = {}
        self.shapes: dict = {}

    def read(self, key, rows: np.ndarray):
        """(value over rows, valid mask over rows); (None, all False) if never written."""
        if key not in self.blocks:
            return None, np.zeros(len(rows), dtype=bool)
        return unflatten(self.blocks[key][rows], self.shapes[key]), self.valid[key][rows].copy()

    def write(self, key, rows: np.ndarray, value, mask=None):
        """Store ``value`` (over ``rows``) where ``mask``; rows outside mask become invalid."""
        m = len(rows)
        if mask is None:
            mask = np.ones(m, dtype=bool)
        mask = np.broadcast_to(np.asarray(mask, dtype=bool), (m,))
        if key not in self.blocks or self.shapes[key] != shape_of(value):
            self.shapes[key] = shape_of(value)
            self.blocks[key] = np.zeros((self.n, width(self.shapes[key])))
            self.valid[key] = np.zeros(self.n, dtype=bool)
        if m == 0:
            return
        block = flatten(value, m)
        sel = rows[mask]
        self.blocks[key][sel] = block[mask]
        self.valid[key][rows] = mask

    def clear(self, rows: np.ndarray) -> None:
        """Forget every value of ``rows`` (a new device joins with empty state)."""
        for key in self.valid:
            self.valid[key][rows] = False
            self.blocks[key][rows] = 0.0

    def keys(self):
        return self.blocks.keys()
