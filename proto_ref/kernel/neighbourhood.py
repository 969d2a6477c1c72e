"""The best-effort neighbour table and the space-time measurements.

Each device keeps a table of the neighbours it has heard (seed paper Sect.
3.3.1): per entry the neighbour's id, a timeout, its relative position
estimate, the timestamp of its data and the exported values. The table has
a fixed per-platform capacity: neighbours are admitted first come first
served and dropped when not heard within the timeout.

Vectorised: all tables of all devices are one set of edge arrays sorted by
``code = receiver * n + sender``, so the entries of a device are a
contiguous run (CSR order, neighbours by id). Inserting, refreshing,
expiring and reading are array operations over the messages or entries
of an instant, never a Python loop over devices.

Measurements follow the platform's localisation model: relative range and
bearing with errors (SwarmBots' infrared), global coordinates with GPS
error (Mica2), or connectivity only (Topobo: the range is an estimate, the
communication range, and the direction carries no information). The
device's own entry is exact: zero vector, zero lag.
"""

from __future__ import annotations

import math

import numpy as np

from ..runtime import Neighbourhood
from .store import flatten, unflatten


class NeighbourTable:
    """The neighbour tables of ``n`` device slots as sorted edge arrays."""

    def __init__(self, n: int, capacity: float, dim: int):
        self.n = n
        self.capacity = capacity
        self.dim = dim
        self.code = np.zeros(0, dtype=np.int64)
        self.cols = {
            "heard": np.zeros(0),             # time the entry was last refreshed
            "expires": np.zeros(0),           # dropped when now > expires
            "stamp": np.zeros(0),             # sender's execution time of the data
            "vec": np.zeros((0, dim)),        # measured at receipt (receive model)
            "weight": np.zeros(0),            # sender's measure-weight estimate
        }
        self.data: dict = {}                  # key -> (block (E, w), valid (E,))
        self.shapes: dict = {}
        self.count = np.zeros(n, dtype=np.int64)

    # ---- shape
    @property
    def size(self) -> int:
        return int(self.code.shape[0])

    @property
    def receiver(self) -> np.ndarray:
        return self._split()[0]

    @property
    def sender(self) -> np.ndarray:
        return self._split()[1]

    def _split(self):
        """(receiver, sender) of every entry, kept while the entry array is."""
        hit = getattr(self, "_split_memo", None)
        if hit is None or hit[0] is not self.code:
            r, s = np.divmod(self.code, self.n)
            hit = self._split_memo = (self.code, r, s)
        return hit[1], hit[2]

    def entries_of(self, rows: np.ndarray):
        """(indptr over rows, entry indices) of the tables of devices ``rows``."""
        rows = np.asarray(rows, dtype=np.int64)
        lo = np.searchsorted(self.code, rows * self.n)
        hi = np.searchsorted(self.code, (rows + 1) * self.n)
        lens = hi - lo
        indptr = np.zeros(len(rows) + 1, dtype=np.int64)
        np.cumsum(lens, out=indptr[1:])
        starts = np.repeat(lo - indptr[:-1], lens)
        return indptr, np.arange(indptr[-1], dtype=np.int64) + starts

    def lookup(self, receiver: np.ndarray, sender: np.ndarray) -> np.ndarray:
        """Entry index of each (receiver, sender) pair, or -1 if absent."""
        codes = receiver * self.n + sender
        if self.size == 0:
            return np.full(len(codes), -1, dtype=np.int64)
        pos = np.minimum(np.searchsorted(self.code, codes), self.size - 1)
        return np.where(self.code[pos] == codes, pos, -1)

    # ---- updates
    def receive(self, receiver, sender, t, stamp, expires, vec, weight, payload: dict) -> np.ndarray:
        """Store the messages heard at ``t`` (arrays over messages, arrival order).

        Known neighbours are refreshed; new ones are admitted in arrival order
        while their receiver has free slots. ``payload[key] = (block, valid)``
        over messages. Returns the mask of messages stored.
        """
        receiver = np.asarray(receiver, dtype=np.int64)
        sender = np.asarray(sender, dtype=np.int64)
        m = len(receiver)
        where = self.lookup(receiver, sender)   # (fastest when the messages come by receiver)
        known = where >= 0
        admit = ~known
        if not math.isinf(self.capacity) and admit.any():
            new = np.flatnonzero(admit)
            r = receiver[new]
            order = stable_order(r, self.n)             # stable: arrival order kept
            rs = r[order]
            first = np.searchsorted(rs, rs)            # start of each receiver's run
            rank = np.empty(len(new), dtype=np.int64)
            rank[order] = np.arange(len(new)) - first
            free = self.capacity - self.count[r]
            admit[new] = rank < free
        stored = known | admit
        fields = {"heard": np.full(m, float(t)), "expires": expires, "stamp": stamp,
                  "vec": vec, "weight": weight}
        self._ensure_keys(payload)
        every = bool(known.all())
        k = where if every else where[known]
        for name, v in fields.items():
            _put_rows(self.cols[name], k, _rows_where(np.asarray(v), known, every))
        for key, (block, valid) in self._full_payload(payload, m).items():
            _set_rows(self.data[key][0], k, block, known, every)
            self.data[key][1][k] = _rows_where(valid, known, every)
        if admit.any():
            self._insert(receiver[admit] * self.n + sender[admit],
                         {name: np.asarray(v)[admit] for name, v in fields.items()},
                         {key: (b[admit], v[admit]) for key, (b, v) in self._full_payload(payload, m).items()})
        return stored

    def _ensure_keys(self, payload: dict) -> None:
        for key, (block, _valid) in payload.items():
            if key not in self.data:
                self.data[key] = (np.zeros((self.size, block.shape[1])), np.zeros(self.size, bool))

    def _full_payload(self, payload: dict, m: int) -> dict:
        """Every key the table holds; keys absent from these messages are invalid."""
        out = {}
        for key, (block, valid) in self.data.items():
            if key in payload:
                out[key] = payload[key]
            else:
                out[key] = (np.zeros((m, block.shape[1])), np.zeros(m, bool))
        return out

    def _insert(self, codes, fields: dict, data: dict) -> None:
        """Merge new entries into the sorted arrays (an insertion, not a re-sort)."""
        order = np.argsort(codes, kind="stable")
        at = np.searchsorted(self.code, codes[order])
        # where the new and the old entries land in the merged arrays
        # (np.insert's rule: a new entry goes before the old entry at ``at``),
        # computed once for every column
        a = len(codes)
        size = self.size + a
        new_at = at + np.arange(a)
        # the old entries keep their order in the slots left free: a boolean
        # mask (one pass) instead of their positions (a search per old entry)
        old_slots = np.ones(size, dtype=bool)
        old_slots[new_at] = False
        new_rows = order

        def merged(old, new):
            out = np.empty((size,) + old.shape[1:], dtype=old.dtype)
            if out.ndim == 2 and out.shape[1] == 0:
                return out
            _put_rows(out, new_at, np.take(new, new_rows, axis=0))
            _put_rows(out, old_slots, old)
            return out

        self.code = merged(self.code, codes)
        for name in self.cols:
            self.cols[name] = merged(self.cols[name], fields[name])
        for key in self.data:
            b, v = self.data[key]
            nb, nv = data[key]
            self.data[key] = (merged(b, nb), merged(v, nv))
        np.add.at(self.count, codes // self.n, 1)

    def remove(self, mask: np.ndarray) -> None:
        """Drop the entries where ``mask``."""
        if not mask.any():
            return
        np.subtract.at(self.count, self.code[mask] // self.n, 1)
        keep = np.flatnonzero(~mask)   # one index for every column: np.take copies rows
        self.code = np.take(self.code, keep)
        for name in self.cols:
            self.cols[name] = np.take(self.cols[name], keep, axis=0)
        for key in self.data:
            b, v = self.data[key]
            self.data[key] = (np.take(b, keep, axis=0), np.take(v, keep))

    def expire(self, t: float, rows=None) -> int:
        """Drop entries not heard within their timeout (of ``rows``' tables, or all)."""
        old = self.cols["expires"] < t
        if rows is not None:
            mine = np.zeros(self.n, dtype=bool)
            mine[rows] = True
            old &= mine[self.receiver]
        self.remove(old)
        return int(old.sum())

    def forget_device(self, dev: np.ndarray) -> None:
        """A device leaves: its table and every entry about it go."""
        gone = np.zeros(self.n, dtype=bool)
        gone[dev] = True
        self.remove(gone[self.receiver] | gone[self.sender])

    def received(self, key, entries: np.ndarray):
        """(block over entries, valid) of export ``key``; all invalid if never heard."""
        if key not in self.data:
            return None, np.zeros(len(entries), dtype=bool)
        b, v = self.data[key]
        return b[entries], v[entries]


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


def _put_rows(out: np.ndarray, idx: np.ndarray, values: np.ndarray) -> None:
    """``out[idx] = values`` over rows (``idx`` indices or a boolean mask); a
    2-D array column by column (1-D scatters are several times cheaper than
    a 2-D fancy assignment)."""
    if out.ndim == 1:
        out[idx] = values
        return
    for c in range(out.shape[1]):
        out[:, c][idx] = values[:, c]


def _rows_where(v: np.ndarray, known: np.ndarray, every: bool) -> np.ndarray:
    return v if every else v[known]


def _set_rows(block: np.ndarray, k: np.ndarray, values: np.ndarray, known: np.ndarray,
              every: bool) -> None:
    """``block[k] = values[known]`` for a (E, w) block; a one-column block by
    its column (a 1-D gather and scatter, several times cheaper than 2-D), an
    empty one (a measure's presence) not at all."""
    w = block.shape[1]
    if w == 0:
        return
    _put_rows(block, k, values if every else values[known])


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


# ------------------------------------------------------- hood construction

def merge_self(rows: np.ndarray, indptr: np.ndarray, nbr: np.ndarray):
    """Insert each observer's own edge into its CSR run, keeping id order.

    ``nbr`` must be sorted by id within each observer's run (tables and
    link queries are). Returns (indptr, dst, is_self, place of each given
    edge, observer row of each edge) of the merged edge list; observers are
    ``rows`` (global ids). Linear: no sort.
    """
    b = len(rows)
    lens = np.diff(indptr)
    obs = np.repeat(np.arange(b), lens)
    before = nbr < rows[obs]                         # neighbours ahead of the self edge
    n_before = np.bincount(obs, weights=before, minlength=b).astype(np.int64)
    new_indptr = indptr + np.arange(b + 1)
    self_at = new_indptr[:-1] + n_before
    rank = np.arange(len(nbr)) - indptr[obs]
    where = new_indptr[obs] + rank + (~before)
    e = len(nbr) + b
    dst = np.empty(e, dtype=np.int64)
    dst[where] = nbr
    dst[self_at] = rows
    is_self = np.zeros(e, dtype=bool)
    is_self[self_at] = True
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


__all__ = ["NeighbourTable", "Localiser", "hood_from_edges", "edge_values", "flatten"]
