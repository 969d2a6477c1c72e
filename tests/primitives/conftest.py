"""Helpers for the primitive-table tests: call an entry, build hoods."""

import numpy as np
import pytest

from proto_ref.language.primitives import lookup
from proto_ref.runtime import Neighbourhood


def call(name, *args):
    """Call a pointwise/higher entry on arrays (Python numbers become 1-row arrays)."""
    return lookup(name).impl(*(_lift(a) for a in args))


def _lift(a):
    if isinstance(a, tuple):
        return tuple(_lift(x) for x in a)
    if callable(a):
        return a
    return np.atleast_1d(np.asarray(a, dtype=float))


def vec(*xs):
    """A vector over one row."""
    return tuple(np.array([float(x)]) for x in xs)


def plain(v):
    """A value as nested Python lists (tuples) or a list (scalar rows)."""
    if isinstance(v, tuple):
        return tuple(plain(x) for x in v)
    return np.asarray(v, dtype=float).tolist()


def make_hood(lists, *, vec=None, lag=None, weight=None):
    """A Neighbourhood from per-point neighbour lists (self must be listed)."""
    n = len(lists)
    indptr = np.zeros(n + 1, dtype=np.int64)
    indptr[1:] = np.cumsum([len(l) for l in lists])
    src = np.repeat(np.arange(n), [len(l) for l in lists])
    dst = np.array([j for l in lists for j in l], dtype=np.int64)
    e = dst.size
    return Neighbourhood(
        n, indptr, src, dst,
        np.zeros((e, 2)) if vec is None else np.asarray(vec, dtype=float),
        np.zeros(e) if lag is None else np.asarray(lag, dtype=float),
        np.ones(e) if weight is None else np.asarray(weight, dtype=float))


@pytest.fixture
def hood3():
    # point 0 hears {0, 1}; point 1 hears {1, 0, 2}; point 2 hears {2}
    return make_hood([[0, 1], [1, 0, 2], [2]],
                     vec=[[0, 0], [3, 4], [0, 0], [-3, -4], [1, 0], [0, 0]],
                     lag=[0, .5, 0, .5, .25, 0],
                     weight=[1, 2, 2, 1, 4, 4])
