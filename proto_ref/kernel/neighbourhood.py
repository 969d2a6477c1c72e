"""The best-effort neighbour table and the space-time measurements.

Each device keeps a table of the neighbours it has heard (seed paper Sect.
3.3.1): per entry the neighbour's id, a timeout, its relative position
estimate, the timestamp of its data and the exported values. The table has
a fixed per-platform capacity: neighbours are admitted first come first
served and dropped when not heard within the timeout.

Vectorised: every device's table is a row of fixed slots of one set of
column arrays (``NeighbourTable``), its own entry and its neighbours' kept
in id order, so a device's entries are a contiguous run already in the
hood's order. Refreshing, admitting, expiring and reading are array
operations over the messages, changed rows or slots of an instant, never a
Python loop over devices.

Measurements follow the platform's localisation model: relative range and
bearing with errors (SwarmBots' infrared), global coordinates with GPS
error (Mica2), or connectivity only (Topobo: the range is an estimate, the
communication range, and the direction carries no information). The
device's own entry is exact: zero vector, zero lag.
"""

from __future__ import annotations

import math
import mmap

import numpy as np

from ..runtime import Neighbourhood
from . import compiled, compiled_expiry, compiled_insert   # (numba itself is imported only when a loop is first used)
from .store import flatten, same_bits, unflatten


# a search of fewer pairs x slots than this compares each pair with its whole row
ROW_SCAN = 1 << 16
# links whose geometry is computed at once (``Localiser._geometry_of``)
GEOMETRY_BLOCK = 1 << 16
# messages whose vectors are computed at once (``Localiser.vectors``)
VECTOR_BLOCK = 1 << 14
# arrays at least this large (a large swarm's records, its links' geometry)
# are put on huge pages where the system allows (``_huge_zeros``)
HUGE_BYTES = 1 << 22
# an id array at least this large is too (``_full_ids``): one a batch reads at
# random, where a 4 KiB page's translation misses as often as its line
HUGE_IDS = 1 << 20
# known neighbours' messages stored at once (``NeighbourTable._store_known``):
# a block's record rows (64 bytes each) stay in a core's cache from their
# take through their vectors to their scatter, and the next block reuses
# the memory (measured at 10^4 devices, instants alternated in one run:
# 2048 ~2 % under 4096, 4096 ~7 % under 16384, 1024 ~2 % over 2048)
STORE_BLOCK = 1 << 11
# the link cache the compiled merge is given when there is none (unread)
_NO_LINKS = np.full(1, -1, dtype=np.int64)
# an empty slot's timeout as the compiled loops write it (a record's bits)
_INF_BITS = int(np.array(np.inf).view(np.int64))


class NeighbourTable:
    """The neighbour tables of ``n`` device slots as fixed rows of slots.

    Row ``r`` (device ``r``'s table) is slots ``r * width`` to ``r * width
    + count[r]``: the device's own entry and its neighbours', sorted by
    sender id, then the free slots (sender -1, expiry +inf). So a refresh of
    a known neighbour is a write of its slot; an insertion or an expiry
    rewrites only the rows it changes; and a batch's neighbourhood is its
    rows' runs of slots, already in the hood's order (by id, the self edge
    in place). ``width`` grows (by half) when a row needs more slots, up to
    the capacity plus the own slot.

    A slot is ``sender[slot]`` and one row of ``record``: when the entry
    is dropped unless heard again ("expires", +inf on free and own slots),
    the sender's execution time of the data ("stamp"), its measure-weight
    estimate ("weight"), the vector measured at receipt ("vec"), the
    exports' columns and their validity as bits. One row per slot because
    a message writes all of them: one cache line (rows are aligned to
    them) instead of a dozen columns' lines (a large swarm's tables do not
    fit the caches, and messages land in random rows). The own slot's
    record is never read (the hood sets the self edge's values).
    """

    BITS = 52   # validity bits per record column (exact in a float64)

    def __init__(self, n: int, capacity: float, dim: int, width=None):
        self.n = n
        self.capacity = capacity
        self.dim = dim
        self.count = np.zeros(n, dtype=np.int64)       # neighbour entries (own not counted)
        self.self_pos = np.zeros(n, dtype=np.int64)    # the own entry's place in its row
        # when each row's membership last changed (``epoch`` ticks per change):
        # a kept topology of a batch is valid while none of its rows changed
        self.epoch = 0
        self.changed = np.zeros(n, dtype=np.int64)
        # no entry of row r expires before soonest[r] (a lower bound): an
        # expiry looks only at the rows that may have expired entries
        self.soonest = np.full(n, np.inf)
        # (rows start as wide as a bounded table's capacity within reason: a
        # widening moves every slot)
        # (``width`` 1: only the own slots, as a table never written needs)
        self.width = W = 1 + int(min(capacity, 32)) if width is None else int(width)
        self.shapes: dict = {}
        self.fields = {"expires": 0, "stamp": 1, "weight": 2, "vec": slice(3, 3 + dim)}
        self.keys: dict = {}       # export key -> (first column, width, bit column, bit)
        self._key_desc: dict = {}  # a tuple of keys -> their rows of ``keys`` (``sender_rows``)
        self._bit_cols: list = []
        # the link graph's links' slots (or -1) and each slot's link (or -1),
        # kept exact through every move, so a known neighbour is found by
        # one read
        self._links = None         # (graph token, slot of each of its links)
        self.slot_link = _full_ids(n * W)
        self.sender = _full_ids(n * W)
        self.sender[np.arange(n) * W] = np.arange(n)
        # columns in use; the rest of a 64-byte row waits for exports' columns
        self._used = 3 + dim
        self.record = _aligned((n * W, -(-self._used // 8) * 8))
        self.record[:, 0] = np.inf

    # ---- reading
    @property
    def size(self) -> int:
        """Neighbour entries in all tables (own entries not counted)."""
        return int(self.count.sum())

    def entries(self) -> np.ndarray:
        """Flat slots of every neighbour entry, by receiver then sender."""
        W = self.width
        slots = _runs(np.arange(self.n) * W, self.count + 1)
        return slots[self.sender[slots] != slots // W]

    @property
    def receiver(self) -> np.ndarray:
        """Receiver of each entry (``entries`` order)."""
        return self.entries() // self.width

    @property
    def senders(self) -> np.ndarray:
        """Sender of each entry (``entries`` order)."""
        return self.sender[self.entries()]

    def field(self, name: str, records=None) -> np.ndarray:
        """Column ``name`` ("stamp", "weight", "vec") of ``records`` (rows
        of ``record``; all slots by default), a new contiguous array."""
        rec = self.record if records is None else records
        f = self.fields[name]
        if (isinstance(f, slice) and rec.ndim == 2 and rec.dtype == np.float64
                and rec.flags.c_contiguous and rec.shape[0]):
            # adjacent columns as one item per row: one strided copy (numpy
            # copies an (n, 2) strided view a row of two at a time)
            w = f.stop - f.start
            item = void(8 * w)
            out = np.empty((rec.shape[0], w))
            np.copyto(out.view(item).reshape(rec.shape[0]),
                      np.ndarray((rec.shape[0],), dtype=item, buffer=rec, offset=8 * f.start,
                                 strides=(rec.strides[0],)))
            return out
        return np.ascontiguousarray(rec[:, f])

    def records_of(self, slots: np.ndarray, kept=None) -> np.ndarray:
        """The record rows of ``slots``: a new array, or (``kept`` a name) a
        kept work array's rows (``work``), valid until that name is asked
        for again."""
        if kept is None:
            return np.take(_rows(self.record), slots).view(np.float64).reshape(len(slots), -1)
        return _take_rows(self.record, slots, work(kept, len(slots), self.record.shape[1]))

    def export(self, key, records=None, decoded=None):
        """(columns, valid) of export ``key`` over ``records`` (rows of
        ``record``, all slots by default): new contiguous arrays; None if
        never heard. ``decoded``: a dict kept with ``records`` where their
        validity bits are kept once read."""
        if key not in self.keys:
            return None
        rec = self.record if records is None else records
        c, w, bc, bit = self.keys[key]
        bits = None if decoded is None else decoded.get(bc)
        if bits is None:
            bits = rec[:, bc].astype(np.int64)
            if decoded is not None:
                decoded[bc] = bits
        return [rec[:, c + i].copy() for i in range(w)], (bits & (1 << bit)) != 0

    def same(self, key, other, records=None) -> bool:
        """Whether exports ``key`` and ``other`` hold the same bits and the
        same validity in ``records`` (rows of ``record``; all by default)."""
        if key not in self.keys or other not in self.keys:
            return False
        rec = self.record if records is None else records
        ca, wa, ba, ia = self.keys[key]
        cb, wb, bb, ib = self.keys[other]
        if wa != wb or not same_bits(rec[:, ca:ca + wa], rec[:, cb:cb + wb]):
            return False
        bits_a, bits_b = rec[:, ba].astype(np.int64), rec[:, bb].astype(np.int64)
        return bool(np.array_equal((bits_a >> ia) & 1, (bits_b >> ib) & 1))

    def hood_of(self, rows: np.ndarray):
        """(indptr, slots, sender of each slot, self edge of each row) of the
        rows' tables: each row's run in id order, its own entry in place."""
        rows = np.asarray(rows, dtype=np.int64)
        lens = self.count[rows] + 1
        indptr = np.zeros(len(rows) + 1, dtype=np.int64)
        np.cumsum(lens, out=indptr[1:])
        slots = _runs(rows * self.width, lens, indptr)
        return indptr, slots, np.take(self.sender, slots), indptr[:-1] + self.self_pos[rows]

    # ---- lookup
    def lookup(self, receiver: np.ndarray, sender: np.ndarray, links=None) -> np.ndarray:
        """Flat slot of each (receiver, sender) pair, or -1 if absent.

        ``links = (token, ids, size)``: the pairs' link ids in a link graph
        (``token`` names it, it has ``size`` links). Each link's slot is kept,
        so a known neighbour costs one read instead of a search."""
        return self._lookup(receiver, sender, links)[0]

    def _lookup(self, receiver, sender, links):
        """(``lookup``'s slots, whether every pair was found)."""
        receiver = np.asarray(receiver, dtype=np.int64)
        sender = np.asarray(sender, dtype=np.int64)
        if links is None:
            slot = self._search(receiver, sender)
            return slot, bool(slot.min(initial=0) >= 0)
        cache = self._link_cache(links)
        ids = links[1]
        cand = np.take(cache, ids)
        if cand.min(initial=0) >= 0:   # every one known (the common case)
            return cand, True
        # new, or stored before this graph: searched, then kept
        miss = np.flatnonzero(cand < 0)
        found = self._search(receiver[miss], sender[miss])
        cand[miss] = found
        ok = found >= 0
        self._bind(found[ok], ids[miss][ok])
        return cand, bool(ok.all())

    def _link_cache(self, links) -> np.ndarray:
        token, _ids, size = links
        if self._links is None or self._links[0] is not token or len(self._links[1]) != size:
            self._links = (token, _full_ids(size))
            self.slot_link[:] = -1
        return self._links[1]

    def _bind(self, slots: np.ndarray, link_ids: np.ndarray) -> None:
        """Slots ``slots`` now hold links ``link_ids`` (-1: none)."""
        self.slot_link[slots] = link_ids
        if self._links is not None:
            has = link_ids >= 0
            self._links[1][link_ids[has]] = slots[has]

    def _unbind(self, slots: np.ndarray) -> None:
        if self._links is not None:
            lk = self.slot_link[slots]
            self._links[1][lk[lk >= 0]] = -1
        self.slot_link[slots] = -1

    def _search(self, receiver, sender) -> np.ndarray:
        """Slots found by comparing each pair's sender with its receiver's row."""
        W = self.width
        m = len(receiver)
        if self.compiled and _within(receiver, self.n):   # (one loop of binary searches:
            out = np.empty(m, dtype=np.int64)               # the same slots)
            compiled_insert.search_rows(np.ascontiguousarray(receiver, dtype=np.int64),
                                        np.ascontiguousarray(sender, dtype=np.int64),
                                        self.count, self.sender, W, out)
            return out
        if m * W <= ROW_SCAN:   # a few: each against its whole row
            eq = self.sender.reshape(self.n, W)[receiver] == sender[:, None]
            k = eq.argmax(axis=1)
            return np.where(eq[np.arange(m), k], receiver * W + k, -1)
        # many (a table filling up): a binary search of each row's sorted run
        base = receiver * W
        lo = np.zeros(m, dtype=np.int64)
        hi = self.count[receiver] + 1
        while True:
            open_ = lo < hi
            if not open_.any():
                break
            mid = (lo + hi) >> 1
            below = np.take(self.sender, base + np.minimum(mid, W - 1)) < sender
            lo = np.where(open_ & below, mid + 1, lo)
            hi = np.where(open_ & ~below, mid, hi)
        at = base + np.minimum(lo, W - 1)
        found = (lo <= self.count[receiver]) & (np.take(self.sender, at) == sender)
        return np.where(found, at, -1)

    # ---- updates
    def receive(self, receiver, sender, t, stamp, expires, vec, weight, payload: dict,
                links=None, via=None, compiled: bool = False) -> np.ndarray:
        """Store the messages heard at ``t`` (arrays over messages, arrival order).

        Known neighbours are refreshed; new ones are admitted in arrival order
        while their receiver has free slots. ``payload[key] = (block, valid)``.
        ``via``: ``stamp``, ``expires``, ``weight`` and the payload are over
        the senders' rows instead, message ``i`` carrying row ``via[i]`` (what
        a broadcast sends is the sender's, whoever hears it); ``vec`` is over
        messages, or a function writing them into the (m, dim) array it is
        given. ``links`` as for ``lookup``. Messages over senders' rows
        measured by a ``LinkMeasures`` on a 2-D static graph have their
        records made only for those stored; ``compiled``: the known
        neighbours' by one compiled loop (``compiled.store_measured``: the
        same bits). Returns the mask of messages stored.
        """
        receiver = np.asarray(receiver, dtype=np.int64)
        sender = np.asarray(sender, dtype=np.int64)
        m = len(receiver)
        if m == 0:
            return np.zeros(0, dtype=bool)
        slot, every = self._lookup(receiver, sender, links)
        if every:   # (the common case: no masks computed)
            known, admit = np.ones(m, dtype=bool), None
        else:
            known = slot >= 0
            admit = ~known
        if not every and not math.isinf(self.capacity):
            new = np.flatnonzero(admit)
            r = receiver[new]
            order = stable_order(r, self.n)             # stable: arrival order kept
            rs = r[order]
            first = np.searchsorted(rs, rs)            # start of each receiver's run
            rank = np.empty(len(new), dtype=np.int64)
            rank[order] = np.arange(len(new)) - first
            admit[new] = rank < self.capacity - self.count[r]
        rows = None
        if via is not None and isinstance(vec, LinkMeasures):
            rows = self._records(expires, stamp, weight, payload, None)
            plan = vec.draws()
            if plan is not None:
                # the known ones (and every message's bound) by the loop or by
                # numpy, then the admitted new ones, their vectors from the
                # same draws: no records made for messages not stored
                if compiled:
                    self._store_measured(slot, via, rows, receiver, plan)
                else:
                    self._store_known(slot, via, rows, receiver, plan, vec.localiser,
                                      None if every else np.flatnonzero(known))
                if every or not admit.any():
                    return known if every else known | admit   # (known, all admitted)
                new = np.flatnonzero(admit)
                rec = _take_rows(rows, via[new])
                vec.localiser.vectors(plan, rec[:, self.fields["vec"]], new)
                self._insert(receiver[new], sender[new], rec,
                             links[1][new] if links is not None
                             else np.full(len(new), -1, dtype=np.int64))
                return known | admit
        rec = (self._records(expires, stamp, weight, payload, via) if rows is None
               else _take_rows(rows, via))
        if callable(vec):   # measured straight into the records
            vec(rec[:, self.fields["vec"]])
        else:
            rec[:, self.fields["vec"]] = vec
        # (a refresh may shorten a timeout: the bounds follow every message)
        exp = rec[:, 0]
        early = np.take(self.soonest, receiver) > exp
        if early.any():
            np.minimum.at(self.soonest, receiver[early], exp[early])
        if every:
            _rows(self.record)[slot] = _rows(rec)
            return known
        _rows(self.record)[slot[known]] = _rows(np.ascontiguousarray(rec[known]))
        if admit.any():
            new_links = (links[1][admit] if links is not None
                         else np.full(int(admit.sum()), -1, dtype=np.int64))
            self._insert(receiver[admit], sender[admit], rec[admit], new_links)
        return known | admit

    def _records(self, expires, stamp, weight, payload: dict, via) -> np.ndarray:
        """The record rows of the messages (over ``via``'s rows, then taken)."""
        new = [(key, block.shape[1]) for key, (block, _v) in payload.items()
               if key not in self.keys]
        if new:
            self._add_keys(new)
        rows = len(stamp)
        out = np.zeros((rows, self.record.shape[1]))   # (spare columns: zero)
        out[:, 0] = expires
        out[:, 1] = stamp
        out[:, 2] = weight
        bits = {}
        for key, (block, valid) in payload.items():
            c, w, bc, bit = self.keys[key]
            if w:
                out[:, c:c + w] = block
            v = np.asarray(valid, dtype=bool)
            if bc in bits:
                bits[bc] += v * float(1 << bit)
            else:
                bits[bc] = v * float(1 << bit)
        for bc, b in bits.items():
            out[:, bc] = b
        if via is None:
            return out
        return _take_rows(out, via)

    def sender_rows(self, tx, expires, stamp, weight, blocks: dict, valid: dict):
        """``_records`` of senders ``tx`` (their ``expires``; ``stamp``,
        ``weight`` over the swarm) with the export keys' values and
        validity read straight from the swarm-wide ``blocks`` and
        ``valid`` (the outbox's), by one compiled loop
        (``compiled.sender_rows``: the same bits) into a kept work array
        (valid until the next call); None, nothing done, where that does
        not apply (an export key the table has no columns for yet, a block
        not C-contiguous, no keys)."""
        keys = tuple(blocks)
        desc = self._key_desc.get(keys)
        if desc is None:
            if not keys or any(k not in self.keys for k in keys):
                return None
            desc = self._key_desc[keys] = np.array([self.keys[k] for k in keys], dtype=np.int64)
        bs = tuple(blocks[k] for k in keys)
        vs = tuple(valid[k] for k in keys)
        for b, v in zip(bs, vs):   # (one array type each: the loop indexes them by key)
            if not (b.flags.c_contiguous and v.flags.c_contiguous and v.dtype == np.bool_):
                return None
        out = work("sender_rows", len(tx), self.record.shape[1])
        compiled.sender_rows(tx, expires, stamp, weight, bs, vs, desc, out)
        return out

    def _store_known(self, slot, via, rows, receiver, plan, localiser, known) -> None:
        """Messages ``known`` (all if None; the others' slots are -1) stored
        at their slots: sender rows ``rows`` taken by ``via``, the vectors
        of ``plan`` (its draws used up only when all are stored); and every
        message's expiry bound. ``receiver``: the messages' receivers, or
        None (then their slots' rows, found only if needed)."""
        self._follow_bounds(slot, via, rows[:, 0], receiver)
        if known is not None:
            via, slot, plan = np.take(via, known), np.take(slot, known), localiser.select(plan, known)
        dest = _rows(self.record)
        vec = self.fields["vec"]
        m = len(via)
        for lo in range(0, m, STORE_BLOCK):
            hi = min(m, lo + STORE_BLOCK)
            # (into a kept array: its lines are in the caches from the last
            # block's, not fresh memory per block)
            at = slot[lo:hi]
            _prefetch(self.record, at)
            rec = _take_rows(rows, via[lo:hi], work("store", hi - lo, rows.shape[1]))
            localiser.vectors_of(plan, lo, hi, rec[:, vec])
            dest[at] = _rows(rec)

    def _follow_bounds(self, slot, via, expires, receiver) -> None:
        """The expiry bounds after messages ``via`` (timeouts ``expires``
        over the senders' rows) at slots ``slot`` (receivers ``receiver``,
        or None: their slots' rows): a refresh may shorten a timeout.
        Where the messages are many, one pass over the bounds first: when
        none is above the least timeout sent (the common case: a bound is a
        row's earliest timeout, older than any sent now), no message's is,
        and no receiver is looked at."""
        lowest = expires.min(initial=np.inf)
        if len(via) * 4 >= self.n and self.soonest.max(initial=-np.inf) <= lowest:
            return
        if receiver is None:
            receiver = slot // self.width
        exp = np.take(expires, via)
        early = np.take(self.soonest, receiver) > exp
        if early.any():
            np.minimum.at(self.soonest, receiver[early], exp[early])

    def _store_measured(self, slot, via, rows, receiver, plan) -> None:
        """Known neighbours' messages (slots ``slot``, sender rows ``rows``
        taken by ``via``) stored with the vectors of ``plan`` (a
        ``Localiser.link_draws``), by the compiled loop."""
        from .compiled import store_measured

        geometry, ids, z, c, s, floor = plan
        rotate = c is not None
        if not rotate:   # (unread: one compiled signature either way)
            c = s = z
        store_measured(self.record, slot, via, rows, receiver, self.soonest, ids, geometry,
                       z, c, s, floor, rotate, self.fields["vec"].start)

    def _add_keys(self, new: list) -> None:
        """Columns for new exports ``(key, width)`` (zero and invalid in every
        slot so far): the record widened once for all of them."""
        c0 = self.record.shape[1]
        c = self._used
        for key, w in new:
            i = len(self.keys)
            if i % self.BITS == 0:     # a fresh validity column
                self._bit_cols.append(c)
                c += 1
            self.keys[key] = (c, w, self._bit_cols[i // self.BITS], i % self.BITS)
            c += w
        self._used = c
        if c > c0:   # (whole cache lines: rows of a multiple of 8 numbers)
            wider = _aligned((self.record.shape[0], -(-c // 8) * 8))
            wider[:, :c0] = self.record
            self.record = wider

    def _touch(self, rows: np.ndarray) -> None:
        self.epoch += 1
        self.changed[rows] = self.epoch

    def _insert(self, receiver, sender, rec, link_ids) -> None:
        """Merge new entries (their records and links) into their rows,
        keeping each row sorted by sender."""
        if self.compiled and self._insert_compiled(receiver, sender, rec, link_ids):
            return
        rows, added, at_new = _group(receiver, self.n)
        old_len = self.count[rows] + 1
        need = int((old_len + added).max())
        if need > self.width:
            self._grow(need)
        W = self.width
        n = self.n
        old = _runs(rows * W, old_len)
        old_sender = self.sender[old]
        old_links = self.slot_link[old]
        # (row, sender) keys, unique (the own entry's sender is its row); the
        # old entries are in key order already: the new ones are sorted and
        # merged in, not the whole rows sorted again
        row_of_old = np.repeat(np.arange(len(rows)), old_len)
        ko = row_of_old * (n + 1) + old_sender
        kn = at_new * (n + 1) + sender
        on = np.argsort(kn)
        new_len = old_len + added
        dest = _runs(rows * W, new_len)
        at = np.searchsorted(ko, kn[on])
        at += np.arange(len(on))
        is_new = np.zeros(len(dest), dtype=bool)
        is_new[at] = True
        d_new, d_old = dest[at], dest[~is_new]
        # only the old entries behind an insertion move (those ahead of a
        # row's first new one stay, records, sender and link as they are)
        moved = np.flatnonzero(d_old != old)
        rec_rows = _rows(self.record)
        src, dst = np.take(old, moved), np.take(d_old, moved)
        rec_rows[dst] = np.take(rec_rows, src)   # (read before written: rows shift right)
        rec_rows[d_new] = np.take(_rows(rec), on)
        self.sender[dst] = np.take(old_sender, moved)
        self.sender[d_new] = sender[on]
        self._bind(dst, np.take(old_links, moved))
        self._bind(d_new, link_ids[on])
        own = old_sender == rows[row_of_old]
        self.self_pos[rows] = d_old[own] - rows * W
        self.count[rows] += added
        self._touch(rows)

    def _insert_compiled(self, receiver, sender, rec, link_ids) -> bool:
        """``_insert`` by the compiled merge (``compiled_insert.insert_rows``:
        the same bits); False, and nothing changed, where it leaves the
        batch to numpy (a receiver hearing one sender twice, or an index
        numpy would refuse)."""
        m = len(receiver)
        receiver = np.ascontiguousarray(receiver, dtype=np.int64)
        sender = np.ascontiguousarray(sender, dtype=np.int64)
        link_ids = np.ascontiguousarray(link_ids, dtype=np.int64)
        words = np.ascontiguousarray(rec).view(np.int64)   # (records moved as their bits)
        cache = self._links[1] if self._links is not None else _NO_LINKS
        # (the loop checks no index: what numpy would refuse is left to it)
        if (words.shape[1] != self.record.shape[1] or not _within(receiver, self.n)
                or (self._links is not None and not _within(link_ids, len(cache), -1))):
            return False
        order = np.empty(m, dtype=np.int64)
        placed = np.empty(m, dtype=np.int64)
        start = np.empty(self.n + 1 if m * 8 > self.n else 1, dtype=np.int64)
        rs, ss = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
        for _ in range(2):   # (a second time after the rows widen)
            got = compiled_insert.insert_rows(
                receiver, sender, words, link_ids, self.n, self.width, self.count,
                self.self_pos, self.sender, self.slot_link, self.record.view(np.int64), cache,
                self._links is not None, self.changed, self.epoch + 1, order, placed, start,
                rs, ss)
            if got <= 0:
                break
            self._grow(got)
        if got != 0:
            return False
        self.epoch += 1
        return True

    def _grow(self, need: int) -> None:
        """Widen every row to at least ``need`` slots (by half, within the capacity)."""
        k = self.width - 1
        k = max(need - 1, k + (k + 1) // 2)
        if not math.isinf(self.capacity):
            k = min(k, int(self.capacity))
        W0, W = self.width, k + 1
        n = self.n

        def wider(a, fill):
            out = np.full((n, W) + a.shape[1:], fill, dtype=a.dtype)
            out[:, :W0] = a.reshape((n, W0) + a.shape[1:])
            return out.reshape((n * W,) + a.shape[1:])

        self.sender = wider(self.sender, -1)
        self.slot_link = wider(self.slot_link, -1)
        record = _aligned((n * W, self.record.shape[1]))
        rows = record.reshape(n, W, -1)
        rows[:, :W0] = self.record.reshape(n, W0, -1)
        rows[:, W0:] = 0.0
        rows[:, W0:, 0] = np.inf
        self.record = record
        self.width = W
        if self._links is not None:         # every slot moved
            self._links[1][:] = -1
            self._bind(np.flatnonzero(self.slot_link >= 0),
                       self.slot_link[self.slot_link >= 0])
        self._touch(np.arange(n))

    def remove(self, slots: np.ndarray) -> None:
        """Drop the entries at flat ``slots`` (neighbour entries, not own ones)."""
        if self.compiled and self._remove_compiled(slots):
            return
        slots = np.unique(np.asarray(slots, dtype=np.int64))
        if not len(slots):
            return
        W = self.width
        rows, removed = np.unique(slots // W, return_counts=True)
        old_len = self.count[rows] + 1
        old = _runs(rows * W, old_len)
        keep = np.ones(len(old), dtype=bool)
        keep[np.searchsorted(old, slots)] = False
        kept = old[keep]
        new_len = old_len - removed
        dest = _runs(rows * W, new_len)
        self._unbind(slots)
        self.record[dest] = self.record[kept]
        self.sender[dest] = self.sender[kept]
        self._bind(dest, self.slot_link[kept])
        tail = _runs(rows * W + new_len, removed)
        self.sender[tail] = -1
        self.slot_link[tail] = -1
        self.record[tail] = 0.0
        self.record[tail, 0] = np.inf
        own = self.sender[dest] == np.repeat(rows, new_len)
        self.self_pos[rows] = dest[own] - rows * W
        self.count[rows] -= removed
        self._touch(rows)

    def _remove_compiled(self, slots) -> bool:
        """``remove`` by the compiled loop (``compiled_insert.remove_rows``:
        the same bits); False, nothing changed, where it leaves the slots
        to numpy (one not a neighbour entry, or not a slot)."""
        slots = np.ascontiguousarray(slots, dtype=np.int64)
        if not len(slots):
            return True
        if not _within(slots, len(self.sender)):   # (the loop checks no index)
            return False
        cache = self._links[1] if self._links is not None else _NO_LINKS
        for _ in range(2):   # (a second time sorted, if they were not)
            got = compiled_insert.remove_rows(slots, self.width, self.count, self.self_pos,
                                              self.sender, self.slot_link,
                                              self.record.view(np.int64), cache,
                                              self._links is not None, self.changed,
                                              self.epoch + 1, _INF_BITS)
            if got != -2:
                break
            slots = np.unique(slots)
        if got != 0:
            return False
        self.epoch += 1
        return True

    # whether ``expire`` may use the compiled loops (the kernel sets it:
    # under numba's backend, ``compiled.use_compiled``)
    compiled = False

    def expire(self, t: float, rows=None) -> int:
        """Drop entries not heard within their timeout (of ``rows``' tables, or
        all): only the rows whose bound says they may have some are read."""
        if self.compiled and rows is None:
            return self._expire_compiled(float(t))
        due = np.flatnonzero(self.soonest < t)
        if rows is not None:
            mine = np.zeros(self.n, dtype=bool)
            mine[rows] = True
            due = due[mine[due]]
        if not len(due):
            return 0
        # the due rows' timeouts, one column (the own slot holds +inf, so
        # never expires): not the rows' whole records, and only each row's
        # used slots (a slot is a record line: a row's free tail is not read)
        lens = self.count[due] + 1
        indptr = np.zeros(len(due) + 1, dtype=np.int64)
        np.cumsum(lens, out=indptr[1:])
        slots = _runs(due * self.width, lens, indptr)
        exp = self.record[slots, 0]   # (a gather: np.take would copy the strided column)
        late = np.flatnonzero(exp < t)
        if len(late):
            self.remove(np.take(slots, late))
            # the exact bounds after the removal: the rows' remaining timeouts
            exp[late] = np.inf
        self.soonest[due] = np.minimum.reduceat(exp, indptr[:-1])
        return len(late)

    def _expire_compiled(self, t: float) -> int:
        """``expire`` of every table by the compiled loops (``expiry_due``,
        ``expiry_read``): the due rows found and their slots read in two
        calls instead of a dozen numpy passes; the same entries dropped and
        the same bounds (the removal itself by ``remove``)."""
        due = np.empty(self.n, dtype=np.int64)
        k, total = compiled_expiry.expiry_due(self.soonest, self.count, t, due)
        if not k:
            return 0
        late = np.empty(total, dtype=np.int64)
        n_late = compiled_expiry.expiry_read(due[:k], self.count, self.record, self.width, t,
                                             self.soonest, late)
        if n_late:
            self.remove(late[:n_late])
        return int(n_late)

    def bound(self, rows: np.ndarray, indptr: np.ndarray, expires: np.ndarray) -> None:
        """Rows ``rows``' expiry bounds made exact: ``expires`` holds the bits
        (int64) of the timeouts of their whole runs of slots as they are now
        (runs ``indptr``, own slot included), read for a batch anyway. A
        refresh lengthens a timeout but leaves the bound where it was, so
        without this a row is read by ``expire`` again soon after its
        soonest entry was heard again (a third of the rows every round at
        a 3-period timeout); with it, only rows that missed messages are.

        (The bits of non-negative floats, +inf included, order as the
        floats do, and an integer minimum is twice the speed of a float
        one; a negative timeout, whose bits do not, is taken as floats.)"""
        if not len(rows):
            return
        least = np.minimum.reduceat(expires, indptr[:-1])
        if least.min() < 0:   # (a sign bit: some timeout negative, or -0)
            self.soonest[rows] = np.minimum.reduceat(expires.view(np.float64), indptr[:-1])
        else:
            self.soonest[rows] = least.view(np.float64)

    def forget_device(self, dev: np.ndarray) -> None:
        """A device leaves: its table and every entry about it go."""
        gone = np.zeros(self.n, dtype=bool)
        gone[dev] = True
        e = self.entries()
        self.remove(e[gone[e // self.width] | gone[self.sender[e]]])


def _within(ids: np.ndarray, n: int, least: int = 0) -> bool:
    """Whether every one of ``ids`` is in ``least`` .. ``n - 1`` (what a
    compiled loop, which checks no index, may be given)."""
    return not len(ids) or (int(ids.min()) >= least and int(ids.max()) < n)


def _group(ids: np.ndarray, n: int):
    """(distinct ids ascending, how many times each, index of each id's
    group) of ids below ``n``: by counting when they are many, by sorting
    when they are few."""
    if len(ids) * 8 > n:
        counts = np.bincount(ids, minlength=n)
        rows = np.flatnonzero(counts)
        place = np.cumsum(counts > 0) - 1
        return rows, counts[rows], place[ids]
    rows, inverse, counts = np.unique(ids, return_inverse=True, return_counts=True)
    return rows, counts, inverse.reshape(-1)


def _into(out, values: np.ndarray) -> np.ndarray:
    if out is None:
        return values
    out[...] = values
    return out


def _take_rows(a: np.ndarray, at: np.ndarray, out=None) -> np.ndarray:
    """Rows ``at`` of a contiguous 2-D float array, by one take of whole rows;
    into ``out`` (a C-contiguous (len(at), w) float array, returned) if given
    (``at`` within range: taken as it is, no bounds kept aside)."""
    if out is None:
        return np.take(_rows(a), at).view(np.float64).reshape(len(at), a.shape[1])
    np.take(_rows(a), at, out=_rows(out), mode="clip")
    return out


def _prefetch(a: np.ndarray, at: np.ndarray) -> None:
    """Bring rows ``at`` of a C-contiguous 2-D float array into the caches:
    one number of each row read by numpy's tight take loop, whose loads
    overlap, before a scatter of whole rows into them (a copy call per row,
    each waiting for its line). At 10^4 devices the store's scatter of a
    block of messages into the tables, so read first, makes an instant ~4 %
    faster overall (alternated instants of one run); a gather of whole rows
    gains nothing by it (a batch's runs of slots, its links' geometry)."""
    np.take(a.reshape(-1), at * a.shape[1], mode="clip")


# kept work arrays by name (``work``)
_WORK: dict = {}


def work(name: str, rows: int, cols: int) -> np.ndarray:
    """A (rows, cols) C-contiguous float array, rows on 64-byte boundaries,
    of a work array kept under ``name`` (grown by half when too small): an
    instant's temporaries of a fixed size land in memory the caches hold
    from the last instant's, not in fresh memory. Its contents are
    undefined; it is valid until ``name`` is asked for again."""
    need = rows * cols
    buf = _WORK.get(name)
    if buf is None or buf.shape[0] < need:
        buf = _WORK[name] = _aligned((max(need, 0 if buf is None else buf.shape[0] * 3 // 2),))
    return buf[:need].reshape(rows, cols)


def _rows(a: np.ndarray) -> np.ndarray:
    """A contiguous 2-D array as a 1-D array of its rows (one item a row):
    numpy moves whole items by index faster than rows of a 2-D index."""
    return a.view(void(a.shape[1] * a.itemsize)).reshape(-1)


_VOID: dict = {}


def void(nbytes: int) -> np.dtype:
    """The dtype of an ``nbytes``-byte item, made once per size (making one
    calls back into Python: a few microseconds, paid a dozen times an
    instant otherwise)."""
    d = _VOID.get(nbytes)
    if d is None:
        d = _VOID[nbytes] = np.dtype((np.void, nbytes))
    return d


def _aligned(shape) -> np.ndarray:
    """A zeroed float64 array whose rows start on 64-byte boundaries (when a
    row is 64 bytes, one message's write is one cache line); a large one on
    huge pages (``_huge_zeros``)."""
    size = int(np.prod(shape))
    if size * 8 >= HUGE_BYTES:
        huge = _huge_zeros(size * 8)
        if huge is not None:
            return huge.view(np.float64).reshape(shape)
    buf = np.zeros(size + 8)
    skip = (-buf.ctypes.data % 64) // 8
    return buf[skip:skip + size].reshape(shape)


def _full_ids(size: int) -> np.ndarray:
    """``np.full(size, -1, dtype=np.int64)``, on huge pages (``_huge_zeros``)
    from a megabyte on: the slot and link arrays a large swarm reads at
    random every instant (a batch's senders, its messages' slots)."""
    if size * 8 >= HUGE_IDS:
        huge = _huge_zeros(size * 8)
        if huge is not None:
            out = huge.view(np.int64)
            out.fill(-1)
            return out
    return np.full(size, -1, dtype=np.int64)


def _huge_zeros(nbytes: int):
    """``nbytes`` zero bytes starting on a 2 MiB boundary, in memory advised
    onto transparent huge pages (Linux), or None where there is no such
    advice. A message's record line lands anywhere in a large swarm's
    tables: on 4 KiB pages nearly every one also misses the TLB (measured
    on a 21 MB table, scattered 64-byte writes with the caches cold: about
    twice as fast on huge pages). The memory is the array's own (freed
    with it); the advice only changes where it sits."""
    advice = getattr(mmap, "MADV_HUGEPAGE", None)
    if advice is None:
        return None
    page = 1 << 21
    size = -(-nbytes // page) * page + page
    try:
        m = mmap.mmap(-1, size, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    except (OSError, ValueError, AttributeError):
        return None
    buf = np.frombuffer(m, dtype=np.uint8)
    skip = -buf.ctypes.data % page
    try:
        m.madvise(advice, skip, size - skip)
    except OSError:   # (a hint the system declines: ordinary pages)
        pass
    return buf[skip:skip + nbytes]


def _runs(starts: np.ndarray, lens: np.ndarray, indptr=None) -> np.ndarray:
    """The concatenated ranges ``starts[i] .. starts[i] + lens[i]``."""
    if indptr is None:
        indptr = np.zeros(len(lens) + 1, dtype=np.int64)
        np.cumsum(lens, out=indptr[1:])
    total = int(indptr[-1])
    out = np.repeat((starts - indptr[:-1]).astype(np.int64, copy=False), lens)
    out += _counting(total)
    return out


_COUNT = [np.arange(0, dtype=np.int64)]


def _counting(m: int) -> np.ndarray:
    """``np.arange(m)`` as a read-only view of one kept array (grown by half)."""
    a = _COUNT[0]
    if a.shape[0] < m:
        a = np.arange(max(m, a.shape[0] + a.shape[0] // 2), dtype=np.int64)
        a.flags.writeable = False
        _COUNT[0] = a
    return a[:m]


def stable_order(ids: np.ndarray, n: int) -> np.ndarray:
    """``np.argsort(ids, kind="stable")`` for device ids below ``n``: the same
    permutation (a stable sort has one answer), by numpy's radix sort when the
    ids fit 16 bits (it radix-sorts only types that small)."""
    if n <= 1 << 16:
        return np.argsort(ids.astype(np.uint16), kind="stable")
    if n <= 1 << 32:   # two 16-bit passes, low digit first (an LSD radix sort)
        low = np.argsort((ids & 0xFFFF).astype(np.uint16), kind="stable")
        high = np.argsort((ids[low] >> 16).astype(np.uint16), kind="stable")
        return low[high]
    return np.argsort(ids, kind="stable")


# ------------------------------------------------------------ measurement

class Localiser:
    """A platform's localisation model: what ``nbr-vec`` a device measures."""

    def __init__(self, loc, comm_range: float, rng: np.random.Generator):
        self.loc = loc
        self.comm_range = float(comm_range)
        self.rng = rng

    @property
    def noisy(self) -> bool:
        l = self.loc
        return (l.coordinates != "relative" or l.range_error > 0 or l.bearing_error_deg > 0)

    def by_geometry(self, dim: int) -> bool:
        """Whether ``link_draws`` measures a static graph's links of
        dimension ``dim`` (relative ranging with some error, in 2-D) —
        known before anything is drawn."""
        l = self.loc
        return (dim == 2 and l.coordinates == "relative"
                and (l.range_error > 0 or l.bearing_error_deg > 0))

    def gps(self, positions: np.ndarray) -> np.ndarray:
        """Global coordinates as a GPS reports them (fresh error per fix)."""
        if self.loc.gps_error <= 0:
            return positions.copy()
        return positions + self.rng.normal(0.0, self.loc.gps_error, positions.shape)

    def measure(self, true_vec: np.ndarray, sender_fix=None, receiver_fix=None) -> np.ndarray:
        """Measured observer → neighbour vectors for the true vectors (E, d)."""
        l = self.loc
        if len(true_vec) == 0:
            return true_vec.copy()
        if l.coordinates == "global":
            return sender_fix - receiver_fix
        if l.coordinates == "connectivity":
            return self.comm_range * self._random_directions(true_vec.shape)
        if l.range_error <= 0 and l.bearing_error_deg <= 0:
            return true_vec.copy()
        return self._range_bearing(true_vec)

    def measure_links(self, true_of, m: int, links=None, out=None) -> np.ndarray:
        """``measure(true_of())`` for ``m`` links (the same draws, the same
        values). ``links = (token, ids, all_true)``: the links' ids in a
        link graph named by ``token`` and ``all_true()`` the true vectors of
        all its links; a static graph's ranges and directions are then
        computed once, and each message costs only its noise. ``out``: an
        (m, dim) array to write them in (returned)."""
        plan = self.link_draws(m, links)
        if plan is None:
            return _into(out, self.measure(true_of()))
        return self.vectors(plan, out)

    def vectors(self, plan, out=None, sub=None) -> np.ndarray:
        """The messages' vectors from ``plan`` (a ``link_draws``; its draws
        are used up), or those of messages ``sub`` only: written in ``out``
        (an (m, 2) array, or new) and returned. A block of messages at a
        time (products and sums round the same whatever the block), so a
        large instant's temporaries stay in a core's cache."""
        if sub is not None:
            plan = self.select(plan, sub)
        m = len(plan[1])
        if out is None:
            out = np.empty((m, 2))
        for lo in range(0, m, VECTOR_BLOCK):
            hi = min(m, lo + VECTOR_BLOCK)
            self.vectors_of(plan, lo, hi, out[lo:hi])
        return out

    @staticmethod
    def select(plan, sub):
        """The ``link_draws`` of messages ``sub`` only (new arrays: the
        plan's own draws are left as they are)."""
        geometry, ids, z, c, s, floor = plan
        return (geometry, ids[sub], z[sub], None if c is None else c[sub],
                None if s is None else s[sub], floor)

    def vectors_of(self, plan, lo: int, hi: int, out) -> None:
        """The vectors of messages ``lo`` to ``hi`` of ``plan`` (their draws
        used up), written in ``out`` (a (hi - lo, 2) array)."""
        geometry, ids, z, c, s, floor = plan
        self._vectors_block(geometry, ids[lo:hi], z[lo:hi], None if c is None else c[lo:hi],
                            None if s is None else s[lo:hi], floor, out)

    @staticmethod
    def _vectors_block(geometry, ids, z, c, s, floor, out) -> None:
        g = _take_rows(geometry, ids, work("geometry", len(ids), 4))   # a message's link: one row
        # the expressions of ``_range_bearing``, term for term, in place
        z *= g[:, 1]
        z += g[:, 0]          # r + z * sd (a sum is the same either way round)
        r2 = np.maximum(np.abs(z, out=z), floor, out=z)
        ux, uy = g[:, 2], g[:, 3]
        if c is not None:
            # (each product and sum as numpy rounds them there; the x and y
            # made in contiguous temporaries, each scaled once into ``out``)
            x = np.multiply(c, ux)
            y = np.multiply(s, ux)
            np.subtract(x, np.multiply(s, uy, out=s), out=x)     # c ux - s uy
            np.add(y, np.multiply(c, uy, out=c), out=y)          # s ux + c uy
        else:
            x, y = ux, uy
        np.multiply(x, r2, out=out[:, 0])
        np.multiply(y, r2, out=out[:, 1])

    def link_draws(self, m: int, links):
        """The noise of ``m`` messages on a static 2-D link graph, drawn
        (``measure_links``' draws, in its order), with what turns it into
        their vectors: the (links, 4) geometry of every link (range, ranging
        s.d., unit vector's x, y: one row, so a message reads one place),
        the messages' link ids, their standard normal range draws, the
        cosines and sines of their bearing errors (None without one), the
        range floor). None, and nothing drawn, where ``measure_links``
        measures otherwise."""
        l = self.loc
        plain = (links is None or m == 0 or l.coordinates != "relative"
                 or (l.range_error <= 0 and l.bearing_error_deg <= 0))
        if plain:
            return None
        token, ids, all_true = links
        geometry = self.geometry(token, all_true)
        if geometry is None:
            return None
        # (``standard_normal`` draws what ``normal(0, scale)`` does, as
        # ``0 + scale * g``, faster: 1.0 * g is g, and the 0 + turns a -0 to 0)
        z = self.rng.standard_normal(m)
        c = s = None
        theta = math.radians(l.bearing_error_deg)
        if theta > 0:
            a = self.rng.standard_normal(m)
            a *= theta
            a += 0.0
            c = np.cos(a)
            s = np.sin(a, out=a)   # (the angles are not needed after: one array fewer)
        return geometry, ids, z, c, s, self.floor

    @property
    def floor(self) -> float:
        """The least range a ranging device reports (``_range_bearing``)."""
        return 1e-3 * self.comm_range

    def geometry(self, token, all_true):
        """The (links, 4) geometry ``link_draws`` measures the links of the
        graph ``token`` by (``all_true()``: the true vectors of all its
        links), computed once per graph; None unless 2-D. Nothing drawn."""
        memo = getattr(self, "_geometry", None)
        if memo is None or memo[0] is not token:
            memo = self._geometry = (token, self._geometry_of(all_true()))
        return memo[1]

    def _geometry_of(self, v: np.ndarray, block: int = GEOMETRY_BLOCK):
        """(range, ranging s.d., unit vector's x, y) of 2-D true vectors as
        ``_range_bearing`` computes them, one row each; None unless 2-D.
        (A block of links at a time: a large swarm's graph needs no
        graph-sized temporaries, each a fresh allocation the system zeroes.)"""
        if v.shape[1] != 2:
            return None
        l = self.loc
        g = _huge_zeros(len(v) * 32) if len(v) * 32 >= HUGE_BYTES else None
        g = np.empty((len(v), 4)) if g is None else g.view(np.float64).reshape(len(v), 4)
        for lo in range(0, len(v), block):
            vb, gb = v[lo:lo + block], g[lo:lo + block]
            r = np.sqrt(np.einsum("ij,ij->i", vb, vb))
            gb[:, 0] = r
            gb[:, 1] = l.range_error * r / l.error_at_range
            # every link divided (a masked divide into strided columns is
            # numpy's slow path, several times this one), then the few of
            # no length (or NaN) given the zero vector, as the mask gave
            with np.errstate(divide="ignore", invalid="ignore"):
                np.divide(vb, r[:, None], out=gb[:, 2:])
            flat = ~(r > 0)
            if flat.any():
                gb[:, 2:][flat] = 0.0
        return g

    def _range_bearing(self, v: np.ndarray) -> np.ndarray:
        l = self.loc
        r = np.sqrt(np.einsum("ij,ij->i", v, v))
        # ranging error grows in proportion to distance (IR: s.d. given at a range)
        sd = l.range_error * r / l.error_at_range
        # a ranging device never reports a distinct neighbour at distance 0:
        # the error model is truncated at a thousandth of the range
        floor = 1e-3 * self.comm_range
        r2 = np.maximum(np.abs(r + self.rng.normal(0.0, 1.0, len(r)) * sd), floor)
        d = v.shape[1]
        unit = np.divide(v, r[:, None], out=np.zeros_like(v), where=r[:, None] > 0)
        theta = math.radians(l.bearing_error_deg)
        if d == 2 and theta > 0:
            a = self.rng.normal(0.0, theta, len(r))
            c, s = np.cos(a), np.sin(a)
            unit = np.stack([c * unit[:, 0] - s * unit[:, 1], s * unit[:, 0] + c * unit[:, 1]], 1)
        elif d == 3 and theta > 0:
            unit = unit + self.rng.normal(0.0, theta, unit.shape)
            unit /= np.maximum(np.linalg.norm(unit, axis=1, keepdims=True), 1e-300)
        return unit * r2[:, None]

    def _random_directions(self, shape) -> np.ndarray:
        g = self.rng.normal(size=shape)
        return g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-300)


class LinkMeasures:
    """The vectors ``m`` messages measure on their links, as
    ``Localiser.measure_links(true_of, m, links)`` gives them: called with
    an (m, dim) array, writes them in it; ``draws()`` gives their noise
    drawn and the links' geometry instead (``Localiser.link_draws``), for a
    caller that applies them itself (the compiled store), or None."""

    def __init__(self, localiser, true_of, m: int, links):
        self.localiser = localiser
        self.true_of = true_of
        self.m = m
        self.links = links

    def __call__(self, out):
        return self.localiser.measure_links(self.true_of, self.m, self.links, out=out)

    def draws(self):
        return self.localiser.link_draws(self.m, self.links)


# ------------------------------------------------------- hood construction

def merge_self(rows: np.ndarray, indptr: np.ndarray, nbr: np.ndarray, ids=None):
    """Insert each observer's own edge into its CSR run, keeping id order.

    ``nbr`` must be sorted by id within each observer's run (tables and
    link queries are); ``ids``: by these ids of the rows instead (a kernel
    in space order keeps the user's order in a run, ``locality``). Returns
    (indptr, dst, is_self, place of each given edge, observer row of each
    edge) of the merged edge list; observers are ``rows`` (global ids).
    Linear: no sort.
    """
    b = len(rows)
    lens = np.diff(indptr)
    obs = np.repeat(np.arange(b), lens)
    if ids is None:
        before = nbr < np.take(rows, obs)            # neighbours ahead of the self edge
    else:
        before = np.take(ids, nbr) < np.take(ids, np.take(rows, obs))
    # a run's count of them: differences of one running count (an integer
    # cumsum, cheaper than a float-weighted bincount)
    ahead = np.zeros(len(nbr) + 1, dtype=np.int64)
    np.cumsum(before, out=ahead[1:])
    new_indptr = indptr + np.arange(b + 1)
    self_at = new_indptr[:-1] + (ahead[indptr[1:]] - ahead[indptr[:-1]])
    e = len(nbr) + b
    is_self = np.zeros(e, dtype=bool)
    is_self[self_at] = True
    # the given edges keep their order and fill every other place
    where = np.flatnonzero(~is_self)
    dst = np.empty(e, dtype=np.int64)
    dst[where] = nbr
    dst[self_at] = rows
    src = np.repeat(np.arange(b), lens + 1)
    return new_indptr, dst, is_self, where, src


def hood_from_edges(rows, indptr, nbr, vec, lag, weight, self_weight, dim) -> tuple:
    """A ``runtime.Neighbourhood`` over a batch from its non-self edges.

    ``dst`` holds global device ids; the self edge has a zero vector, zero
    lag and the observer's own weight. Returns (hood, position of each
    given edge in the hood's edge order).
    """
    new_indptr, dst, is_self, where, src = merge_self(rows, indptr, nbr)
    e = len(dst)
    v = np.zeros((e, dim))
    lg = np.zeros(e)
    w = np.empty(e)
    v[where] = vec
    lg[where] = lag
    w[where] = weight
    w[is_self] = self_weight
    hood = Neighbourhood(n=len(rows), indptr=new_indptr, src=src, dst=dst, vec=v, lag=lg,
                         weight=w, is_self=is_self)
    return hood, where


def edge_values(block, valid, shape, e_total, where, self_mask):
    """Scatter neighbour data (over given edges) into hood edge order as a runtime value."""
    w = block.shape[1]
    full = np.zeros((e_total, w))
    ok = np.zeros(e_total, dtype=bool)
    full[where] = block
    ok[where] = valid
    return unflatten(full, shape), ok


__all__ = ["NeighbourTable", "Localiser", "LinkMeasures", "hood_from_edges", "edge_values", "flatten"]
