"""Neighbourhood measures, summaries and folds over CSR edge arrays.

A neighbourhood field is a value over the edges of a ``Neighbourhood``
(edges ``indptr[i]:indptr[i+1]`` belong to point ``i``). Summaries count
only ``valid`` edges (neighbours present in the field); the ``+`` variants
also drop the self edge. Empty sets give the identity: min inf, max -inf,
any false, all true, sums 0. Everything is vectorised over points: segment
reductions use ``reduceat``, lexicographic tuple extrema one ``lexsort``,
folds one step per edge rank (up to the largest degree).
"""

from __future__ import annotations

import numpy as np

from ._base import (PrimitiveShapeError, arr, as_float, is_tup, leaves, quiet,
                    rebuild, select, tree_map)


# ---------------------------------------------------------------- measures

def nbr_range(hood):
    return np.asarray(hood.range, dtype=np.float64)


def nbr_vec(hood):
    vec = np.asarray(hood.vec, dtype=np.float64)
    return tuple(np.ascontiguousarray(vec[:, k]) for k in range(vec.shape[1]))


def nbr_angle(hood):
    vec = np.asarray(hood.vec, dtype=np.float64)
    y = vec[:, 1] if vec.shape[1] > 1 else np.zeros(vec.shape[0])
    return np.arctan2(y, vec[:, 0])


def nbr_lag(hood):
    return np.asarray(hood.lag, dtype=np.float64)


def is_self(hood):
    return as_float(hood.is_self)


def infinitesimal(hood):
    return np.asarray(hood.weight, dtype=np.float64)


# ---------------------------------------------------------------- segments

def _segment_reduce(ufunc, vals: np.ndarray, indptr: np.ndarray, identity: float):
    """``ufunc`` over each point's edge segment; ``identity`` when empty."""
    indptr = np.asarray(indptr, dtype=np.int64)
    nonempty = indptr[1:] > indptr[:-1]
    out = np.full(nonempty.size, identity, dtype=np.float64)
    if nonempty.any():
        # reduceat over the non-empty starts only: each then runs exactly to
        # the next non-empty start, i.e. to the end of its own segment
        out[nonempty] = ufunc.reduceat(np.asarray(vals, dtype=np.float64),
                                       indptr[:-1][nonempty])
    return out


def _mask(hood, valid, plus: bool) -> np.ndarray:
    ok = np.asarray(valid, dtype=bool)
    return ok & ~np.asarray(hood.is_self, dtype=bool) if plus else ok


def _scalar_reduce(ufunc, identity, values, hood, ok):
    return _segment_reduce(ufunc, np.where(ok, arr(values), identity),
                           hood.indptr, identity)


def _present(values, hood, valid, plus: bool, identity: float) -> np.ndarray:
    """``values`` on the edges a summary counts, ``identity`` elsewhere:
    ``np.where(_mask(...), values, identity)``. With every neighbour
    present that is the values themselves, or (``plus``) a copy with the
    identity at the self edges when the hood lists them (``self_edges``,
    a row subset's): a copy and a scatter instead of np.where's pass."""
    v = arr(values)
    ok = np.asarray(valid, dtype=bool)
    if v.shape == ok.shape and ok.all():
        if not plus:
            # (contiguous, as np.where's result: a reduction may take
            # another loop over strided or broadcast input)
            return np.ascontiguousarray(v)
        idx = getattr(hood, "self_edges", None)
        if idx is not None:
            out = np.array(v, dtype=np.float64, copy=True)
            out[idx] = identity
            return out
    return np.where(_mask(hood, valid, plus), v, identity)


def _lex_pick(values, hood, ok, largest: bool) -> np.ndarray:
    """Per point, the first edge holding the lexicographic min (max) value.

    -1 where the point has no valid edge. Refines the candidate edges leaf
    by leaf (keep those equal to the point's extremum of that leaf) on the
    shrinking set of candidates, so it costs a few segment reductions
    instead of a sort. nan counts as beyond every number, as in a sort.
    """
    n = hood.n
    seg = np.repeat(np.arange(n), np.diff(hood.indptr))
    idx = np.flatnonzero(np.asarray(ok, dtype=bool))    # candidates, ascending
    for leaf in leaves(values):
        if idx.size == 0:
            break
        x = arr(leaf)[idx]
        x = -x if largest else x
        s = seg[idx]
        indptr = np.concatenate(([0], np.cumsum(np.bincount(s, minlength=n))))
        num = ~np.isnan(x)
        has_num = _segment_reduce(np.maximum, num, indptr, 0.0) > 0
        best = _segment_reduce(np.minimum, np.where(num, x, np.inf), indptr, np.inf)
        # where a point's remaining candidates are all nan, keep them all
        idx = idx[np.where(has_num[s], num & (x == best[s]), True)]
    pick = np.full(n, -1, dtype=np.int64)
    s = seg[idx]
    first = np.ones(idx.size, dtype=bool)
    first[1:] = s[1:] != s[:-1]
    pick[s[first]] = idx[first]
    return pick


def _extremum(values, hood, valid, plus: bool, largest: bool):
    ident = -np.inf if largest else np.inf
    if not is_tup(values):
        ufunc = np.maximum if largest else np.minimum
        return _segment_reduce(ufunc, _present(values, hood, valid, plus, ident),
                               hood.indptr, ident)
    ok = _mask(hood, valid, plus)
    pick = _lex_pick(values, hood, ok, largest)
    has = pick >= 0
    idx = np.where(has, pick, 0)
    flat = [np.where(has, arr(x)[idx] if arr(x).size else ident, ident)
            for x in leaves(values)]
    return rebuild(values, flat)


def _logical(values, hood, valid, plus: bool, every: bool):
    if is_tup(values):
        raise PrimitiveShapeError("any-hood/all-hood expect a boolean field, got tuples")
    ok = _mask(hood, valid, plus)
    truth = as_float(arr(values) != 0.0)
    if every:
        return _scalar_reduce(np.minimum, 1.0, truth, hood, ok)
    return _scalar_reduce(np.maximum, 0.0, truth, hood, ok)


def _sum(values, hood, ok, weight=None):
    def one(x):
        term = x if weight is None else x * weight
        return _scalar_reduce(np.add, 0.0, term, hood, ok)
    return tree_map(one, values)


# ---------------------------------------------------------------- summaries

@quiet
def min_hood(values, hood, valid):
    return _extremum(values, hood, valid, plus=False, largest=False)


@quiet
def max_hood(values, hood, valid):
    return _extremum(values, hood, valid, plus=False, largest=True)


@quiet
def min_hood_plus(values, hood, valid):
    return _extremum(values, hood, valid, plus=True, largest=False)


@quiet
def max_hood_plus(values, hood, valid):
    return _extremum(values, hood, valid, plus=True, largest=True)


@quiet
def any_hood(values, hood, valid):
    return _logical(values, hood, valid, plus=False, every=False)


@quiet
def all_hood(values, hood, valid):
    return _logical(values, hood, valid, plus=False, every=True)


@quiet
def any_hood_plus(values, hood, valid):
    return _logical(values, hood, valid, plus=True, every=False)


@quiet
def all_hood_plus(values, hood, valid):
    return _logical(values, hood, valid, plus=True, every=True)


@quiet
def int_hood(values, hood, valid):
    """Quadrature of the integral: sum over valid edges of f(y) w(y)."""
    weight = np.asarray(hood.weight, dtype=np.float64)
    return _sum(values, hood, _mask(hood, valid, False), weight)


@quiet
def sum_hood(values, hood, valid):
    return _sum(values, hood, _mask(hood, valid, False))


# ---------------------------------------------------------------- folds

def _gather(values, idx):
    return tree_map(lambda x: x[idx], values)


def _fold(fn, base, values, hood, valid, plus: bool):
    """fn(acc, value) over each point's valid edges in CSR order.

    Step k handles the k-th edge of every point at once; points with fewer
    edges (or an invalid k-th edge) keep their accumulator.
    """
    ok = _mask(hood, valid, plus)
    indptr = np.asarray(hood.indptr, dtype=np.int64)
    deg = np.diff(indptr)
    acc = base
    if ok.size == 0:
        return acc
    for k in range(int(deg.max(initial=0))):
        edge = np.where(deg > k, indptr[:-1] + k, 0)
        take = (deg > k) & ok[edge]
        if not take.any():
            continue
        acc = select(take, fn(acc, _gather(values, edge)), acc)
    return acc


@quiet
def fold_hood(fn, base, values, hood, valid):
    return _fold(fn, base, values, hood, valid, plus=False)


@quiet
def fold_hood_plus(fn, values, hood, valid):
    """MIT Proto's (fold-hood-plus* f field): no base; the first present
    value (in CSR order, the point itself included) starts the fold, and a
    point that hears no one gets its own value back without a call of f."""
    ok = _mask(hood, valid, False)
    indptr = np.asarray(hood.indptr, dtype=np.int64)
    deg = np.diff(indptr)
    n_e = ok.size
    # first present edge of each point (the self edge is always present)
    rank = np.where(ok, np.arange(n_e), n_e)
    first = np.full(deg.size, n_e, dtype=np.int64)
    has = deg > 0
    if n_e:
        first[has] = np.minimum.reduceat(rank, indptr[:-1][has])
    first = np.minimum(first, max(n_e - 1, 0))
    acc = _gather(values, first) if n_e else values
    for k in range(int(deg.max(initial=0))):
        edge = np.where(deg > k, indptr[:-1] + k, 0)
        take = (deg > k) & ok[edge] & (edge != first)
        if not take.any():
            continue
        acc = select(take, fn(acc, _gather(values, edge)), acc)
    return acc
