"""The neighbour tables' admission of new entries compiled by numba (the optional extra).

A table fills up in a swarm's first rounds: some hundred thousand new
neighbours an instant at 10^5 devices, each merged into its receiver's
row, which is kept sorted by sender (``NeighbourTable._insert``). In numpy
that is the new entries grouped and sorted, the old runs listed, a merged
order searched, and the whole 64-byte records of every entry behind an
insertion gathered and scattered, with their senders and links: a score
of passes over arrays the caches do not hold. Here it is one loop per row
that merges the row's new entries into it in place, from the row's end
backwards: an entry only moves right (to a slot already moved from, or
a free one), so each slot is written once, and its record line is read
once.

Nothing is computed but places and counts (the memory of the entries
ahead asked for by prefetch hints, which change no value,
``compiled.prefetch``): records are moved as their 64-bit words (integers: every bit kept, NaN payloads included), so the
table holds the numpy merge's bits — records, senders, slot links, the
link cache, each row's own place and count, the rows' change epochs (a
test compares them). A batch where one receiver hears one sender twice
(numpy's unstable sort would pick their order) is left to numpy.
``insert_rows_py`` is plain Python, what numba compiles, so the test runs
it without numba too. Used where delivery's loops are
(``compiled.use_compiled``, the table's ``compiled``).
"""

from __future__ import annotations

import numpy as np

from .compiled import prefetch, prefetch_write

# a receiver's new entries up to this many are sorted by insertion (a
# row's share of an instant is a handful); more by numpy's sort
SMALL_GROUP = 32

# new entries ahead whose records, and rows' runs, the merge asks for (a
# read's hint into the outer caches, ``compiled.READ_LOCALITY``)
# (measured on a 10^5-device table filling: the merge ~15 % faster than
# with the next row's records only)
AHEAD = 8


def insert_rows_py(receiver, sender, rec, link_ids, n, width, count, self_pos, tsender,
                   slot_link, record, cache, has_cache, changed, epoch, order, placed, start,
                   rs, ss):
    """Merge new entries ``i`` (receiver row ``receiver[i]``, ``sender[i]``,
    record ``rec[i]``, link ``link_ids[i]`` or -1) into rows of ``n``
    slots of ``width`` (row ``r``: ``count[r] + 1`` entries from ``r *
    width`` sorted by ``tsender``, its own at ``self_pos[r]``; records
    ``record``, as integers like ``rec``; each slot's link ``slot_link``
    and, when ``has_cache``, each link's slot ``cache``), each row kept
    sorted; every row changed gets ``changed[r] = epoch``. ``order``,
    ``placed``, ``rs``, ``ss`` (as long as the entries) and ``start``
    (``n + 1``, or unused when the entries are few) are scratch: the
    entries' order by (receiver, sender), each new entry's slot, the
    receivers and senders in that order. Returns 0 when merged;
    nothing written and the widest row's need when some row needs more
    than ``width`` slots, or -1 when a receiver has one sender twice.
    Plain Python, compiled by ``insert_rows``."""
    m = receiver.shape[0]
    _sort(receiver, sender, n, order, start, rs)
    for a in range(m):
        ss[a] = sender[order[a]]
    # the rows' needs and the senders told apart, before anything is written
    need = 0
    lo = 0
    while lo < m:
        r = rs[lo]
        hi = lo + 1
        while hi < m and rs[hi] == r:
            if ss[hi] == ss[hi - 1]:
                return -1
            hi += 1
        total = count[r] + 1 + hi - lo
        if total > need:
            need = total
        lo = hi
    if need > width:
        return need
    cols = record.shape[1]
    lo = 0
    pf = 0
    while lo < m:
        r = rs[lo]
        hi = lo + 1
        while hi < m and rs[hi] == r:
            hi += 1
        # the entries ahead asked for: their records, then their rows' runs
        while pf < m and pf < hi + AHEAD:
            x = order[pf]
            prefetch(rec, x)
            prefetch(link_ids, x)
            if pf + AHEAD < m:
                prefetch(count, rs[pf + AHEAD])
            rr = rs[pf]
            if pf == 0 or rs[pf - 1] != rr:
                b2 = rr * width
                c2 = count[rr] + 1
                for q in range(0, c2 + 8, 8):   # (a line holds 8 senders, 8 links)
                    prefetch_write(tsender, b2 + q)
                    prefetch_write(slot_link, b2 + q)
                for q in range(0, c2):
                    prefetch_write(record, b2 + q)
            pf += 1
        base = r * width
        i = count[r]                 # the row's last old entry
        k = count[r] + hi - lo       # the slot the row's last entry ends in
        j = hi - 1                   # the last new entry (by sender)
        while j >= lo:
            x = order[j]
            s = ss[j]
            dst = base + k
            if i >= 0 and tsender[base + i] >= s:   # (a new one goes before an equal old one)
                src = base + i
                for c in range(cols):
                    record[dst, c] = record[src, c]
                tsender[dst] = tsender[src]
                lk = slot_link[src]
                slot_link[dst] = lk
                if has_cache and lk >= 0:
                    cache[lk] = dst
                if tsender[dst] == r:
                    self_pos[r] = k
                i -= 1
            else:
                for c in range(cols):
                    record[dst, c] = rec[x, c]
                tsender[dst] = s
                slot_link[dst] = link_ids[x]
                placed[j] = dst
                j -= 1
            k -= 1
        count[r] += hi - lo
        changed[r] = epoch
        lo = hi
    if has_cache:   # the new entries' links bound after the moved ones' (numpy's order)
        for a in range(m):
            lk = link_ids[order[a]]
            if lk >= 0:
                cache[lk] = placed[a]
    return 0


def _sort(receiver, sender, n, order, start, rs):
    """``order``: the entries by receiver, then sender (ties in arrival
    order). Many: a counting sort by receiver (``start``: n + 1 scratch),
    then each receiver's few by insertion; few: a sort of their keys."""
    m = receiver.shape[0]
    if m * 8 <= n:
        keys = receiver * (n + 1) + sender
        by = np.argsort(keys, kind="mergesort")
        for a in range(m):
            order[a] = by[a]
            rs[a] = receiver[by[a]]
        return
    for r in range(n + 1):
        start[r] = 0
    for i in range(m):
        start[receiver[i] + 1] += 1
    for r in range(n):
        start[r + 1] += start[r]
    for i in range(m):
        r = receiver[i]
        order[start[r]] = i
        start[r] += 1
    # (``start[r]`` is now the end of row r's group)
    lo = 0
    for r in range(n):
        hi = start[r]
        for a in range(lo, hi):
            rs[a] = r
        if hi - lo > SMALL_GROUP:
            sub = order[lo:hi].copy()
            by = np.argsort(sender[sub], kind="mergesort")
            for a in range(hi - lo):
                order[lo + a] = sub[by[a]]
        else:
            for a in range(lo + 1, hi):
                x = order[a]
                key = sender[x]
                b = a - 1
                while b >= lo and sender[order[b]] > key:
                    order[b + 1] = order[b]
                    b -= 1
                order[b + 1] = x
        lo = hi


def search_rows_py(receiver, sender, count, tsender, width, out):
    """``out[i]``: the slot of sender ``sender[i]`` in row ``receiver[i]``
    (``count[r] + 1`` senders from ``r * width``, ascending), its first
    if twice, or -1: a binary search of the row, as
    ``NeighbourTable._search``'s. Plain Python, compiled by ``search_rows``."""
    m = receiver.shape[0]
    for i in range(m):
        if i + AHEAD < m:   # (a row ahead asked for: its count, then its senders)
            r2 = receiver[i + AHEAD]
            prefetch(tsender, r2 * width + (count[r2] >> 1))
            if i + 2 * AHEAD < m:
                prefetch(count, receiver[i + 2 * AHEAD])
        r = receiver[i]
        s = sender[i]
        base = r * width
        lo = 0
        hi = count[r] + 1
        while lo < hi:
            mid = (lo + hi) >> 1
            if tsender[base + mid] < s:
                lo = mid + 1
            else:
                hi = mid
        if lo <= count[r] and tsender[base + lo] == s:
            out[i] = base + lo
        else:
            out[i] = -1


def remove_rows_py(slots, width, count, self_pos, tsender, slot_link, record, cache,
                   has_cache, changed, epoch, inf_bits):
    """Drop the entries at flat ``slots`` (ascending, neighbour entries of
    rows as ``insert_rows_py`` has them): each row's later entries moved
    left over them (records as integers), its freed tail slots emptied
    (sender and link -1, a record of zeros with timeout ``inf_bits``), the
    removed slots' links unbound and the row's kept ones bound again
    (``NeighbourTable.remove``'s order); every row changed gets
    ``changed[r] = epoch``. Returns 0; nothing written and -2 when
    ``slots`` is not strictly ascending, or -1 when one is not a
    neighbour entry. Plain Python, compiled by ``remove_rows``."""
    m = slots.shape[0]
    for a in range(m):
        if a > 0 and slots[a] <= slots[a - 1]:
            return -2
        r = slots[a] // width
        if slots[a] - r * width > count[r] or tsender[slots[a]] == r:
            return -1
    if has_cache:   # (every removed link unbound before any is bound again; the
        # removed slots' own links are overwritten below, moved over or emptied)
        for a in range(m):
            lk = slot_link[slots[a]]
            if lk >= 0:
                cache[lk] = -1
    cols = record.shape[1]
    a = 0
    while a < m:
        r = slots[a] // width
        base = r * width
        b = a + 1
        while b < m and slots[b] < base + width:
            b += 1
        n_old = count[r] + 1
        w = slots[a] - base      # the row's first removed entry: the ones before stay
        nxt = a
        for k in range(w, n_old):
            src = base + k
            if nxt < b and slots[nxt] == src:
                nxt += 1
                continue
            dst = base + w
            for c in range(cols):
                record[dst, c] = record[src, c]
            tsender[dst] = tsender[src]
            slot_link[dst] = slot_link[src]
            if tsender[dst] == r:
                self_pos[r] = w
            w += 1
        if has_cache:
            for q in range(w):
                lk = slot_link[base + q]
                if lk >= 0:
                    cache[lk] = base + q
        for q in range(w, n_old):
            at = base + q
            tsender[at] = -1
            slot_link[at] = -1
            record[at, 0] = inf_bits
            for c in range(1, cols):
                record[at, c] = 0
        count[r] = w - 1
        changed[r] = epoch
        a = b
    return 0


def insert_rows(*args) -> int:
    """``insert_rows_py``, compiled with the prefetch hints (on first use,
    or loaded from numba's cache)."""
    hit = _COMPILED.get("insert_rows")
    if hit is None:
        hit = _COMPILED["insert_rows"] = _jit_loop(insert_rows_py)
    return hit(*args)


def _jit_loop(fn):
    import types

    from numba import njit

    from .compiled import _COMPILED as shared, _prefetcher

    hints = {}
    for name, write, plain in (("prefetch", False, prefetch), ("prefetch_write", True, prefetch_write)):
        if name not in shared:   # (as ``compiled._compiled`` makes them, shared with its loops)
            shared[name] = _prefetcher(write) or njit(inline="always")(plain)
        hints[name] = shared[name]
    sort = njit(cache=True, nogil=True)(_sort)
    loop = types.FunctionType(fn.__code__, dict(fn.__globals__, _sort=sort, **hints),
                              fn.__name__)
    return njit(cache=True, nogil=True)(loop)


def search_rows(*args) -> None:
    """``search_rows_py``, compiled with the prefetch hints."""
    hit = _COMPILED.get("search_rows")
    if hit is None:
        hit = _COMPILED["search_rows"] = _jit_loop(search_rows_py)
    hit(*args)


def remove_rows(*args) -> int:
    """``remove_rows_py``, compiled."""
    hit = _COMPILED.get("remove_rows")
    if hit is None:
        hit = _COMPILED["remove_rows"] = _jit_loop(remove_rows_py)
    return hit(*args)


_COMPILED: dict = {}

__all__ = ["AHEAD", "SMALL_GROUP", "insert_rows", "insert_rows_py", "remove_rows",
           "remove_rows_py", "search_rows", "search_rows_py"]
