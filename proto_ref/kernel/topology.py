"""The structure of a batch's neighbourhood, kept between rounds.

Building a batch's ``Neighbourhood`` from its links or neighbour tables
(merging in the self edges, scattering measurements into edge order) is
the same work every round while nothing moved and no table changed. This
module keeps that structure — which edges a batch has, in which order,
where each given edge lands — keyed by what it depends on:

* a blackboard batch: the link graph's version (positions and liveness,
  ``Kernel._links_version``: None while anything moves, so a moving swarm
  is rebuilt every batch) and the batch's rows;
* a table batch: the table's entry array (replaced by every insertion,
  expiry, prune or fault, refreshed entries keep it) and the rows.

What changes every round is then read straight into edge order by one
gather per column (the self edge fixed afterwards), instead of an
allocation and a scatter. Exact measurements (vectors, the medium's
weights) are cached too while their inputs are the same objects; noisy
ones are drawn afresh, in the same order as before, so a run consumes its
random stream exactly as an uncached one.

Every array a hood shares between rounds (indptr, src, dst, is_self, vec,
weight, and ``lag`` while every value has the same age) is never written
after construction: a timing policy that changes the lags replaces the
array (timing.RoundTiming.lag), and the evaluators read measures only.
"""

from __future__ import annotations

import numpy as np

from ..runtime import BLOCK_EDGES, Neighbourhood, UniformLag, blocks_of
from .neighbourhood import merge_self

# A batch is executed in blocks of about BLOCK_EDGES edges by the one rule
# the reference interpreter blocks a medium with (runtime.blocks_of): every
# edge-sized temporary then stays small enough for the allocator to reuse
# and for the caches, instead of a fresh page-faulted mapping per
# instruction; and random primitives draw in the same order as the
# reference's blocks.

# distinct batches kept per version (free-running clocks with a tick fire
# in about period / tick recurring batches; beyond this the cache restarts)
MAX_BATCHES = 64


def _frozen(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


class KernelHood(Neighbourhood):
    """A Neighbourhood whose ranges are computed once per vector array, and
    which carries where its self edges are (``self_idx``, ascending, one per
    observer, as ``flatnonzero(is_self)``) when the kernel knows, so an
    evaluator need not search ``is_self`` for them (None: not given).

    ``src`` may be given as None: it is then derived from ``indptr`` when
    first asked for (a table group's hood is new every step, and a compiled
    evaluator reads the observers' values at their rows, not by edge); so
    may the self edges' weights (``weights_at``). ``weight`` may be given as
    a function of no argument, called when the weights are first read (the
    medium's weights gathered to every edge: a pass over the edges, and at
    10^6 devices a fresh array's page faults, for a program that never
    weighs a neighbour)."""

    _memo: list = None
    self_idx: np.ndarray = None
    # (lag, age): the lag (a ``UniformLag``) is ``age`` on every edge but the
    # self edges (0.0), as the kernel made it (a compiled kernel reads the
    # one value, and the array is then never made)
    lag_uniform: tuple = None
    _src: np.ndarray = None

    _src_of = None    # (the topology whose ``src`` this is, made when read)

    @property
    def src(self) -> np.ndarray:
        if self._src is None:
            of = self._src_of
            self._src = (of.src if of is not None
                         else np.repeat(np.arange(len(self.indptr) - 1), np.diff(self.indptr)))
        return self._src

    @src.setter
    def src(self, value) -> None:
        self._src = value

    _weight: np.ndarray = None
    _weight_fix = None
    _weight_make = None

    @property
    def weight(self) -> np.ndarray:
        make = self._weight_make
        if make is not None:      # (given as a function: made when first read)
            self._weight_make = None
            self._weight = make()
        fix = self._weight_fix
        if fix is not None:
            self._weight_fix = None
            self._weight[fix[0]] = fix[1]()
        return self._weight

    @weight.setter
    def weight(self, value) -> None:
        if callable(value):
            self._weight, self._weight_fix, self._weight_make = None, None, value
        else:
            self._weight, self._weight_fix, self._weight_make = value, None, None

    def weights_at(self, rows: np.ndarray, values) -> None:
        """The weights of edges ``rows`` are ``values()``, written when the
        weights are first read (a table group's self edges: most programs
        never read a weight)."""
        self._weight_fix = (rows, values)

    _vec: np.ndarray = None
    _vec_lazy = None

    @property
    def vec(self) -> np.ndarray:
        lazy = self._vec_lazy
        if lazy is not None and self._vec is None:   # (given lazily: made when first read)
            self._vec = lazy()
        return self._vec

    @vec.setter
    def vec(self, value) -> None:
        if isinstance(value, LazyVectors):
            self._vec, self._vec_lazy = None, value
        else:
            self._vec, self._vec_lazy = value, None

    _lag = None

    @property
    def lag(self) -> np.ndarray:
        lag = self._lag
        if type(lag) is UniformLag:   # (given lazily: made when first read)
            lag = self._lag = lag()
        return lag

    @lag.setter
    def lag(self, value) -> None:
        self._lag = value

    @property
    def lag_lazy(self):
        """The ``UniformLag`` of lags not made yet (None: made, or given)."""
        lag = self._lag
        return lag if type(lag) is UniformLag else None

    @property
    def vec_key(self):
        """What the ranges are kept by: the vectors, or where they were given
        lazily the same ``LazyVectors`` (one object while the vectors are)."""
        lazy = self._vec_lazy
        return lazy if lazy is not None else self.vec

    @property
    def vec_lazy(self):
        """The ``LazyVectors`` of vectors not made yet (None: made, or given)."""
        return self._vec_lazy if self._vec is None else None

    @property
    def n_edges(self) -> int:
        return int(self.dst.shape[0])

    @property
    def range(self) -> np.ndarray:
        memo = self._memo
        key = self.vec_key
        if memo is not None and memo[0] is key:
            return memo[1]
        r = norms(self.vec)
        if memo is not None:
            memo[:] = [key, r]
        return r


class LazyVectors:
    """A batch's (or block's) exact observer -> neighbour vectors, made when
    first read: ``positions[dst] - positions[rows[observer]]`` (``make()``,
    kept by the topology while the positions are). A program that reads only
    ranges never makes them: the ranges are taken from the positions in one
    pass (``vm.backends.jit.hood_range``), not from an (E, 2) array of fresh
    pages (256 MB at 10^6 devices). One object while the vectors are the
    same, so what is kept by it (the ranges) is kept between rounds."""

    __slots__ = ("make", "positions", "rows", "indptr", "dst", "_made")

    def __init__(self, make, positions, rows, indptr, dst):
        self.make, self.positions, self.rows, self.indptr, self.dst = \
            make, positions, rows, indptr, dst
        self._made = None

    def __call__(self) -> np.ndarray:
        if self._made is None:
            self._made = self.make()
        return self._made


def norms(vec) -> np.ndarray:
    """Each row's length, bit for bit ``sqrt(einsum("ij,ij->i", vec, vec))``.
    For a C-contiguous float64 array of one or two columns einsum adds each
    row's squares left to right from zero, which ``x*x + y*y`` does in two
    whole-column passes instead of einsum's loop per row (about 2.5x faster
    at 10^5 edges; a table platform's noisy vectors are new every batch).
    Other layouts (a Fortran-ordered pair picks the other of two nans) and
    more columns keep einsum."""
    if (type(vec) is np.ndarray and vec.dtype == np.float64 and vec.ndim == 2
            and vec.shape[1] in (1, 2) and vec.flags.c_contiguous):
        x = vec[:, 0]
        with np.errstate(over="ignore", under="ignore", invalid="ignore"):
            s = x * x
            if vec.shape[1] == 2:
                y = vec[:, 1]
                s += y * y
            return np.sqrt(s, out=s)
    return np.sqrt(np.einsum("ij,ij->i", vec, vec))


class Topology:
    """Which edges a batch has: the merged CSR and where the given edges go.

    ``rows`` observers (global ids); ``indptr`` (b+1,) with the self edges;
    ``src`` (E,) observer row; ``dst`` (E,) neighbour global id (the
    observer on self edges); ``is_self``; ``self_idx`` (b,) each self edge.
    The given (non-self) edges: ``where`` their positions, ``nbr`` their
    neighbours, ``obs`` their observers' ids, ``entries`` their table slots.
    A table's topology also has ``hood_entries``, the slot of every edge.
    ``span``: a block's edges [e0, e1) in its batch. The given-edge arrays
    are derived when first asked for (a table's batch rarely needs them).
    """

    def __init__(self, rows, indptr, src, dst, is_self, self_idx, where=None, nbr=None,
                 obs=None, entries=None, hood_entries=None, span=None):
        self.rows, self.indptr, self._src, self.dst = rows, indptr, src, dst
        self._is_self, self.self_idx = is_self, self_idx
        self._where, self._nbr, self._obs, self._entries = where, nbr, obs, entries
        self.hood_entries, self.span = hood_entries, span
        self.memo: dict = {}                  # name -> (key, value)
        self.range_memo: list = [None, None]  # (vec, range)

    # (a block's: its part of the batch's, made when first asked for)
    _src_make = None

    @property
    def src(self) -> np.ndarray:
        """Observer row of every edge (derived from ``indptr`` when first asked)."""
        if self._src is None:
            make = self._src_make
            self._src = (make() if make is not None
                         else np.repeat(np.arange(len(self.rows)), np.diff(self.indptr)))
        return self._src

    @property
    def is_self(self) -> np.ndarray:
        """Whether each edge is a self edge (from ``self_idx`` when first asked)."""
        if self._is_self is None:
            self._is_self = np.zeros(len(self.dst), dtype=bool)
            self._is_self[self.self_idx] = True
        return self._is_self

    @property
    def where(self) -> np.ndarray:
        if self._where is None:
            self._where = np.flatnonzero(~self.is_self)
        return self._where

    @property
    def nbr(self) -> np.ndarray:
        if self._nbr is None:
            self._nbr = self.dst[self.where]
        return self._nbr

    @property
    def obs(self) -> np.ndarray:
        if self._obs is None:
            self._obs = self.rows[self.src[self.where]]
        return self._obs

    @property
    def entries(self) -> np.ndarray:
        if self._entries is None and self.hood_entries is not None:
            self._entries = self.hood_entries[self.where]
        return self._entries

    @classmethod
    def build(cls, rows, indptr, nbr, entries=None, ids=None) -> "Topology":
        rows = np.asarray(rows, dtype=np.int64)
        new_indptr, dst, is_self, where, src = merge_self(rows, indptr, nbr, ids)
        obs = rows[np.repeat(np.arange(len(rows)), np.diff(indptr))]
        hood_entries = None
        if entries is not None:
            hood_entries = np.zeros(len(dst), dtype=np.int64)
            hood_entries[where] = entries
        return cls(rows, new_indptr, src, dst, is_self, np.flatnonzero(is_self), where, nbr,
                   obs, entries, hood_entries)

    @classmethod
    def of_csr(cls, rows, indptr, src, dst) -> "Topology":
        """Every device's edges, self edges included, sorted by id in each run
        (a medium's CSR): what ``build`` makes of them without their self
        edges, without the merge. The arrays are shared, so they are held as
        read-only views (a write would reach the medium)."""
        rows = np.asarray(rows, dtype=np.int64)
        indptr, src, dst = (_frozen(a) for a in (indptr, src, dst))
        is_self = src == dst
        return cls(rows, indptr, src, dst, is_self, np.flatnonzero(is_self))

    @classmethod
    def of_csr_rows(cls, rows, indptr, src, dst) -> "Topology":
        """Some devices' runs of such a CSR (``of_csr``), gathered: what
        ``build`` makes of the same runs without their self edges."""
        rows = np.asarray(rows, dtype=np.int64)
        lo = indptr[rows]
        lens = indptr[rows + 1] - lo
        new_indptr = np.zeros(len(rows) + 1, dtype=np.int64)
        np.cumsum(lens, out=new_indptr[1:])
        sel = np.arange(new_indptr[-1]) + np.repeat(lo - new_indptr[:-1], lens)
        dst = dst[sel]
        src = np.repeat(np.arange(len(rows)), lens)
        is_self = dst == rows[src]
        return cls(rows, new_indptr, src, dst, is_self, np.flatnonzero(is_self))

    @classmethod
    def of_runs(cls, rows, indptr, slots, dst, self_idx) -> "Topology":
        """A table batch: each row's run of slots, self edge in place (``hood_of``).
        (``src`` and ``is_self`` are derived when asked: a deferred batch's
        group makes its own.)"""
        rows = np.asarray(rows, dtype=np.int64)
        return cls(rows, indptr, None, dst, None, self_idx, hood_entries=slots)

    @property
    def n_edges(self) -> int:
        return int(self.dst.shape[0])

    # ---- blocks
    def blocks(self) -> list:
        """Row ranges [b0, b1) the batch executes in (one unless it is large)."""
        hit = self.memo.get("blocks")
        if hit is None:
            hit = self.memo["blocks"] = ((), block_bounds(self.indptr))
        return hit[1]

    def block(self, b0: int, b1: int) -> "Topology":
        """Rows [b0, b1) as a topology of views (observers renumbered)."""
        key = ("block", b0, b1)
        hit = self.memo.get(key)
        if hit is not None:
            return hit[1]
        e0, e1 = int(self.indptr[b0]), int(self.indptr[b1])
        he = None if self.hood_entries is None else self.hood_entries[e0:e1]
        sub = Topology(self.rows[b0:b1], self.indptr[b0:b1 + 1] - e0, None,
                       self.dst[e0:e1], self.is_self[e0:e1], self.self_idx[b0:b1] - e0,
                       hood_entries=he, span=(e0, e1))
        # (renumbered when first read: a compiled evaluator reads the rows by
        # indptr, and at 10^6 devices the blocks' are 128 MB of fresh pages)
        sub._src_make = lambda: self.src[e0:e1] - b0
        self.memo[key] = (key, sub)
        return sub

    def part(self, name, column):
        """This block's slice of its batch's ``column`` (the same view object
        while the column is, so what is cached on it stays cached)."""
        e0, e1 = self.span
        return self.cached(name, (column,), lambda: column[e0:e1])

    # ---- per-round columns in edge order
    def scatter(self, given, self_value=0.0) -> np.ndarray:
        """A column over the given edges in edge order (self edges ``self_value``)."""
        given = np.asarray(given, dtype=float)
        out = np.empty((self.n_edges,) + given.shape[1:])
        out[self.self_idx] = self_value
        out[self.where] = given
        return out

    def gather(self, column, index, self_value=0.0) -> np.ndarray:
        """``column[index]`` (an index over every edge), self edges set to ``self_value``."""
        if len(column) == 0:   # only self edges (an empty table)
            return np.full((self.n_edges,) + column.shape[1:], self_value, dtype=float)
        out = np.take(column, index, axis=0)
        out[self.self_idx] = self_value
        return out

    def cached(self, name, key, make):
        """``make()`` once while ``key`` is the same (arrays by identity, the rest
        by equality)."""
        hit = self.memo.get(name)
        if hit is not None and _same_version(hit[0], key):
            return hit[1]
        value = make()
        self.memo[name] = (tuple(key), value)
        return value

    def hood(self, vec, lag, weight) -> KernelHood:
        h = KernelHood(n=len(self.rows), indptr=self.indptr, src=self._src, dst=self.dst,
                       vec=vec, lag=lag, weight=weight, is_self=self.is_self)
        if self._src is None:      # (this topology's, when first read: ``src``)
            h._src_of = self
        h._memo = self.range_memo
        h.self_idx = self.self_idx
        return h

    # ---- received exports in edge order
    def values(self, block, valid, shape, index, every_valid=True):
        """(value, present) over edges of a store's ``block``/``valid`` gathered at
        ``index`` (every edge); the self edge holds 0 and is not present (the
        VM puts the device's own value there). One gather per column, straight
        into the contiguous columns a runtime value is made of. ``every_valid``:
        look first whether every row is valid (not worth it on a table, whose
        free slots never are)."""
        e = self.n_edges
        if block.shape[0] == 0:
            cols = [np.zeros(e) for _ in range(block.shape[1])]
            return _build(cols, shape), np.zeros(e, dtype=bool)
        cols = []
        for c in range(block.shape[1]):
            column = block[:, c]
            # (a take copies a strided column whole first; a fancy index
            # reads only the rows asked for: ~5x at 10^6 rows, 1.5e5 edges)
            col = np.take(column, index) if column.flags.c_contiguous else column[index]
            col[self.self_idx] = 0.0
            cols.append(col)
        if every_valid and valid.all():   # every sender present (the common case): no gather
            ok = self.not_self()
        else:
            ok = np.take(valid, index)
            ok[self.self_idx] = False
        return _build(cols, shape), ok

    def not_self(self) -> np.ndarray:
        """A fresh mask of the edges that are not self edges."""
        hit = self.memo.get("not_self")
        if hit is None:
            hit = self.memo["not_self"] = ((), ~self.is_self)
        return hit[1].copy()


def _build(cols: list, shape):
    """Columns back into a (nested) runtime value of ``shape`` (store.unflatten's order)."""
    it = iter(cols)

    def build(s):
        if s is None:
            return next(it)
        return tuple(build(x) for x in s)

    return build(shape)


def block_bounds(indptr: np.ndarray, block_edges: int = BLOCK_EDGES) -> list:
    """Contiguous row ranges [b0, b1) of about ``block_edges`` edges each (the
    reference's rule, ``runtime.blocks_of``)."""
    return blocks_of(indptr, block_edges)


class TopologyCache:
    """Topologies of recurring batches, valid while their version holds."""

    def __init__(self):
        self.version = None
        self.batches: dict = {}

    def get(self, version, rows, build, tag=None, stale=None) -> Topology:
        """The batch ``rows``' topology under ``version`` (objects compared by
        identity or equality), built by ``build()`` when not kept. ``tag`` is
        kept with a new topology and ``stale(tag)`` says whether a kept one
        is out of date (a table's rows changed since)."""
        if version is None:
            return build()
        if self.version is None or not _same_version(self.version, version):
            self.version = version
            self.batches = {}
        key = np.asarray(rows, dtype=np.int64).tobytes()
        hit = self.batches.get(key)
        if hit is None or (stale is not None and stale(hit[1])):
            if hit is None and len(self.batches) >= MAX_BATCHES:
                self.batches = {}
            hit = self.batches[key] = (build(), tag)
        return hit[0]

    def clear(self) -> None:
        self.version = None
        self.batches = {}


def _same_version(a, b) -> bool:
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if x is not y:
                return False
        elif x != y:
            return False
    return True
