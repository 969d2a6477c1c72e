"""Async firing in a few batches: executions deferred and run together.

On a free-running platform the devices fire at about period / tick
instants a round, each instant a small batch, and a batch pays the VM's
per-instruction overhead whatever its size. Yet what a device's execution
produces is not seen by anyone until it broadcasts, half a period later:
its exports wait in ``pending``, its state is its own. So the executions of
consecutive instants can run as ONE batch — as long as each device's
*inputs* are read at its own instant and nothing the group produces is
read before the group runs.

A ``Group`` collects, per instant, what the batch reads there (its
neighbourhood, the board's values over its edges, dt, first): on a
neighbour-table platform each member's slots' records are copied at its
instant straight into the group's columns (``TableJoin``, decoded once when
the group runs); on a blackboard the board is read when the group runs,
through the rows replaced since each member's instant (``Overwritten``).
Static sensors are read once over the swarm (sensing.py); others are
read when the group runs, at each member's instant (nothing they depend
on can have changed: see ``Kernel._can_group``). The kernel runs the group
(``flush``) before anything could see its results or change its inputs'
meaning: a member's broadcast, a member firing again, a fault, the end of
the run. The group's exports are applied at once (the members' rows are
disjoint); actuators and records member by member, in instant order. Each member sees
exactly what it would have seen in its own instant's batch, so a run is
bit-identical to an ungrouped one (tests/kernel/test_grouping.py). A group
holds at most one block of edges (topology.BLOCK_EDGES): a larger group would
miss the caches every block is sized for, and a batch that big pays its VM
overhead only once anyway.

Only used where that reasoning holds (``Kernel._can_group``): free-running
clocks, no motion the program drives, no drive constraints, no program
distribution, trace or watch, no random primitive (a group draws in
another order). Neighbour tables change between a group's instants only
by receipts, which no member's result reaches before the member sends;
count weights change only with a device's own execution.
"""

from __future__ import annotations

import numpy as np

from ..runtime import RoundOutput, nonzero_count
# (by module: a test's patch of the loop is seen, with no import paid a batch)
from . import compiled_join
from .neighbourhood import void
from .store import _copy_into, same_bits
from .topology import BLOCK_EDGES, KernelHood, _build


class Segment:
    """One instant's batch, read at its instant, run later."""

    def __init__(self, rows, t, hood, received, dt, first):
        self.rows, self.t, self.hood, self.dt, self.first = rows, t, hood, dt, first
        self.received = received       # key -> (value, valid) | None, read at t
        self.n = len(rows)
        self.n_edges = hood.n_edges

    @property
    def indptr(self) -> np.ndarray:
        return self.hood.indptr


class BoardSegment:
    """One instant's blackboard batch: its edge structure and measurements read
    at its instant; the board's values and ages are read when the group runs,
    as they were at this instant (``Overwritten``)."""

    def __init__(self, rows, t, topo, vec, weight, dt, first):
        self.rows, self.t, self.topo, self.dt, self.first = rows, t, topo, dt, first
        self.vec, self.weight = vec, weight
        self.n = len(rows)
        self.n_edges = topo.n_edges

    @property
    def indptr(self) -> np.ndarray:
        return self.topo.indptr


# edges of records split at a time (256 kB of 64-byte records: in a core's
# L2, reused piece after piece; at 10^4 devices, instants alternated in one
# run, ~1 % under 8192, and 2048 no better)
PIECE = 1 << 12


class TableSegment:
    """One instant's neighbour-table batch: its edges' records were copied at
    its instant into the group's columns (``TableJoin``), edges ``span``
    (``indptr`` counted from the group's edge 0)."""

    def __init__(self, rows, t, indptr, span, dt, first):
        self.rows, self.t, self.indptr, self.span = rows, t, indptr, span
        self.dt, self.first = dt, first
        self.n = len(rows)
        self.n_edges = span[1] - span[0]


class TableJoin:
    """What a group of neighbour-table segments read, column by column, side
    by side in the group's edge order.

    A segment's slots' records are gathered at its instant (later receipts
    rewrite the slots, insertions and expiries move them) and split at once
    into the group's columns — vectors, ages, weights, validity bits, the
    exports' columns — while the copy is in the caches (under numba, one
    compiled loop writes them straight from the table: ``add_runs``,
    compiled_join.py; the same bits). When the group runs, its
    neighbourhood is those columns as they are: no concatenation of the
    segments' arrays, and every export is decoded once over the group. The
    segments must agree on the table's layout (its columns and exports) and
    on the exports' shapes (``fits``); a segment that does not runs the group
    first.
    """

    def __init__(self, table, shapes: dict, medium: bool, edges: int, rows: int = 0):
        self.keys = dict(table.keys)       # key -> (first column, width, bit column, bit)
        self.layout = (table.record.shape[1], len(table.keys))
        self.shapes = shapes
        self.medium = medium               # weights of the medium (else the records')
        self.fields = table.fields
        self.dim = table.dim
        self.cap = 0
        self.e = 0
        # the segments' rows side by side: each row's first edge (one more:
        # the edge after the last), its self edge and own weight, counted
        # from the group's edge 0 (written in place: none joined at the read)
        self.n = 0
        self.row_cap = 0
        self.indptr = np.zeros(1, dtype=np.int64)
        self.self_idx = np.zeros(0, dtype=np.int64)
        self.own = np.zeros(0)
        # whether every segment's self edges are written as ``read`` hands
        # them out (the compiled join's: vector and age 0, bits all ones,
        # ``every`` each bit column's AND over the others)
        self.selfs_done = True
        # the exports' columns and the validity bits (as integers from the
        # copy on: exact below 2^52) as the rows of one array each, so one
        # compiled loop writes them all (``compiled_join``)
        self.bit_cols = np.array(sorted({k[2] for k in self.keys.values()}), dtype=np.int64)
        self.col_keys = [(key, i) for key, (_c, w, _bc, _b) in self.keys.items()
                         for i in range(w)]
        self.src_cols = np.array([self.keys[key][0] + i for key, i in self.col_keys],
                                 dtype=np.int64)
        self.every = np.full(len(self.bit_cols), -1, dtype=np.int64)
        # export columns 2p and 2p + 1 told apart by the compiled join (0:
        # the same bits on every edge but the self edges)
        self.differ = np.zeros(len(self.col_keys) // 2, dtype=np.int64)
        self.col_index = {ck: j for j, ck in enumerate(self.col_keys)}
        self._grow(edges)
        self._rows(rows)   # (room made for ``rows`` rows, none taken)

    def _views(self) -> None:
        """Each bit column and export column as its row of its block."""
        self.bits = {int(bc): self.bit_block[j] for j, bc in enumerate(self.bit_cols)}
        self.cols = {ck: self.col_block[j] for j, ck in enumerate(self.col_keys)}

    def fits(self, table, shapes: dict) -> bool:
        return (table.record.shape[1], len(table.keys)) == self.layout and shapes == self.shapes

    def _grow(self, need: int) -> None:
        cap = max(need, 2 * self.cap, 1)
        e = self.e

        def wider(old, shape, dtype=float, block=False):
            new = np.empty(shape, dtype=dtype)
            if old is not None and e:
                if block:   # (edges along the rows of a block)
                    new[:, :e] = old[:, :e]
                else:
                    new[:e] = old[:e]
            return new

        get = self.__dict__.get
        self.vec = wider(get("vec"), (cap, self.dim))
        self.lag = wider(get("lag"), cap)
        self.weight = wider(get("weight"), cap)
        self.dst = wider(get("dst"), cap, np.int64)
        self.bit_block = wider(get("bit_block"), (len(self.bit_cols), cap), np.int64, True)
        self.col_block = wider(get("col_block"), (len(self.col_keys), cap), float, True)
        self._views()
        self.cap = cap

    def _rows(self, n: int) -> tuple:
        """Room for ``n`` more rows; the next ``n`` rows' (indptr, one longer,
        self_idx, own)."""
        r0, r1 = self.n, self.n + n
        if r1 > self.row_cap:
            cap = max(r1, 2 * self.row_cap, 64)
            indptr = np.empty(cap + 1, dtype=np.int64)
            indptr[:r0 + 1] = self.indptr[:r0 + 1]
            self.indptr = indptr
            for name, dtype in (("self_idx", np.int64), ("own", float)):
                new = np.empty(cap, dtype=dtype)
                if r0:
                    new[:r0] = getattr(self, name)[:r0]
                setattr(self, name, new)
            self.row_cap = cap
        return self.indptr[r0:r1 + 1], self.self_idx[r0:r1], self.own[r0:r1]

    def add(self, table, topo, t: float, weights: np.ndarray) -> tuple:
        """Copy batch ``topo``'s records (``table``'s, now, at ``t``) into the
        group's columns; its edges' span in the group and its indptr."""
        m = topo.n_edges
        e0, e1 = self.e, self.e + m
        if e1 > self.cap:
            self._grow(e1)
        # a piece of the records at a time, split while it is in the caches
        # (a large batch's records would be read from memory once per column)
        slots = topo.hood_entries
        # (the rows' timeouts, read with the rest: their expiry bounds made
        # exact; as the bits of the floats, see ``NeighbourTable.bound``)
        expires = np.empty(m, dtype=np.int64)
        for c0 in range(0, m, PIECE):
            c1 = min(c0 + PIECE, m)
            # (into a kept work array, cached from the last piece's)
            rec = table.records_of(slots[c0:c1], kept="join")
            self._split(rec, e0 + c0, e0 + c1, t)
            expires[c0:c1] = rec.view(np.int64)[:, 0]
        table.bound(topo.rows, topo.indptr, expires)
        if self.medium:
            np.take(weights, topo.dst, out=self.weight[e0:e1], mode="clip")   # (ids in range)
        self.dst[e0:e1] = topo.dst
        indptr, self_idx, own = self._rows(len(topo.rows))
        np.add(topo.indptr, e0, out=indptr)
        np.add(topo.self_idx, e0, out=self_idx)
        if not self.medium:
            np.take(weights, topo.rows, out=own, mode="clip")
        self.n += len(topo.rows)
        self.e = e1
        self.selfs_done = False   # (``read`` writes them)
        return (e0, e1), indptr

    @staticmethod
    def edges_of(table, rows: np.ndarray) -> int:
        """The edges of batch ``rows`` on ``table``: its rows' entries and own slots."""
        return int(np.take(table.count, rows).sum()) + len(rows)

    def add_runs(self, table, rows: np.ndarray, m, t: float, weights: np.ndarray) -> tuple:
        """``add`` of batch ``rows`` (``m`` edges, None: not counted yet; its
        runs of ``table``'s slots, as ``NeighbourTable.hood_of`` lists them)
        by one compiled loop straight from the table (``compiled_join``):
        the same columns and expiry bounds (``NeighbourTable.bound``), no
        topology, no copy of the records. The loop counts the runs itself,
        and writes nothing if they would not fit the columns (they are then
        counted here, and the columns widened)."""
        e0 = self.e
        if m is not None and e0 + m > self.cap:
            self._grow(e0 + m)
        rows = np.ascontiguousarray(rows, dtype=np.int64)   # (one compiled signature)
        indptr, self_idx, own = self._rows(len(rows))
        f = self.fields
        for _try in range(2):
            end = compiled_join.join_runs(
                table.record, table.sender, table.count, table.self_pos, table.soonest, rows,
                table.width, float(t), e0, f["stamp"], f["weight"], f["vec"].start,
                self.medium, weights, self.src_cols, self.bit_cols, self.vec,
                self.lag, self.weight, self.dst, self.col_block, self.bit_block,
                indptr, self_idx, own, self.every, self.differ)
            if end >= 0 or m is not None:
                break
            m = self.edges_of(table, rows)   # (beyond the columns: widened, joined again)
            self._grow(e0 + m)
        if end < 0 or (m is not None and end != e0 + m):
            # (the kernel counted them on this table, at this instant)
            raise RuntimeError(f"a table batch's runs are not the {m} edges counted")
        self.n += len(rows)
        self.e = end
        return (e0, end), indptr

    def _split(self, rec: np.ndarray, e0: int, e1: int, t: float) -> None:
        """Records ``rec`` (read at ``t``) into the columns' edges [e0, e1)."""
        f = self.fields
        m = e1 - e0
        # the vectors as one item per edge (their columns are adjacent in a
        # record and in ``vec``): one strided copy, not one per coordinate
        item = void(8 * self.dim)
        if m and self.dim:
            np.copyto(self.vec[e0:e1].view(item).reshape(m),
                      np.ndarray((m,), dtype=item, buffer=rec, offset=8 * f["vec"].start,
                                 strides=(rec.strides[0],)))
        np.subtract(t, rec[:, f["stamp"]], out=self.lag[e0:e1])
        if not self.medium:
            self.weight[e0:e1] = rec[:, f["weight"]]
        for bc, col in self.bits.items():
            col[e0:e1] = rec[:, bc]
        for (key, i), col in self.cols.items():
            col[e0:e1] = rec[:, self.keys[key][0] + i]

    def read(self):
        """(hood, received) of the group (its columns' own arrays: one group
        reads them once)."""
        e, n = self.e, self.n
        indptr, self_idx = self.indptr[:n + 1], self.self_idx[:n]
        is_self = np.zeros(e, dtype=bool)
        is_self[self_idx] = True
        vec, lag, weight = self.vec[:e], self.lag[:e], self.weight[:e]
        if not self.selfs_done:
            _zero_rows(vec, self_idx)
            lag[self_idx] = 0.0
        # (``src`` derived when first asked, the self edges' weights written
        # when first read: KernelHood)
        hood = KernelHood(n=n, indptr=indptr, src=None, dst=self.dst[:e], vec=vec,
                          lag=lag, weight=weight, is_self=is_self)
        if not self.medium:
            own = self.own[:n]
            hood.weights_at(self_idx, lambda: own)
        hood.self_idx = self_idx
        hood._memo = [None, None]
        return hood, self._reader(self_idx)

    def _same_column(self, key, other, i: int, cols: dict, self_idx) -> bool:
        """Whether column ``i`` of ``key`` and of ``other`` are the same bits
        on every edge but the self edges: as the compiled join told them
        apart when they are one of its pairs, else compared."""
        a, b = self.col_index[(key, i)], self.col_index[(other, i)]
        lo, hi = min(a, b), max(a, b)
        if self.selfs_done and lo % 2 == 0 and hi == lo + 1:
            return not self.differ[lo >> 1]
        return _same_but_self(cols[(key, i)], cols[(other, i)], self_idx)

    def _reader(self, self_idx):
        e = self.e
        keys, shapes = self.keys, self.shapes
        # (the columns' self edges are left as they are: a copy handed out
        # gets them zeroed while it is in the caches, and a lent column's
        # are not read, the evaluator's own value standing there)
        cols = {k: c[:e] for k, c in self.cols.items()}
        # Each bit column's AND over the edges, the self edges set to all
        # ones first (their records are none of theirs; ``present`` masks
        # them off anyway): a key whose bit survives arrived on every edge,
        # so its validity is the non-self edges, made once for every such
        # key instead of a test of every edge per key (the common case: every
        # neighbour runs the program, every export in its domain).
        full = {}
        for j, (bc, col) in enumerate(self.bits.items()):
            if self.selfs_done:   # (ANDed by the join, the self edges all ones)
                full[bc] = int(self.every[j])
                continue
            bits = col[:e]
            bits[self_idx] = -1
            full[bc] = int(np.bitwise_and.reduce(bits)) if e else -1
        every_key = {key: bool((full[bc] >> bit) & 1) for key, (_c, _w, bc, bit) in keys.items()}
        masks: dict = {}

        def not_self():
            ok = masks.get(None)
            if ok is None:
                ok = masks[None] = np.ones(e, dtype=bool)
                ok[self_idx] = False
            return ok

        def present(key):
            """Key ``key``'s validity over the edges (kept: hand out copies)."""
            if every_key[key]:
                return not_self()
            ok = masks.get(key)
            if ok is None:
                _c, _w, bc, bit = keys[key]
                ok = masks[key] = (self.bits[bc][:e] & (1 << bit)) != 0
                ok[self_idx] = False
            return ok

        def received(key):
            if key not in keys:
                return None
            # (copies: the evaluator may write what it is given)
            got = [_zeroed(cols[(key, i)], self_idx) for i in range(keys[key][1])]
            return _build(got, shapes.get(key)), present(key).copy()

        def every(key) -> bool:
            """Whether ``received(key)``'s validity is every edge but the self
            edges (the evaluator then need not read it)."""
            return every_key.get(key, False)

        def same(key, other) -> bool:
            """Whether ``received(key)`` is, bit for bit, ``received(other)``:
            the group's columns compared, not gathered again."""
            if key not in keys or other not in keys or shapes.get(key) != shapes.get(other):
                return False
            wa, wb = keys[key][1], keys[other][1]
            if wa != wb or not all(self._same_column(key, other, i, cols, self_idx)
                                   for i in range(wa)):
                return False
            if every_key[key] and every_key[other]:
                return True
            return bool(np.array_equal(present(key), present(other)))

        def rows(key):
            """As ``Kernel._reader``'s: a scalar export's column lent as it is,
            ``(column, valid, None)``: here the column and its validity are
            over the edges already, so there is no index (a compiled kernel
            then reads the group's column itself: no copy, and a second nbr
            of the same value reads its own column instead of comparing the
            two). An empty export has no column, ``(None, valid, None)``; a
            tuple none at all (None)."""
            if key not in keys:
                return None
            shape = shapes.get(key)
            if shape is not None and shape != ():
                return None
            valid = _all_valid(e) if every_key[key] else present(key)
            column = None if shape == () else cols[(key, 0)]
            return column, valid, None

        received.fresh = True   # new arrays on every call: the evaluator may write them
        received.same = same
        received.every = every
        received.rows = rows
        return received


# every edge valid, lent by the table readers (read-only; each size a view of
# the largest made yet)
_ALL_VALID = [np.ones(0, dtype=bool)]


def _all_valid(e: int) -> np.ndarray:
    base = _ALL_VALID[0]
    if base.shape[0] < e:
        base = np.ones(max(e, 2 * base.shape[0]), dtype=bool)
        base.flags.writeable = False
        _ALL_VALID[0] = base
    return base[:e]


def _zeroed(col: np.ndarray, self_idx: np.ndarray) -> np.ndarray:
    """A copy of a group's column with its self edges 0 (``received``'s)."""
    out = col.copy()
    out[self_idx] = 0.0
    return out


def _same_but_self(a: np.ndarray, b: np.ndarray, self_idx: np.ndarray) -> bool:
    """Whether two columns hold the same bits with their self edges zeroed
    (as ``received`` hands them out): compared as they are first (the self
    edges' records are alike in the common case), then, where they differ,
    without what their self edges hold."""
    if same_bits(a, b):
        return True
    return same_bits(_zeroed(a, self_idx), _zeroed(b, self_idx))


def _zero_rows(a: np.ndarray, rows: np.ndarray) -> None:
    """``a[rows] = 0.0`` for a C-contiguous float block, each row written as one
    item (a row of ``+0.0`` is all zero bits): one scatter, not numpy's
    two-dimensional assignment."""
    if a.ndim == 2 and a.shape[1] and a.flags.c_contiguous and a.dtype == np.float64:
        item = void(8 * a.shape[1])
        a.view(item)[:, 0][rows] = np.zeros((), dtype=item)
    else:
        a[rows] = 0.0


class Overwritten:
    """What the board held before the broadcasts of a group's window.

    A blackboard segment reads the board when the group runs, not at its
    instant: one gather per export over the whole group instead of one per
    instant. The board changes in between only by broadcasts (faults, new
    programs and the members' own broadcasts run the group first), so each
    device broadcasting while a group waits has its previous board row kept
    here with the instant it was replaced; an edge of a segment older than
    that instant reads the kept row. One kept row per device is enough: a
    device broadcasts once per execution, and an execution in the window
    makes it a member, whose broadcast runs the group first. A new export (a
    new key or shape) runs the group first too (``conflicts``, which also
    guards the one-row rule).
    """

    def __init__(self, n_devices: int):
        self.when = np.full(n_devices, -np.inf)   # instant the board row was replaced
        self.stamp = np.full(n_devices, np.nan)
        self.blocks: dict = {}
        self.valid: dict = {}
        self.saved: list = []                     # (instant, rows replaced), in time order
        self.last = -np.inf                       # the latest instant a row was replaced
        # the keys some kept row of is not valid (``all_valid``)
        self.invalid: set = set()

    def conflicts(self, send, pending, board) -> bool:
        if self.saved and nonzero_count(self.when[send] > -np.inf):   # (.any(), by a count)
            return True
        return any(key not in board.blocks or board.shapes[key] != pending.shapes[key]
                   for key in pending.keys())

    def save(self, board, stamps, send, t: float) -> None:
        """Keep the board rows of ``send`` before their broadcast at ``t``."""
        for key in board.keys():
            block = board.blocks[key]
            mine = self.blocks.get(key)
            if mine is None or mine.shape != block.shape:
                mine = self.blocks[key] = np.zeros_like(block)
                self.valid[key] = np.zeros(block.shape[0], dtype=bool)
                if any(len(rows) for _t, rows in self.saved):
                    self.invalid.add(key)   # (the rows kept before: no longer valid)
            if block.shape[1]:
                _copy_into(mine, block, send)
            ok = board.valid[key][send]
            self.valid[key][send] = ok
            if nonzero_count(ok) != ok.shape[0]:
                self.invalid.add(key)
        self.stamp[send] = stamps[send]
        self.when[send] = t
        self.saved.append((t, send))
        self.last = t

    def all_valid(self, key) -> bool:
        """Whether every row kept of ``key`` is valid (``valid[key]`` over every
        saved rows array: the rows of two saves are disjoint, one kept row per
        device), known from the saves, not read again."""
        return key not in self.invalid

    def clear(self) -> None:
        for _t, rows in self.saved:
            self.when[rows] = -np.inf
        self.saved = []
        self.last = -np.inf
        self.invalid = set()


class BoardJoin:
    """The edge structure of a group of blackboard segments, side by side
    (observers renumbered), kept while the segments' topologies recur."""

    def __init__(self, topos: list):
        self.topos = topos
        if len(topos) == 1:
            t = topos[0]
            self.indptr, self.src, self.dst, self.is_self = t.indptr, t.src, t.dst, t.is_self
            self.rows = t.rows
        else:
            e_off = np.cumsum([0] + [t.n_edges for t in topos])
            n_off = np.cumsum([0] + [len(t.rows) for t in topos])
            self.indptr = np.concatenate([t.indptr[:-1] + e for t, e in zip(topos, e_off)]
                                         + [[e_off[-1]]]).astype(np.int64)
            self.src = np.concatenate([t.src + o for t, o in zip(topos, n_off)])
            self.dst = np.concatenate([t.dst for t in topos])
            self.is_self = np.concatenate([t.is_self for t in topos])
            self.rows = np.concatenate([t.rows for t in topos])
        e = np.cumsum([0] + [t.n_edges for t in topos])
        self.spans = list(zip(e[:-1].tolist(), e[1:].tolist()))
        self.seg_dst = [self.dst[e0:e1] for e0, e1 in self.spans]
        self.self_idx = np.flatnonzero(self.is_self)
        self.obs = self.rows[self.src]          # observer (global id) of every edge
        self.not_self = ~self.is_self
        self.memo: dict = {}
        self.range_memo = [None, None]

    def matches(self, topos: list) -> bool:
        return len(topos) == len(self.topos) and all(a is b for a, b in zip(topos, self.topos))

    def read(self, segments: list, board, stamps, kept: Overwritten, period):
        """(hood, received) of the group: every edge's age and value as its
        segment's instant found them.

        Segment by segment, latest first, the device column is taken into the
        segment's edges, then the kept rows of the devices that broadcast
        between this segment's instant and the next older one put back: one
        copy of the column and one write per kept row, not a pass per edge."""
        times = [s.t for s in segments]
        lag = self._gather(stamps, kept.stamp, kept, times)
        for (e0, e1), t in zip(self.spans, times):
            np.subtract(t, lag[e0:e1], out=lag[e0:e1])
        if np.isnan(stamps).any() or any(np.isnan(kept.stamp[rows]).any()
                                         for _t, rows in kept.saved):
            # a neighbour not heard yet: its next value will be one period old
            # (the observer's period)
            never = np.flatnonzero(np.isnan(lag))
            lag[never] = np.take(period, self.obs[never])
        lag[self.self_idx] = 0.0
        vec = _joined_column(self.memo, "vec", [s.vec for s in segments])
        weight = _joined_column(self.memo, "weight", [s.weight for s in segments])
        hood = KernelHood(n=len(self.rows), indptr=self.indptr, src=self.src, dst=self.dst,
                          vec=vec, lag=lag, weight=weight, is_self=self.is_self)
        hood._memo = self.range_memo
        return hood, self._reader(board, kept, times)

    def _gather(self, current, old, kept: Overwritten, times: list, dtype=float) -> np.ndarray:
        """A device column read into every edge, each segment's as its instant
        saw it: ``old`` (the kept column) for the devices whose row was
        replaced after that instant."""
        out = np.empty(len(self.dst), dtype=dtype)
        saves = kept.saved
        k = len(saves)
        src = current
        for i in range(len(times) - 1, -1, -1):
            t = times[i]
            while k and saves[k - 1][0] > t:   # replaced after this instant: as it was
                k -= 1
                if src is current:
                    src = current.copy()
                rows = saves[k][1]
                src[rows] = old[rows]
            e0, e1 = self.spans[i]
            np.take(src, self.seg_dst[i], out=out[e0:e1], mode="clip")
        return out

    def _reader(self, board, kept: Overwritten, times: list):
        self_idx = self.self_idx
        any_stale = bool(kept.saved) and kept.last > times[0]

        def received(key):
            if key not in board.blocks:
                return None
            block, valid = board.blocks[key], board.valid[key]
            kb = kept.blocks[key] if any_stale else None
            cols = []
            for c in range(block.shape[1]):
                col = self._gather(block[:, c], None if kb is None else kb[:, c], kept, times)
                col[self_idx] = 0.0
                cols.append(col)
            kv = kept.valid[key] if any_stale else None
            if (nonzero_count(valid) == valid.size   # (valid.all(), a fifth of its time)
                    and (kv is None or kept.all_valid(key))):
                ok = self.not_self.copy()   # every sender present: no gather
            else:
                ok = self._gather(valid, kv, kept, times, dtype=bool)
                ok[self_idx] = False
            return _build(cols, board.shapes[key]), ok

        def same(key, other) -> bool:
            """Whether ``received(key)`` is bit for bit ``received(other)``: the
            board's rows and the kept rows compared, not the gathered edges
            (the kept blocks of two keys are written at the same rows, so
            whole-block equality is enough; a key kept fewer times says no)."""
            if not board.same(key, other):
                return False
            if not any_stale:
                return True
            kb, kv = kept.blocks, kept.valid
            return (key in kb and other in kb and same_bits(kb[key], kb[other])
                    and np.array_equal(kv[key], kv[other]))

        def rows(key):
            """As ``Kernel._reader``'s: the board's scalar column itself, with the
            group's edge index, when every edge reads the board as it is now
            (no row replaced after an older segment's instant); None otherwise."""
            return None if any_stale else board.column(key, self.dst)

        vouched: dict = {}

        def every(key) -> bool:
            """Whether ``key`` arrived on every edge but the self edges: every
            device's posted value valid, and every kept row's (``received``'s
            validity then the not-self edges': not gathered by a reader that
            asks this first, as a presence place does)."""
            hit = vouched.get(key)
            if hit is None:
                valid = board.valid.get(key)
                hit = vouched[key] = (valid is not None and key in board.blocks
                                      and nonzero_count(valid) == valid.size
                                      and (not any_stale or kept.all_valid(key)))
            return hit

        received.fresh = True   # new arrays on every call: the evaluator may write them
        received.same = same
        received.rows = rows
        received.every = every
        return received


class Group:
    """Deferred batches of consecutive instants (each device at most once)."""

    def __init__(self, n_devices: int):
        self.segments: list = []
        self.edges = 0
        self.member = np.zeros(n_devices, dtype=bool)
        self._joined = {}          # combined edge structure of recurring groups
        self.kept = Overwritten(n_devices)   # the board before the window's broadcasts
        self._board_joins: list = []
        self.table_join = None     # the table segments' columns (TableJoin)

    def __len__(self) -> int:
        return len(self.segments)

    def full(self, limit: int) -> bool:
        """Whether another segment like the last would take the group past
        ``limit`` edges (it is then run before this instant's broadcasts,
        which it would otherwise have to keep rows for)."""
        return bool(self.segments) and self.edges + self.segments[-1].n_edges > limit

    def has_any(self, rows) -> bool:
        return bool(len(self.segments)) and nonzero_count(self.member[rows]) != 0

    def add(self, seg: Segment) -> None:
        self.segments.append(seg)
        self.edges += seg.n_edges
        self.member[seg.rows] = True

    def clear(self) -> None:
        for seg in self.segments:
            self.member[seg.rows] = False
        self.segments = []
        self.edges = 0
        self.kept.clear()
        self.table_join = None

    def add_table(self, table, topo, rows, t, dt, first, weights, shapes, medium,
                  edges: int = None) -> None:
        """Defer a neighbour-table batch: its records copied now (``TableJoin``);
        ``topo`` None: by the compiled loop (``TableJoin.add_runs``), the
        batch's runs of ``edges`` slots (None: not counted) read from the table."""
        m = topo.n_edges if topo is not None else edges
        if self.table_join is None:
            if m is None:   # (the first batch's count sizes the columns)
                m = TableJoin.edges_of(table, rows)
            # (room for a few segments like this one, within a block)
            self.table_join = TableJoin(table, shapes, medium,
                                        max(m, min(8 * m, BLOCK_EDGES)), 8 * len(rows))
        join = self.table_join
        if topo is None:
            span, indptr = join.add_runs(table, rows, m, t, weights)
        else:
            span, indptr = join.add(table, topo, t, weights)
        self.add(TableSegment(rows, t, indptr, span, dt, first))

    def board_join(self) -> BoardJoin:
        """The blackboard segments' joined structure (recurring groups kept)."""
        topos = [s.topo for s in self.segments]
        for j in self._board_joins:
            if j.matches(topos):
                return j
        j = BoardJoin(topos)
        self._board_joins = [j] + self._board_joins[:15]
        return j

    # ---- the combined batch
    def rows(self) -> np.ndarray:
        return np.concatenate([s.rows for s in self.segments])

    def bounds(self) -> list:
        edges = np.cumsum([0] + [s.n for s in self.segments])
        return list(zip(edges[:-1], edges[1:]))

    def hood(self) -> KernelHood:
        """The segments' neighbourhoods side by side (observers renumbered)."""
        hoods = [s.hood for s in self.segments]
        key = tuple(id(h.dst) for h in hoods)
        hit = self._joined.get(key)
        if hit is None or any(a is not h.dst for a, h in zip(hit[0], hoods)):
            if len(self._joined) >= 16:
                self._joined = {}
            e_off = np.cumsum([0] + [h.n_edges for h in hoods])
            n_off = np.cumsum([0] + [h.n for h in hoods])
            indptr = np.concatenate([h.indptr[:-1] + e for h, e in zip(hoods, e_off)]
                                    + [[e_off[-1]]]).astype(np.int64)
            src = np.concatenate([h.src + o for h, o in zip(hoods, n_off)])
            dst = np.concatenate([h.dst for h in hoods])
            is_self = np.concatenate([h.is_self for h in hoods])
            hit = self._joined[key] = ([h.dst for h in hoods], (indptr, src, dst, is_self), {})
        indptr, src, dst, is_self = hit[1]
        memo = hit[2]
        vec = _joined_column(memo, "vec", [h.vec for h in hoods])
        weight = _joined_column(memo, "weight", [h.weight for h in hoods])
        lag = np.concatenate([h.lag for h in hoods])
        h = KernelHood(n=int(indptr.shape[0] - 1), indptr=indptr, src=src, dst=dst, vec=vec,
                       lag=lag, weight=weight, is_self=is_self)
        h._memo = memo.setdefault("range", [None, None])
        return h

    def received(self):
        """``received(key)`` over the combined edges: each segment's as read."""
        segments = self.segments

        def received(key):
            got = [s.received(key) for s in segments]
            like = next((g for g in got if g is not None), None)
            if like is None:
                return None
            parts_v, parts_ok = [], []
            for g, s in zip(got, segments):
                if g is None:   # not on the board yet at that instant: nothing present
                    parts_v.append(_zeros_like(like[0], s.hood.n_edges))
                    parts_ok.append(np.zeros(s.hood.n_edges, dtype=bool))
                else:
                    parts_v.append(g[0])
                    parts_ok.append(g[1])
            return _concat(parts_v), np.concatenate(parts_ok)

        received.fresh = True
        return received

    def split(self, out) -> list:
        """The group's value and actuators as one ``RoundOutput`` per segment."""
        return [RoundOutput(value=_rows(out.value, a, b),
                            actuators={k: (_rows(v, a, b), _rows(m, a, b))
                                       for k, (v, m) in out.actuators.items()})
                for a, b in self.bounds()]


def _joined_column(memo: dict, name: str, parts: list):
    """The parts concatenated, kept while they are the same arrays."""
    hit = memo.get(name)
    if hit is not None and len(hit[0]) == len(parts) and all(a is b for a, b in zip(hit[0], parts)):
        return hit[1]
    value = np.concatenate(parts)
    memo[name] = (parts, value)
    return value


def _rows(v, a: int, b: int):
    """Rows [a, b) of a runtime value (arrays and tuples; other objects as they are)."""
    if isinstance(v, tuple):
        return tuple(_rows(x, a, b) for x in v)
    arr = np.asarray(v)
    if arr.ndim == 0:
        return v
    return arr[a:b]


def _concat(parts: list):
    if isinstance(parts[0], tuple):
        return tuple(_concat([p[i] for p in parts]) for i in range(len(parts[0])))
    return np.concatenate([np.asarray(p, dtype=float) for p in parts])


def _zeros_like(v, n: int):
    if isinstance(v, tuple):
        return tuple(_zeros_like(x, n) for x in v)
    return np.zeros(n)
