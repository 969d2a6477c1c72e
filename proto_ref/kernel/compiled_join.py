"""A deferred table batch's join compiled by numba (a dependency; numpy where it is missing).

A deferred neighbour-table batch (grouping.TableJoin) reads, at its
instant, each firing device's run of table slots into the group's
columns: the slot's sender, vector, age, weight, the exports' columns and
their validity bits. In numpy that is the run's slots listed
(``NeighbourTable.hood_of``), their senders gathered, their 64-byte
records gathered into a temporary and split column by column: half a
dozen passes over a batch whose records the caches do not hold. Here it is
one loop that walks each row's run once, reads each slot's record line
once and writes every column of its edge.

Only loads, stores, one subtraction (the age, ``t - stamp``), the least
of each run's timeouts and an integer conversion of exact integers (the
validity bits, below 2^52) are compiled, with prefetch hints that change
no value (``compiled.prefetch``), so the columns hold the numpy path's
bits (a test compares them). ``join_runs_py`` is plain Python, what numba
compiles, so the test runs it without numba too. Whether a batch uses the loop follows delivery's
rule (``compiled.use_compiled``): always under the ``numba`` backend,
above ``AUTO_EDGES`` edges under ``auto``, never without numba.
"""

from __future__ import annotations

import math

import numpy as np

from .compiled import HAVE_NUMBA, _compiled, prefetch

# rows ahead whose runs' lines the loop asks for (their counts twice as
# far; into the outer caches, ``compiled.READ_LOCALITY``); measured on 10^4
# SwarmBot batches, the loop 15-20 % faster
AHEAD = 2

# a batch of fewer edges than this is joined by numpy under ``auto``
AUTO_EDGES = 1 << 12


def use_compiled_join(backend, edges: int) -> bool:
    """Whether a table batch of ``edges`` edges under VM backend ``backend``
    (a machine's ``backend`` name, None if not known) joins by the loop."""
    if not HAVE_NUMBA:
        return False
    return backend == "numba" or (backend == "auto" and edges >= AUTO_EDGES)


def join_runs_py(record, sender, count, self_pos, soonest, rows, width, t, e0,
                 stamp_col, weight_col, vec_col, medium, weights, src_cols, bit_cols,
                 vec, lag, weight, dst, cols, bits, indptr, self_idx, own, every, differ):
    """Rows ``rows``' runs of slots (row ``r``: slots ``r * width`` on,
    ``count[r] + 1`` of them, its own at ``self_pos[r]``; column 0 of a
    record its timeout, ``soonest[r]`` set to the least) into edges ``e0``
    on, run after run: per edge its slot's ``sender`` (``dst``), the
    record's vector (``vec``, columns ``vec_col`` on), age ``t - stamp``
    (``lag``), weight (the record's, or ``weights`` of the sender when
    ``medium``), export columns ``src_cols`` (rows of ``cols``) and bit
    columns ``bit_cols`` as integers (rows of ``bits``); ``indptr[i]`` the
    first edge of row ``i`` and ``self_idx[i]`` its own (both counted from
    edge 0, ``indptr`` one longer), ``own[i]`` its ``weights``. The self
    edges are written as the group reads them (``TableJoin.read``): vector
    and age 0, bits all ones, and ``every[j]`` ANDed with bit column ``j``
    over the other edges; ``differ[p]``, while 0, ORed with the XOR of the
    bits of export columns ``2p`` and ``2p + 1`` over the other edges (so
    it stays 0 exactly when the two are the same bits wherever they are
    read: ``TableJoin``'s ``same``). Returns the edge after the last, or -1
    (nothing written) if the runs would not fit the columns. Plain Python,
    compiled by ``join_runs``."""
    dim = vec.shape[1]
    words = record.view(np.int64)   # (the records' bits, to tell columns apart)
    nc = src_cols.shape[0]
    nb = bit_cols.shape[0]
    e = e0
    for i in range(rows.shape[0]):   # (no write beyond the columns: none at all)
        e += count[rows[i]] + 1
    if e > dst.shape[0]:
        return -1
    n_rows = rows.shape[0]
    e = e0
    for i in range(n_rows):
        r = rows[i]
        base = r * width
        n = count[r] + 1
        # the memory of the rows ahead asked for (a hint, no value changes):
        # their counts twice as far, then their runs' record lines, so the
        # scattered runs' misses overlap
        if i + 2 * AHEAD < n_rows:
            r4 = rows[i + 2 * AHEAD]
            prefetch(count, r4)
            prefetch(self_pos, r4)
            prefetch(weights, r4)
        if i + AHEAD < n_rows:
            r2 = rows[i + AHEAD]
            b2 = r2 * width
            n2 = count[r2] + 1
            prefetch(sender, b2)
            prefetch(sender, b2 + n2 - 1)
            for k in range(n2):
                prefetch(record, b2 + k)
        indptr[i] = e
        self_idx[i] = e + self_pos[r]
        own[i] = weights[r]
        # column by column along the run (its slots are adjacent records):
        # short loops of independent loads, the run's lines in the cache
        # after the first (one loop over the slots writing every column is
        # about a third slower: fewer loads in flight), two columns a loop
        # (a short loop's own cost paid half as often: ~8 % of the loop)
        for k in range(n):
            dst[e + k] = sender[base + k]
        # the row's expiry bound made exact (``NeighbourTable.bound``): the
        # least timeout of its run (the own slot's is +inf)
        lo = math.inf
        for k in range(n):
            lag[e + k] = t - record[base + k, stamp_col]
            x = record[base + k, 0]
            if x < lo:
                lo = x
        soonest[r] = lo
        if medium:
            for k in range(n):
                weight[e + k] = weights[dst[e + k]]
        else:
            for k in range(n):
                weight[e + k] = record[base + k, weight_col]
        j = 0
        while j + 1 < dim:
            c = vec_col + j
            for k in range(n):
                vec[e + k, j] = record[base + k, c]
                vec[e + k, j + 1] = record[base + k, c + 1]
            j += 2
        if j < dim:
            c = vec_col + j
            for k in range(n):
                vec[e + k, j] = record[base + k, c]
        sp = self_pos[r]
        j = 0
        while j + 1 < nc:
            c0 = src_cols[j]
            c1 = src_cols[j + 1]
            if differ[j >> 1] == 0:
                # the pair told apart as it is copied (the lines in the
                # cache; a column compare when the group runs reads both
                # from memory again): over the whole run, and on a
                # difference again without the self edge (its record none
                # of its own)
                d = 0
                for k in range(n):
                    cols[j, e + k] = record[base + k, c0]
                    cols[j + 1, e + k] = record[base + k, c1]
                    d |= words[base + k, c0] ^ words[base + k, c1]
                if d != 0:
                    d = 0
                    for k in range(n):
                        if k != sp:
                            d |= words[base + k, c0] ^ words[base + k, c1]
                    differ[j >> 1] = d
            else:
                for k in range(n):
                    cols[j, e + k] = record[base + k, c0]
                    cols[j + 1, e + k] = record[base + k, c1]
            j += 2
        if j < nc:
            c = src_cols[j]
            for k in range(n):
                cols[j, e + k] = record[base + k, c]
        # the self edge: its record is none of its own (the reader's value
        # stands there), written in the lines just written
        for j in range(dim):
            vec[e + sp, j] = 0.0
        lag[e + sp] = 0.0
        for j in range(nb):
            c = bit_cols[j]
            acc = every[j]
            for k in range(n):
                b = int(record[base + k, c])
                bits[j, e + k] = b
                if k != sp:
                    acc &= b
            bits[j, e + sp] = -1
            every[j] = acc
        e += n
    indptr[rows.shape[0]] = e
    return e


def join_runs(*args) -> int:
    """``join_runs_py``, compiled with the prefetch hints (``compiled._compiled``:
    on first use, or loaded from numba's cache)."""
    return _compiled(join_runs_py)(*args)


__all__ = ["AUTO_EDGES", "HAVE_NUMBA", "use_compiled_join", "join_runs", "join_runs_py"]
