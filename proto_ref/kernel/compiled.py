"""Delivery's per-message loop compiled by numba (a dependency; numpy where it is missing).

A broadcast instant on a ranging platform (SwarmBots) stores some ten
thousand messages in the neighbour tables: per message, its link's range
and direction are taken, its noise applied, the sender's record row and
the measured vector written into the receiver's slot, and the row's
expiry bound lowered. In numpy that is a score of passes over the
messages, each paying a call and a temporary; here it is one loop that
reads each message's inputs once and writes its slot's cache line once.

A compiled instant on a static link graph (``arrivals`` then
``store_links``) also makes its random draws in the loops, from the
kernel's generator itself (numba's ``Generator`` methods run numpy's
algorithms on the same bit generator: the same values, the stream left
where numpy leaves it), in numpy's order: the arrivals' draws, then every
heard message's range draw, then their bearing draws. The cosine and sine
are the C library's, as numpy's are; numba compiles no fused multiply-add
unless asked (``fastmath``), so each product and sum is rounded as numpy
rounds it: the stored bits are those of the numpy path
(``NeighbourTable.receive``; tests compare them).

``HAVE_NUMBA`` says whether the loop is there; without numba the kernel
uses the numpy path. The loop is also plain Python (``store_measured_py``,
what numba compiles), so a test can check its bits without numba.
"""

from __future__ import annotations

import importlib.util
import math


def _numba_found() -> bool:
    """Whether numba is installed: looked for, not imported (importing it
    costs a process a third of a second, paid once a loop is first used)."""
    try:
        return importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):   # (a broken or blocked install: none)
        return False


HAVE_NUMBA = _numba_found()

# an instant of fewer messages than this is stored by numpy under ``auto``
# (a small one costs numpy little; the loop is then loaded only by runs
# that have large instants)
AUTO_MESSAGES = 1 << 12


def may_compile(backend) -> bool:
    """Whether some instant under VM backend ``backend`` may use the loops."""
    return HAVE_NUMBA and backend in ("numba", "auto")


_TRIG: list = []


def trig_agrees() -> bool:
    """Whether numpy's float64 cosine and sine are the C library's (what
    the compiled loops call) on this machine: asked once. A numpy built
    with its own vectorised trigonometry would round some angles otherwise,
    and the compiled draws would no longer give the numpy path's bits; the
    kernel then delivers by numpy."""
    if not _TRIG:
        import numpy as np

        # bearing errors (a few degrees), then angles of every size
        a = np.concatenate([np.random.default_rng(0).standard_normal(4096) * 0.05,
                            np.linspace(-40.0, 40.0, 4096), [0.0, -0.0, 1e-300]])
        c, s = np.cos(a), np.sin(a)
        _TRIG.append(all(c[i] == math.cos(x) and s[i] == math.sin(x)
                         for i, x in enumerate(a.tolist())))
    return _TRIG[0]


def use_compiled(backend, messages: int) -> bool:
    """Whether an instant of ``messages`` under VM backend ``backend`` (a
    machine's ``backend`` name, None if not known) stores by the loop."""
    if not HAVE_NUMBA:
        return False
    return backend == "numba" or (backend == "auto" and messages >= AUTO_MESSAGES)


def measured_vector(geometry, k, z, c, s, floor, rotate):
    """The vector a message measures over link ``k`` with range draw ``z``:
    range ``max(|z sd + r|, floor)`` along the link's unit vector (ux, uy),
    its row ``(r, sd, ux, uy)`` of ``geometry``, turned by the angle whose
    cosine and sine are ``c``, ``s`` when ``rotate`` (the expressions of
    ``Localiser.measure_links``, term for term). Plain Python; the compiled
    loops call it compiled and inlined (``_compiled``)."""
    ux = geometry[k, 2]
    uy = geometry[k, 3]
    v = abs(z * geometry[k, 1] + geometry[k, 0])
    r2 = v if (v >= floor or v != v) else floor   # numpy's maximum (nan wins)
    if rotate:
        return (c * ux - s * uy) * r2, (s * ux + c * uy) * r2
    return ux * r2, uy * r2


def store_measured_py(record, slot, via, rows, receiver, soonest, ids, geometry,
                      z, c, s, floor, rotate, vcol):
    """Message ``i`` lowers ``soonest[receiver[i]]`` to its expiry (column
    0 of its sender row ``rows[via[i]]``) and, if ``slot[i]`` is not -1,
    writes that row into ``record[slot[i]]``, its measured vector at
    columns ``vcol``, ``vcol + 1`` (``measured_vector`` over its link
    ``ids[i]``). Plain Python, compiled by ``store_measured``."""
    width = rows.shape[1]
    for i in range(slot.shape[0]):
        x, y = measured_vector(geometry, ids[i], z[i], c[i], s[i], floor, rotate)
        src = via[i]
        e = rows[src, 0]
        row = receiver[i]
        if e < soonest[row]:
            soonest[row] = e
        at = slot[i]
        if at < 0:   # not a known neighbour: admitted (or not) by numpy
            continue
        for col in range(width):
            record[at, col] = rows[src, col]
        record[at, vcol] = x
        record[at, vcol + 1] = y


def arrivals_py(gen, tx, indptr, packets, kmax, single, tx_loss, rx_loss, ok, txd,
                reach_last=True):
    """``radio.deliver`` of senders ``tx`` over their links ``indptr[d]`` to
    ``indptr[d + 1]`` of a static graph, drawn from ``gen`` in its order:
    per packet index, a transmit draw per sender, a receive draw per link,
    then a reach draw per link (drawn, not read: only a probabilistic
    model, never compiled, reads it). ``ok[e]``: whether candidate link
    ``e`` (senders in turn, each one's links in order) got every packet of
    its message (``single``: every message has ``kmax`` packets, else
    ``packets[q]``); ``txd`` holds the transmit draws. Without
    ``reach_last`` the last packet's reach draws, the loop's last, are not
    made: the caller moves the stream past them (``radio.skip``). Returns
    how many arrived. Plain Python, compiled by ``arrivals``."""
    n_tx = tx.shape[0]
    e = 0
    for k in range(kmax):
        for q in range(n_tx):
            txd[q] = gen.random()
        e = 0
        for q in range(n_tx):
            d = tx[q]
            sent = True
            if tx_loss > 0:
                sent = txd[q] >= tx_loss
            # (single: every message has this packet)
            spare = (not single) and packets[q] <= k
            for _link in range(indptr[d], indptr[d + 1]):
                got = gen.random() >= rx_loss
                got = (got and sent) or spare
                if k == 0:
                    ok[e] = got
                else:
                    ok[e] = ok[e] and got
                e += 1
        if reach_last or k < kmax - 1:
            for _link in range(e):   # the reach draws
                gen.random()
    m = 0
    for i in range(e):
        if ok[i]:
            m += 1
    return m


def store_links_py(noise, m, tx, indptr, j_all, ok, cache, record, rows, soonest, geometry,
                   theta, floor, vcol, z, c, s, link, via, slot, miss):
    """A broadcast's candidate links, senders ``tx`` in turn and each one's
    links ``indptr[d]`` to ``indptr[d + 1]`` of a static graph (receiver
    ``j_all``), the ``m`` heard ones (``ok`` over the candidates) numbered
    in that order, measured as ``Localiser.link_draws`` measures them:
    their range draws from ``noise`` first (into ``z``), then, with a
    bearing error (``theta`` > 0 radians), each one's bearing draw as it
    is stored (``theta g + 0``), its cosine and sine into ``c``, ``s``.
    Heard message ``i`` (link ``link[i]``, sender row ``via[i]``, slot
    ``slot[i]``: all three written here) lowers its receiver's ``soonest``
    to its expiry and, if its link has a slot (``cache``), its sender's
    row ``rows[q]`` is written there with the vector measured at columns
    ``vcol``, ``vcol + 1``. The others (a new neighbour, or one the cache
    has not seen) are listed in ``miss``; returns how many. Plain Python,
    compiled by ``store_links``.

    Three passes, not one: the draws (no memory but the generator's), the
    heard links listed with their slots (each sender's run of the link
    arrays asked for ``AHEAD`` senders on), then the records written, each
    message's line asked for ``LINE_AHEAD`` messages on. A message's
    record line is then a prefetch of an address already known rather than
    one waiting on its slot's load, and the writes overlap (measured at
    10^4 devices, replayed and alternated in a run: ~10-15 % under the
    single pass). The expiry bounds are left alone when no sender's
    expiry is below any row's bound (the common case: a bound is a row's
    earliest timeout, older than any sent now), as ``_follow_bounds``."""
    for i in range(m):
        z[i] = noise.standard_normal()
    rotate = theta > 0
    if rotate:
        for i in range(m):
            a = noise.standard_normal() * theta
            a = a + 0.0    # (as numpy's ``a += 0.0``: a -0 made 0)
            c[i] = math.cos(a)
            s[i] = math.sin(a)
    n_tx = tx.shape[0]
    lowest = math.inf
    for q in range(n_tx):
        if rows[q, 0] < lowest:
            lowest = rows[q, 0]
    bounded = True
    for r in range(soonest.shape[0]):
        if soonest[r] > lowest:   # (a nan bound is never lowered: as ``<``)
            bounded = False
            break
    e = 0
    i = 0
    for q in range(n_tx):
        if q + AHEAD < n_tx:   # (a run's first and last lines: ~15 links)
            d2 = tx[q + AHEAD]
            lo = indptr[d2]
            hi = indptr[d2 + 1]
            for k2 in range(lo, hi, 8):
                prefetch(cache, k2)
            if hi > lo:
                prefetch(cache, hi - 1)
        d = tx[q]
        ex = rows[q, 0]
        for k in range(indptr[d], indptr[d + 1]):
            if ok[e]:
                link[i] = k
                via[i] = q
                slot[i] = cache[k]
                if not bounded:
                    row = j_all[k]
                    if ex < soonest[row]:
                        soonest[row] = ex
                i += 1
            e += 1
    width = rows.shape[1]
    line = width == 8 and vcol == 3   # (a 2-D table's record of 8 columns)
    n_miss = 0
    ci = 1.0
    si = 0.0
    for i in range(m):
        if i + LINE_AHEAD < m:
            at2 = slot[i + LINE_AHEAD]
            if at2 >= 0:
                prefetch_write(record, at2)
            prefetch(geometry, link[i + LINE_AHEAD])
        at = slot[i]
        if at < 0:   # not a known neighbour: admitted (or not) by numpy
            miss[n_miss] = i
            n_miss += 1
            continue
        q = via[i]
        if rotate:
            ci = c[i]
            si = s[i]
        x, y = measured_vector(geometry, link[i], z[i], ci, si, floor, rotate)
        if line:   # (one 64-byte line, written as straight code: ~5 % faster)
            r0 = rows[q, 0]
            r1 = rows[q, 1]
            r2 = rows[q, 2]
            r5 = rows[q, 5]
            r6 = rows[q, 6]
            r7 = rows[q, 7]
            record[at, 0] = r0
            record[at, 1] = r1
            record[at, 2] = r2
            record[at, 3] = x
            record[at, 4] = y
            record[at, 5] = r5
            record[at, 6] = r6
            record[at, 7] = r7
            continue
        for col in range(vcol):
            record[at, col] = rows[q, col]
        record[at, vcol] = x
        record[at, vcol + 1] = y
        for col in range(vcol + 2, width):
            record[at, col] = rows[q, col]
    return n_miss


def sender_rows_py(tx, expires, stamp, weight, blocks, valids, keys, out) -> None:
    """``NeighbourTable._records`` of senders ``tx`` read from the outbox:
    row ``q`` of ``out`` (zeroed first: spare columns stay zero) is sender
    ``tx[q]``'s expiry ``expires[q]``, its stamp and weight (``stamp``,
    ``weight`` over the swarm), then per export key ``k`` (``keys[k]``:
    first column, width, bit column, bit) the key's values ``blocks[k]``
    and its validity ``valids[k]`` as its bit of the bit column (powers of
    two summed: exact in any order, so numpy's bits). Plain Python,
    compiled by ``sender_rows``."""
    cols = out.shape[1]
    n_tx = tx.shape[0]
    for q in range(n_tx):
        r = tx[q]
        for col in range(cols):
            out[q, col] = 0.0
        out[q, 0] = expires[q]
        out[q, 1] = stamp[r]
        out[q, 2] = weight[r]
    for k in range(keys.shape[0]):   # (key by key: a tuple indexed once a key)
        block = blocks[k]
        valid = valids[k]
        c = keys[k, 0]
        w = keys[k, 1]
        bc = keys[k, 2]
        bit = float(1 << keys[k, 3])
        for q in range(n_tx):
            r = tx[q]
            for j in range(w):
                out[q, c + j] = block[r, j]
            if valid[r]:
                out[q, bc] += bit


# senders ahead whose link arrays ``store_links`` asks for, and messages
# ahead whose record lines and geometry (measured at 10^4 devices: 4 and 16
# within noise of 2-6 and 8-32)
AHEAD = 4
LINE_AHEAD = 16


def prefetch(a, i) -> None:
    """Ask for row ``i`` of ``a`` to be brought into the caches: nothing in
    Python; compiled, a prefetch instruction (``_prefetcher``)."""


def prefetch_write(a, i) -> None:
    """``prefetch`` of a row about to be written."""


def _prefetcher(write: bool):
    """A numba intrinsic issuing LLVM's prefetch of row ``i`` of an array
    (for reading or writing, kept in every cache level): a hint, never a
    change of any value; None if this numba cannot make one."""
    try:
        from llvmlite import ir
        from numba import types
        from numba.extending import intrinsic

        def hint(typingctx, arr, idx):
            def codegen(context, builder, signature, args):
                ary = context.make_array(signature.args[0])(context, builder, args[0])
                stride = builder.extract_value(ary.strides, 0)
                base = builder.ptrtoint(ary.data, ir.IntType(64))
                at = builder.add(base, builder.mul(args[1], stride))
                byte = ir.IntType(8).as_pointer()
                i32 = ir.IntType(32)
                fn = builder.module.declare_intrinsic(
                    "llvm.prefetch", [byte], ir.FunctionType(ir.VoidType(), [byte, i32, i32, i32]))
                builder.call(fn, [builder.inttoptr(at, byte), ir.Constant(i32, int(write)),
                                  ir.Constant(i32, 3), ir.Constant(i32, 1)])
                return context.get_dummy_value()

            return types.void(arr, idx), codegen

        hint.__name__ = "prefetch_write" if write else "prefetch"
        return intrinsic(hint)
    except Exception:   # (an API this numba does not have: no hint)
        return None


_COMPILED: dict = {}


def _compiled(fn):
    """``fn`` compiled (on first use, or loaded from numba's cache)."""
    hit = _COMPILED.get(fn.__name__)
    if hit is None:
        import types

        from numba import njit

        # the loop compiled against the compiled, inlined ``measured_vector``
        # and the prefetch hints (numba calls only compiled functions); the
        # plain ones stay for Python
        inner = _COMPILED.get("measured_vector")
        if inner is None:
            inner = _COMPILED["measured_vector"] = njit(inline="always", cache=True)(
                measured_vector)
        hints = {}
        for name, write in (("prefetch", False), ("prefetch_write", True)):
            if name not in _COMPILED:
                _COMPILED[name] = _prefetcher(write) or njit(inline="always")(
                    prefetch_write if write else prefetch)
            hints[name] = _COMPILED[name]
        loop = types.FunctionType(fn.__code__,
                                  dict(fn.__globals__, measured_vector=inner, **hints),
                                  fn.__name__, fn.__defaults__, fn.__closure__)
        hit = _COMPILED[fn.__name__] = njit(cache=True, nogil=True)(loop)
    return hit


def store_measured(*args) -> None:
    """``store_measured_py``, compiled."""
    _compiled(store_measured_py)(*args)


def store_links(*args) -> int:
    """``store_links_py``, compiled."""
    return _compiled(store_links_py)(*args)


def sender_rows(*args) -> None:
    """``sender_rows_py``, compiled."""
    _compiled(sender_rows_py)(*args)


def arrivals(*args) -> int:
    """``arrivals_py``, compiled."""
    return _compiled(arrivals_py)(*args)


__all__ = ["HAVE_NUMBA", "AUTO_MESSAGES", "may_compile", "use_compiled", "trig_agrees", "store_measured",
           "store_measured_py", "store_links", "store_links_py", "sender_rows", "sender_rows_py",
           "arrivals", "arrivals_py"]
