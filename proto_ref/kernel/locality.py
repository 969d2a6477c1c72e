"""The kernel's own numbering of a large swarm: devices in space order.

A swarm's device ids are the caller's, and nothing ties them to where the
devices stand: from 10^4 devices on, every neighbour read of a round (the
board's column at each edge's sender) lands on a random cache line, and
the round waits on memory (at 10^6 on a 32 MB-L3 host, ~4x slower than the
same swarm numbered along space). So a kernel of many devices may run on
its own numbering: row ``r`` of every kernel array is user device
``ids[r]``, rows ordered along a Z-curve of the cells of the communication
range. Where ids meet the outside they are the user's: a record's rows
(``records.Recorder._emit``), a sensor's point index (``mid``, regions
carried by their points).

A row's neighbours are listed in the user's order all the same (the
medium's edges relabelled, ``relabel_edges``; the link graph's queries,
``radio.CommGraph.ids``; the self edge's place, ``merge_self``), so a sum
or a fold over a neighbourhood adds the same values in the same order.

Only where that changes nothing is it chosen by itself (``order="auto"``):
a deterministic platform (no draw whose order follows the rows), a script
with no random primitive (the VM draws a batch's numbers in row order) and
no actuator (a swarm that moves: its graph is queried anew, and its
weights are a Voronoi decomposition of the points in the kernel's order),
and no fault, trace, watch or script update naming devices. Then each
device sees the same neighbours in the same order with the same values as
in the caller's numbering: the run is the same, record for record
(``tests/kernel/test_locality.py``). ``order="locality"`` asks for it on
any such structurally plain run (noisy platforms, tables and random
primitives included, whose draws then fall to devices in the kernel's
order: the same seed still gives the same bits, but not the bits of the
caller's numbering); ``order="given"`` never renumbers.
"""

from __future__ import annotations

import numpy as np

# the least swarm auto renumbers: below it a round's arrays fit the core's
# caches in any order. Measured, steady rounds of ideal distance-to on
# numba, space order / the user's (paired medians of alternated slices):
# 0.95 at 3,000 devices, 0.92 at 5,000, 0.82 at 10^4, 0.81 at 2*10^4; 10^5
# 0.6, 10^6 0.24 (whole 100-round runs). The fused machine gains nothing
# at 10^4 (1.01) and loses nothing.
LOCALITY_FROM = 4096

ORDERS = ("auto", "locality", "given")


def z_order(positions: np.ndarray, cell: float) -> np.ndarray:
    """Rows of ``positions`` along a Z-curve of cells of side ``cell`` (a
    stable sort: ties in the caller's order)."""
    pos = np.asarray(positions, dtype=float)
    n, dim = pos.shape
    if n == 0 or dim == 0:
        return np.arange(n, dtype=np.int64)
    with np.errstate(invalid="ignore"):   # (a nan or inf coordinate: some cell, still a permutation)
        c = np.floor((pos - pos.min(axis=0)) / cell).astype(np.uint64)
    bits = min(max(int(c.max()).bit_length(), 1), 64 // max(dim, 1))
    key = np.zeros(n, dtype=np.uint64)
    for b in range(bits):   # interleave the cells' bits, lowest first
        for d in range(dim):
            bit = (c[:, d] >> np.uint64(b)) & np.uint64(1)
            key |= bit << np.uint64(b * dim + d)
    return np.argsort(key, kind="stable")


def plain_script(script) -> str | None:
    """Why ``script``'s run could differ in another numbering, or None."""
    from ..vm.isa import Op, instructions

    for _pc, op, operands in instructions(script.code):
        if op is Op.RANDOM:
            return f"random primitive '{script.prims[operands[0]]}'"
        if op is Op.ACT:
            return f"actuator '{script.prims[operands[0]]}'"
    return None


def plain_platform(p) -> str | None:
    """Why platform ``p`` draws in an order that follows the rows, or None."""
    c, loc, clock = p.comm, p.localisation, p.clock
    if c.model != "unit-disk" or c.tx_loss or c.rx_loss:
        return "a lossy or modelled radio"
    if loc.range_error or loc.bearing_error_deg or loc.gps_error:
        return "ranging or GPS error"
    if not clock.synchronous or clock.period_variance or clock.rate_variance:
        return "free-running clocks"
    if p.neighbours.discovery != "blackboard":
        return "neighbour tables"
    if p.body.actuation_error:
        return "actuation error"
    return None


def plain_environment(environment) -> str | None:
    """Why ``environment`` holds values by device (a layer's array over
    the swarm, in the caller's order), or None."""
    for (name, _index), layers in getattr(environment, "layers", {}).items():
        for layer in layers:
            v = layer.value
            if not callable(v) and any(np.ndim(x) for x in _leaves(v)):
                return f"sensor '{name}' given as values by device"
    return None


def _leaves(v):
    if isinstance(v, (tuple, list)):
        for x in v:
            yield from _leaves(x)
    else:
        yield v


def choose(order: str, positions, radius: float, *, script, platform, structural) -> np.ndarray | None:
    """The kernel's ``ids`` (row -> user device) for ``order``, or None for
    the caller's numbering. ``structural``: why the run's inputs name
    devices (faults, traces, watches, updates), or None."""
    if order not in ORDERS:
        raise ValueError(f"order must be one of {', '.join(ORDERS)}, got {order!r}")
    n = len(positions)
    if order == "given":
        return None
    if order == "locality":
        if structural is not None:
            raise ValueError(f"order 'locality' cannot renumber a run with {structural}")
    elif (n < LOCALITY_FROM or structural is not None or script is None
          or plain_script(script) is not None or plain_platform(platform) is not None):
        return None
    ids = z_order(positions, float(radius))
    if np.array_equal(ids, np.arange(n)):
        return None   # already in space order: nothing to map
    return ids


def relabel_edges(indptr, src, dst, rows: np.ndarray):
    """A medium's CSR edges (src then dst order, as ``medium.build_edges``
    makes them) with every device ``d`` named by its kernel row ``rows[d]``:
    row ``r`` is the run of user device ``ids[r]`` as it was, its
    neighbours (and its self edge) in the order of the user's numbering, so
    a sum or a fold over them adds them in the same order. The runs are
    gathered, not sorted, and no tree is queried again."""
    del src   # (the rows are the runs' order: src is made anew)
    n = rows.shape[0]
    ids = inverse(rows)
    lens = np.diff(indptr)[ids]
    out = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(lens, out=out[1:])
    # each new edge's place in the old list: its run's old start, then on by one
    sel = np.arange(out[-1], dtype=np.int64)
    sel += np.repeat(indptr[:-1][ids] - out[:-1], lens)
    return out, np.repeat(np.arange(n, dtype=np.int64), lens), np.take(rows, np.take(dst, sel))


def inverse(ids: np.ndarray) -> np.ndarray:
    """``rows`` with ``rows[ids] = arange``: the kernel row of each user device."""
    rows = np.empty_like(ids)
    rows[ids] = np.arange(ids.shape[0], dtype=ids.dtype)
    return rows
