"""Shared helpers: run Proto text on a tiny medium with the reference driver."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from proto_ref.language.loader import parse
from proto_ref.runtime import Neighbourhood
from proto_ref.semantics.reference import run


class TinyMedium:
    """A hand-made medium with explicit weights (for hand-computed tests).

    Same interface as ``semantics.medium.Medium``: unit-disk neighbourhoods
    in CSR order with the self edge, exact vectors, lag = period except 0 on
    the self edge, weight = weights[dst].
    """

    def __init__(self, positions, radius, weights=None, period=1.0):
        p = np.asarray(positions, dtype=float)
        self.positions = p.reshape(len(p), -1)
        self.n, self.dim = self.positions.shape
        self.radius = float(radius)
        self.period = float(period)
        self.weights = (np.ones(self.n) if weights is None
                        else np.asarray(weights, dtype=float))

    def neighbourhood(self) -> Neighbourhood:
        tree = cKDTree(self.positions)
        lists = tree.query_ball_point(self.positions, self.radius)
        src = np.concatenate([np.full(len(l), i) for i, l in enumerate(lists)]).astype(np.int64)
        dst = np.concatenate([np.sort(l) for l in lists]).astype(np.int64)
        indptr = np.concatenate([[0], np.cumsum([len(l) for l in lists])]).astype(np.int64)
        vec = self.positions[dst] - self.positions[src]
        lag = np.where(src == dst, 0.0, self.period)
        return Neighbourhood(n=self.n, indptr=indptr, src=src, dst=dst, vec=vec, lag=lag,
                             weight=self.weights[dst])

    def moved(self, new_positions):
        return TinyMedium(new_positions, self.radius, self.weights, self.period)


# Three points on a line, 1 m apart, range 1.5: 0 hears 1, 1 hears 0 and 2.
LINE3 = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]


def trace(src: str, positions=LINE3, radius=1.5, rounds=1, weights=None, environment=None,
          rng=None, motion=None, period=1.0):
    medium = TinyMedium(positions, radius, weights, period)
    return run(parse(src), medium, rounds=rounds, environment=environment,
               rng=rng or np.random.default_rng(0), motion=motion)


def values(src: str, **kw) -> list:
    """The program's value per round, as lists (tuples as lists of arrays)."""
    return [_plain(r.value) for r in trace(src, **kw).rounds]


def final(src: str, **kw):
    return _plain(trace(src, **kw).final.value)


def _plain(v):
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return np.asarray(v).tolist()
