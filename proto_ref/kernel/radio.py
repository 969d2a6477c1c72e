"""Broadcast of exports between executions: links, loss, packets, backoff.

A device broadcasts its exports halfway between two executions (clocks.py
schedules it). Who can hear it is the *communication model*:

* ``unit-disk``      every device within range;
* ``line-of-sight``  within range and not blocked by an obstacle
                     (``manifold.line_of_sight``), as SwarmBots' infrared;
* ``wired``          fixed links to up to ``links`` nearest devices within
                     range, built once (Topobo's four connectors);
* ``probabilistic``  within range, received with a probability falling
                     linearly from 1 at ``falloff * range`` to 0 at range.

An export bigger than a packet travels as several packets; the message
counts as received only if every packet arrives (a transmit loss drops a
packet for every receiver, a receive loss for one). Bandwidth bounds the
packets per second: a message takes ``packets / (bit_rate / 8 /
packet_bytes)`` seconds on air, and a send that falls while the radio is
still busy is skipped. With ``backoff`` a device whose exports have not
changed waits ``R = ceil(1.6^b)`` rounds between sends, ``b`` growing by
one per unchanged send up to ``backoff_cap`` and reset to 0 by a change.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
from scipy.spatial import cKDTree

HEADER_BYTES = 8        # id, timestamp, version: as an MIT Proto packet header
BYTES_PER_NUMBER = 4    # devices send 32-bit floats


def pairs_within(points: np.ndarray, queries: np.ndarray, radius: float):
    """(query row, point row, distance) for every point within ``radius`` (inclusive)
    of a query, sorted by query row then point row (CSR order)."""
    if len(points) == 0 or len(queries) == 0:
        e = np.zeros(0, dtype=np.int64)
        return e, e, np.zeros(0)
    m = cKDTree(queries).sparse_distance_matrix(cKDTree(points), radius, output_type="ndarray")
    q, p, d = m["i"].astype(np.int64), m["j"].astype(np.int64), m["v"]
    order = np.lexsort((p, q))
    return q[order], p[order], d[order]


def pairs_among(points: np.ndarray, radius: float):
    """(row, neighbour row) of every ordered pair of distinct points within
    ``radius`` (inclusive), sorted by row then neighbour: the pairs
    ``pairs_within(points, points, radius)`` finds without the self pairs,
    from the tree's unordered pairs (several times cheaper than its sparse
    distance matrix)."""
    n = len(points)
    if n < 2:
        e = np.zeros(0, dtype=np.int64)
        return e, e
    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
    i = pairs[:, 0].astype(np.int64)
    j = pairs[:, 1].astype(np.int64)
    del pairs
    key = np.concatenate([i * n + j, j * n + i])   # unique: one sort orders rows then neighbours
    del i, j
    key.sort()
    return np.divmod(key, n)


class CommGraph:
    """Who hears whom under a platform's communication model."""

    def __init__(self, comm, radius: float, manifold=None, rng=None):
        self.comm = comm
        self.radius = float(radius)
        self.manifold = manifold
        self.rng = rng
        self.wired = None  # (sorted codes of links) once built
        self._seed = None  # a medium's unit-disk edges (``seed``)
        # the user device of each row where the kernel numbers them along
        # space (``locality``): a row's links are then listed in the user's
        # order, as they would be in the user's numbering
        self.ids = None

    def seed(self, positions: np.ndarray, radius: float, indptr, src, dst) -> None:
        """Edges already built by a medium: the unit-disk graph of ``positions``
        at ``radius``, self edges included, in CSR order (src then dst), as
        ``medium.build_edges`` makes them from the same tree query as
        ``pairs_among``. While every device is alive at exactly these
        positions they *are* this graph's links (plus the self edges), so
        the first round reads them instead of querying the tree again."""
        pos = np.array(positions, dtype=float, copy=True)   # (a later write to the caller's is not ours)
        self._seed = (pos, float(radius), indptr, src, dst)

    def seeded(self, positions: np.ndarray, alive: np.ndarray):
        """The seed's (indptr, src, dst), self edges included, if it is exactly
        this graph's link graph now; else None. Only a model that keeps every
        pair within range qualifies (unit disk, or line of sight with nothing
        to block it)."""
        s = self._seed
        if s is None or s[1] != self.radius:
            return None
        model = self.comm.model
        if not (model == "unit-disk" or (model == "line-of-sight" and self.manifold is None)):
            return None
        if positions.shape != s[0].shape or not alive.all() or not np.array_equal(positions, s[0]):
            return None
        return s[2], s[3], s[4]

    def links(self, positions: np.ndarray, alive: np.ndarray, idx: np.ndarray, version=None,
              ids: bool = False):
        """(row in idx, neighbour device, distance) of the links of devices ``idx``
        (distance None on a static swarm's graph unless the model is probabilistic).

        The device itself is not included; dead devices neither send nor hear.
        ``version`` names the current positions and liveness: while it does
        not change (a static swarm) the whole link graph is computed once and
        each query is a slice of it. ``ids``: a fourth value, (token, link
        ids, number of links) naming each link in that whole graph (``token``
        is new whenever the graph is), or None on a graph computed per query.
        """
        idx = np.asarray(idx, dtype=np.int64)
        if version is not None:
            token, indptr, j_all, d_all = self.static(positions, alive, version)
            lo = np.take(indptr, idx)
            lens = np.take(indptr, idx + 1) - lo
            ends = np.cumsum(lens)
            total = int(ends[-1]) if len(ends) else 0
            q = np.repeat(np.arange(len(idx)), lens)
            # each link's place in the whole graph: its run's start, then on by one
            lo -= ends - lens
            sel = np.arange(total, dtype=np.int64)
            sel += np.take(lo, q)
            out = q, np.take(j_all, sel), None if d_all is None else np.take(d_all, sel)
            return out + ((token, sel, len(j_all)),) if ids else out
        out = self._links(positions, alive, idx)
        return out + (None,) if ids else out

    def static(self, positions: np.ndarray, alive: np.ndarray, version):
        """(token, indptr over devices, neighbour, distance or None) of the
        whole link graph of a static swarm (``version`` as for ``links``,
        not None): device ``i``'s links are ids ``indptr[i]`` to
        ``indptr[i + 1]``, the ids ``links`` gives; ``token`` names the graph."""
        if getattr(self, "_cached", None) is None or self._cached[0] != version:
            self._cached = (version, self._graph(positions, alive))
        indptr, j_all, d_all = self._cached[1]
        return self._cached, indptr, j_all, d_all

    def link_ends(self, token):
        """(sender, receiver) of every link of the graph ``token`` names."""
        indptr, j_all, _d = token[1]
        return np.repeat(np.arange(len(indptr) - 1), np.diff(indptr)), j_all

    def _graph(self, positions, alive):
        """The links of every device as CSR (indptr over devices, neighbour, distance)."""
        seeded = self.seeded(positions, alive)
        if seeded is not None:   # every device's run loses its one self edge
            indptr, src, dst = seeded
            return indptr - np.arange(len(indptr)), dst[src != dst], None
        every = np.arange(len(positions))
        if self.comm.model == "probabilistic":   # (its reach reads the tree's distances)
            q, j, d = self._links(positions, alive, every)
            q, j, d = q[alive[q]], j[alive[q]], d[alive[q]]
        else:
            live = np.flatnonzero(alive)
            q, j = pairs_among(positions[live], self.radius)
            q, j = self._user_order(live[q], live[j])
            # no distances: only a probabilistic reach reads them (two
            # edge-sized temporaries fewer in the first round)
            q, j, d = self._by_model(positions, alive, every, q, j, None)
        indptr = np.zeros(len(positions) + 1, dtype=np.int64)
        np.cumsum(np.bincount(q, minlength=len(positions)), out=indptr[1:])
        return indptr, j, d

    def _links(self, positions: np.ndarray, alive: np.ndarray, idx: np.ndarray):
        live = np.flatnonzero(alive)
        q, p, d = pairs_within(positions[live], positions[idx], self.radius)
        q, j, d = self._user_order(q, live[p], d)
        keep = j != idx[q]
        return self._by_model(positions, alive, idx, q[keep], j[keep], d[keep])

    def _user_order(self, q, j, *more):
        """Links (q, j and any arrays ``more`` along them) sorted by row then
        neighbour, the neighbours by user id where the rows are the kernel's
        (``ids``)."""
        if self.ids is None:
            return (q, j, *more)
        order = np.lexsort((np.take(self.ids, j), q))
        return tuple(a[order] for a in (q, j, *more))

    def _by_model(self, positions, alive, idx, q, j, d):
        """The candidate links (row in idx, neighbour, distance) the model keeps."""
        model = self.comm.model
        if model == "line-of-sight" and self.manifold is not None and len(q):
            sight = np.asarray(self.manifold.line_of_sight(positions[idx[q]], positions[j]), dtype=bool)
            q, j, d = q[sight], j[sight], None if d is None else d[sight]
        elif model == "wired":
            if self.wired is None:
                self.build_wired(positions, alive)
            codes = idx[q] * self.n_codes + j
            pos = np.searchsorted(self.wired, codes)
            pos = np.minimum(pos, max(len(self.wired) - 1, 0))
            hit = (self.wired[pos] == codes) if len(self.wired) else np.zeros(len(q), bool)
            q, j, d = q[hit], j[hit], None if d is None else d[hit]
        return q, j, d

    def build_wired(self, positions: np.ndarray, alive: np.ndarray) -> None:
        """Wire the structure once: shortest candidate links first, each device
        taking at most ``links`` (as modules snap to their nearest free
        connectors). A one-off construction, not a per-round loop."""
        n = len(positions)
        self.n_codes = n
        live = np.flatnonzero(alive)
        cap = int(self.comm.links)
        pairs = cKDTree(positions[live]).query_pairs(self.radius, output_type="ndarray")
        if len(pairs) == 0:
            self.wired = np.zeros(0, dtype=np.int64)
            return
        a, b = live[pairs[:, 0]], live[pairs[:, 1]]
        d = np.linalg.norm(positions[a] - positions[b], axis=1)
        order = np.lexsort((b, a, d))
        degree = np.zeros(n, dtype=np.int64)
        chosen = []
        for i, j in zip(a[order].tolist(), b[order].tolist()):
            if degree[i] < cap and degree[j] < cap:
                degree[i] += 1
                degree[j] += 1
                chosen.append((i, j))
        c = np.array(chosen, dtype=np.int64).reshape(-1, 2)
        self.wired = np.unique(np.concatenate([c[:, 0] * n + c[:, 1], c[:, 1] * n + c[:, 0]]))

    def reach_probability(self, d):
        """Per link (distances ``d``; None where the model keeps none)."""
        if self.comm.model != "probabilistic":
            return 1.0
        sure = self.comm.falloff * self.radius
        span = max(self.radius - sure, 1e-12)
        return np.clip((self.radius - d) / span, 0.0, 1.0)


def layout(platform_name: str) -> dict:
    """Byte sizes of a message's fields on a platform's processor.

    The bundled platforms use the VM's data layout of the compiler's
    resource table (so the kernel and the memory fit agree); a user's
    platform gets MIT Proto's 32-bit layout.
    """
    try:
        from ..platforms.resources import resources
        r = resources(platform_name)
    except Exception:  # a user's own platform (or the table not there)
        r = {}
    return {"id": r.get("id_bytes", 2), "timestamp": r.get("timestamp_bytes", 4),
            "number": r.get("scalar_bytes", BYTES_PER_NUMBER) + r.get("tag_bytes", 0),
            "coordinate": r.get("coordinate_bytes", 4)}


def message_bytes(numbers: int, sizes: dict, coordinates: int = 0) -> int:
    """Bytes of one export message: header, global coordinates, the numbers."""
    return (sizes["id"] + sizes["timestamp"] + coordinates * sizes["coordinate"]
            + numbers * sizes["number"])


def packets_for(numbers: int, comm, extra_bytes: int = 0, sizes: dict | None = None) -> int:
    """Packets one message of ``numbers`` exported numbers needs."""
    if sizes is None:
        size = HEADER_BYTES + extra_bytes + BYTES_PER_NUMBER * numbers
    else:
        size = message_bytes(numbers, sizes) + extra_bytes
    if math.isinf(comm.packet_bytes):
        return 1
    return max(1, math.ceil(size / comm.packet_bytes))


def airtime(packets: int, comm) -> float:
    """Seconds a message of ``packets`` keeps the radio busy."""
    if math.isinf(comm.bit_rate) or math.isinf(comm.packet_bytes):
        return 0.0
    per_second = comm.bit_rate / (8.0 * comm.packet_bytes)
    return packets / per_second


class Backoff:
    """Exponential backoff of transmission while exports do not change."""

    # the widest range of exponents given a table of their intervals
    TABLE = 64

    def __init__(self, n: int, cap: int, enabled: bool):
        self.enabled = enabled
        self.cap = int(cap)
        self.b = np.zeros(n, dtype=np.int64)
        self.wait = np.zeros(n, dtype=np.int64)   # rounds still to skip
        # R = ceil(1.6^b) of every exponent ``decide`` can leave (0 to the
        # cap, either way), computed as ``rounds`` computes it: looked up
        # by the exponent, not a power taken per device and instant
        lo, hi = min(0, self.cap), max(0, self.cap)
        self._lo = lo
        self._table = (self.rounds(np.arange(lo, hi + 1, dtype=np.int64))
                       if hi - lo <= self.TABLE else None)

    @staticmethod
    def rounds(b: np.ndarray) -> np.ndarray:
        """R = ceil(1.6^b) of exponents ``b``."""
        return np.ceil(1.6 ** b).astype(np.int64)

    def _rounds_of(self, b: np.ndarray) -> np.ndarray:
        """``rounds(b)`` of exponents ``b`` (in ``decide``'s range), by the table."""
        if self._table is None:
            return self.rounds(b)
        return np.take(self._table, b - self._lo)

    def interval(self, idx) -> np.ndarray:
        """R = ceil(1.6^b): rounds between sends of each device."""
        if not self.enabled:   # b stays 0 (only ``decide`` raises it): R = 1
            return np.ones(len(idx), dtype=np.int64)
        return self._rounds_of(self.b[idx])

    def decide(self, idx: np.ndarray, changed: np.ndarray) -> np.ndarray:
        """Which of ``idx`` transmit at this send opportunity."""
        if not self.enabled:
            return np.ones(len(idx), dtype=bool)
        b, wait = self.b[idx], self.wait[idx]
        b = np.where(changed, 0, b)
        wait = np.where(changed, 0, wait)
        send = wait <= 0
        # an unchanged send doubles (×1.6) the gap before the next one
        grow = send & ~changed
        b = np.where(grow, np.minimum(b + 1, self.cap), b)
        self.b[idx] = b
        nxt = self._rounds_of(b) - 1
        self.wait[idx] = np.where(send, nxt, wait - 1)
        return send

    def reset(self, idx) -> None:
        self.b[idx] = 0
        self.wait[idx] = 0


def deliver(graph: CommGraph, comm, senders: np.ndarray, q: np.ndarray, d: np.ndarray,
            packets: np.ndarray, rng: np.random.Generator, n_links=None) -> np.ndarray:
    """Mask over candidate links (sender row ``q``) of the messages that arrive.

    Each of a sender's packets is lost for everyone with ``tx_loss``, and for
    one receiver with ``rx_loss`` (and the distance model's failure); a
    message arrives only with all its packets. ``q`` may be None (with
    ``n_links``, the number of links) when there is no transmit loss and
    every sender has as many packets.
    """
    if q is not None:
        n_links = len(q)
    kmax = int(packets.max(initial=1))
    lossy = comm.tx_loss > 0 or comm.rx_loss > 0 or comm.model == "probabilistic"
    if not lossy or n_links == 0:
        return np.ones(n_links, dtype=bool)
    ok = None   # (the first packet's mask is the start: no all-true array ANDed)
    p_reach = graph.reach_probability(d)
    single = int(packets.min(initial=1)) >= kmax
    certain = np.isscalar(p_reach) and p_reach >= 1.0
    for k in range(kmax):  # per packet index (a handful), vectorised over links
        # (every draw is made whatever its use: the random stream is the same;
        # one whose value is never read is only skipped over, ``skip``)
        if comm.tx_loss > 0:
            tx_draw = rng.random(len(senders))
        else:
            skip(rng, len(senders))
        rx_ok = rng.random(n_links) >= comm.rx_loss
        if certain:
            skip(rng, n_links)
        else:
            reach = rng.random(n_links)
        # a draw in [0, 1) never fails a certain step: those are not compared
        if comm.tx_loss > 0:
            rx_ok &= (tx_draw >= comm.tx_loss)[q]
        if not certain:
            rx_ok &= reach < p_reach
        # (single: every message has this packet)
        got = rx_ok if single else (packets[q] <= k) | rx_ok
        ok = got if ok is None else np.logical_and(ok, got, out=ok)
    return ok


# bit generators whose ``advance(k)`` moves the state exactly as ``k``
# float64 draws of ``Generator.random`` do (one 64-bit output each)
_ADVANCING = (np.random.PCG64, np.random.PCG64DXSM)


def skip(rng: np.random.Generator, k: int) -> None:
    """Consume ``k`` draws of ``rng.random`` whose values are not needed:
    the stream goes on exactly where ``rng.random(k)`` would leave it. A
    PCG64 generator jumps there (``advance``: a few multiplications, not
    ``k`` draws and an array), unless it holds a buffered 32-bit half,
    which ``advance`` would drop and ``random`` keeps; any other generator
    draws them."""
    if k <= 0:
        return
    if can_skip(rng):
        rng.bit_generator.advance(k)
    else:
        rng.random(k)


def can_skip(rng) -> bool:
    """Whether ``skip`` jumps ``rng`` rather than drawing: a PCG64 bit
    generator holding no buffered 32-bit half (which ``advance`` would drop)."""
    bg = getattr(rng, "bit_generator", None)
    if type(bg) not in _ADVANCING:
        return False
    flag = _half_flag(bg)
    return not (bg.state["has_uint32"] if flag is None else flag.value)


# bit generator class -> whether its state's buffered-half flag is read in
# place (``_half_flag``)
_FLAG_READ: dict = {}


def _half_flag(bg):
    """The bit generator's "has a buffered 32-bit half" flag as a C int in
    its state (after the pointer to the 128-bit words), read in place: its
    ``state`` dictionary, built with the words as Python integers, costs a
    call ~2 us, twice an instant. None where that layout is not found
    (checked once per class against ``state``: then asked there)."""
    kind = type(bg)
    ok = _FLAG_READ.get(kind)
    if ok is None:
        g = kind(7)
        flags = []
        for _ in range(3):   # (a 32-bit draw leaves a half, the next one takes it)
            flags.append((ctypes.c_int.from_address(g.ctypes.state_address + ctypes.sizeof(
                ctypes.c_void_p)).value, int(g.state["has_uint32"])))
            np.random.Generator(g).integers(0, 2, dtype=np.int32)
        ok = _FLAG_READ[kind] = (all(a == b for a, b in flags)
                                 and [b for _a, b in flags] == [0, 1, 0])
    if not ok:
        return None
    return ctypes.c_int.from_address(bg.ctypes.state_address + ctypes.sizeof(ctypes.c_void_p))

