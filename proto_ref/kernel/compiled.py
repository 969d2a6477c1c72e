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
where numpy leaves it; for numpy's default PCG64 the generator's step is
made in the loop itself, ``_pcg64_draws``), in numpy's order: the
arrivals' draws, then every heard message's range draw, then their
bearing draws. The cosine and sine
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


def arrivals_py(gen, tx, indptr, packets, kmax, single, tx_loss, rx_loss, ok, txd, u,
                reach_last=True):
    """``radio.deliver`` of senders ``tx`` over their links ``indptr[d]`` to
    ``indptr[d + 1]`` of a static graph, drawn from ``gen`` in its order:
    per packet index, a transmit draw per sender (into ``txd``), a receive
    draw per link (into ``u``), then a reach draw per link (drawn, not
    read: only a probabilistic model, never compiled, reads it). ``ok[e]``:
    whether candidate link ``e`` (senders in turn, each one's links in
    order) got every packet of its message (``single``: every message has
    ``kmax`` packets, else ``packets[q]``). Without ``reach_last`` the last
    packet's reach draws, the loop's last, are not made: the caller moves
    the stream past them (``radio.skip``). Returns how many arrived. Plain
    Python, compiled by ``arrivals``."""
    n_tx = tx.shape[0]
    e = 0
    for q in range(n_tx):
        e += indptr[tx[q] + 1] - indptr[tx[q]]
    for k in range(kmax):
        fill_uniform(gen, txd, n_tx)
        fill_uniform(gen, u, e)
        i = 0
        for q in range(n_tx):
            d = tx[q]
            sent = True
            if tx_loss > 0:
                sent = txd[q] >= tx_loss
            # (single: every message has this packet)
            spare = (not single) and packets[q] <= k
            for _link in range(indptr[d], indptr[d + 1]):
                got = u[i] >= rx_loss
                got = (got and sent) or spare
                if k == 0:
                    ok[i] = got
                else:
                    ok[i] = ok[i] and got
                i += 1
        if reach_last or k < kmax - 1:
            advance(gen, e)   # the reach draws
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
    fill_normal(noise, z, m)
    rotate = theta > 0
    if rotate:
        fill_normal(noise, c, m)
        for i in range(m):
            a = c[i] * theta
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


def expiry_py(tx, period, b, rounds, lo, backoff, timeout, t, out) -> None:
    """``out[q]``: when sender ``tx[q]``'s entries from its message at
    ``t`` expire, as ``Kernel._expiry`` computes it term for term: the
    larger of ``timeout`` (NaN wins, as numpy's ``maximum``) and the gap,
    ``2 (R + 1)`` periods for a sender backing off (``backoff``: R its
    interval ``rounds[b[r] - lo]``, ``Backoff``'s table) or else four, then
    plus ``t``. Plain Python, compiled by ``expiry``."""
    for q in range(tx.shape[0]):
        r = tx[q]
        if backoff:
            gap = float(2 * (rounds[b[r] - lo] + 1)) * period[r]
        else:
            gap = period[r] * 4.0
        v = gap if (gap >= timeout or gap != gap) else timeout
        out[q] = v + t


def links_of_py(tx, indptr, packets, out) -> None:
    """``out``: the links of senders ``tx`` (``indptr[d]`` to ``indptr[d +
    1]``), the most and the fewest of their ``packets`` (1 where there are
    no senders, as numpy's ``max``/``min`` with ``initial=1`` of none).
    One pass, not five numpy calls and two temporaries an instant. Plain
    Python, compiled by ``links_of``."""
    e = 0
    most = 1
    fewest = 1
    if tx.shape[0]:
        most = packets[0]
        fewest = packets[0]
    for q in range(tx.shape[0]):
        d = tx[q]
        e += indptr[d + 1] - indptr[d]
        k = packets[q]
        if k > most:
            most = k
        if k < fewest:
            fewest = k
    out[0] = e
    out[1] = most if most > 1 else 1
    out[2] = fewest if fewest < 1 else 1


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
            # (the bit added times the validity, not under a branch: a
            # sender's validity is a coin to the predictor; adding +0 to
            # the column, a sum of powers of two from +0, leaves its bits)
            out[q, bc] += bit * valid[r]


# senders ahead whose link arrays ``store_links`` asks for, and messages
# ahead whose record lines and geometry (measured at 10^4 devices: 4 and 16
# within noise of 2-6 and 8-32)
AHEAD = 4
LINE_AHEAD = 16


def fill_normal(gen, out, n) -> None:
    """``out[:n]``: ``n`` standard normal draws of ``gen`` in turn (numpy
    fills an array as it draws one at a time). Plain Python; compiled, a
    loop of ``gen``'s draws, or for a PCG64 generator the same draws with
    its step made in the loop (``_pcg64_draws``)."""
    out[:n] = gen.standard_normal(n)


def fill_uniform(gen, out, n) -> None:
    """``out[:n]``: ``n`` uniform draws of ``gen`` in turn (``random``),
    compiled as ``fill_normal``."""
    out[:n] = gen.random(n)


def advance(gen, n) -> None:
    """``n`` uniform draws of ``gen`` made and not kept, compiled as ``fill_normal``."""
    gen.random(n)


def _generic_draws():
    """``fill_normal``, ``fill_uniform``, ``advance`` compiled as loops of
    the generator's own draws (numba's Generator methods: numpy's
    algorithms through the bit generator's functions)."""
    from numba import njit

    @njit(inline="always")
    def fill_normal_loop(gen, out, n):
        for i in range(n):
            out[i] = gen.standard_normal()

    @njit(inline="always")
    def fill_uniform_loop(gen, out, n):
        for i in range(n):
            out[i] = gen.random()

    @njit(inline="always")
    def advance_loop(gen, n):
        for _ in range(n):
            gen.random()

    return fill_normal_loop, fill_uniform_loop, advance_loop


# numpy's PCG64: the 128-bit multiplier of its linear congruential step
_PCG64_MULT = 0x2360ED051FC65DA44385DF649FCCF645
_PCG: list = []


def is_pcg64(gen) -> bool:
    """Whether ``gen`` draws from numpy's PCG64 laid out as this module's
    inlined step reads it (its state and increment as native 128-bit
    integers, low word first: checked once against a generator's state)."""
    import numpy as np

    if type(getattr(gen, "bit_generator", None)) is not np.random.PCG64:
        return False
    if not _PCG:
        import ctypes

        g = np.random.PCG64(12345)
        g.random_raw(3)
        words = ctypes.cast(ctypes.cast(g.ctypes.state_address, ctypes.POINTER(ctypes.c_void_p))[0],
                            ctypes.POINTER(ctypes.c_uint64))
        st = g.state["state"]
        low = 2**64 - 1
        want = [st["state"] & low, st["state"] >> 64, st["inc"] & low, st["inc"] >> 64]
        _PCG.append([words[k] for k in range(4)] == want)
    return _PCG[0]


def _pcg64_draws():
    """``fill_normal``, ``fill_uniform``, ``advance`` compiled for a PCG64
    generator: its state read once, stepped in registers (state = state x
    multiplier + increment, mod 2^128; output XSL-RR) and written back, not
    a call through its function pointer per draw, whose state goes through
    memory (a normal ~4 -> ~2 ns). numpy's algorithms on numpy's bits (a
    standard normal by numpy's ziggurat, as numba translates it, over its
    tables; a uniform as the output's 53 high bits), so the same values and
    the stream left where numpy leaves it (tests compare them). None if
    this numba cannot build them."""
    try:
        import numpy as np
        from llvmlite import ir
        from numba import njit, types
        from numba.core import cgutils
        from numba.extending import intrinsic
        from numba.np.random._constants import (fi_double, ki_double, wi_double,
                                                ziggurat_nor_inv_r, ziggurat_nor_r)
    except Exception:   # (an API this numba does not have)
        return None
    i64, i128 = ir.IntType(64), ir.IntType(128)
    u64 = types.uint64

    def words(context, builder, gentype, gen):
        """The generator's PCG64 state words (state low, high, increment low,
        high); ``gen`` a Generator, or the address of its bit generator's
        state as an integer (``_draws_of``)."""
        if isinstance(gentype, types.Integer):
            state = gen
        else:
            g = cgutils.create_struct_proxy(gentype)(context, builder, value=gen)
            state = cgutils.create_struct_proxy(
                types.NumPyRandomBitGeneratorType("bit_generator"))(
                context, builder, value=g.bit_generator).state
        # (the bit generator's state begins with a pointer to the 128-bit words)
        return builder.load(builder.inttoptr(state, i64.as_pointer().as_pointer()))

    @intrinsic
    def pcg_load(typingctx, gen):
        def codegen(context, builder, signature, args):
            w = words(context, builder, signature.args[0], args[0])
            vals = [builder.load(builder.gep(w, [ir.Constant(i64, k)])) for k in range(4)]
            return context.make_tuple(builder, signature.return_type, vals)

        return types.UniTuple(u64, 4)(gen), codegen

    @intrinsic
    def pcg_store(typingctx, gen, lo, hi):
        def codegen(context, builder, signature, args):
            w = words(context, builder, signature.args[0], args[0])
            builder.store(args[1], builder.gep(w, [ir.Constant(i64, 0)]))
            builder.store(args[2], builder.gep(w, [ir.Constant(i64, 1)]))
            return context.get_dummy_value()

        return types.void(gen, lo, hi), codegen

    @intrinsic
    def pcg_step(typingctx, lo, hi, ilo, ihi):
        def codegen(context, builder, signature, args):
            def wide(a, b):
                return builder.or_(builder.zext(a, i128),
                                   builder.shl(builder.zext(b, i128), ir.Constant(i128, 64)))

            new = builder.add(builder.mul(wide(args[0], args[1]), ir.Constant(i128, _PCG64_MULT)),
                              wide(args[2], args[3]))
            nlo = builder.trunc(new, i64)
            nhi = builder.trunc(builder.lshr(new, ir.Constant(i128, 64)), i64)
            return context.make_tuple(builder, signature.return_type, [nlo, nhi])

        return types.UniTuple(u64, 2)(u64, u64, u64, u64), codegen

    @intrinsic
    def pcg_out(typingctx, lo, hi):
        def codegen(context, builder, signature, args):
            x = builder.xor(args[1], args[0])
            rot = builder.lshr(args[1], ir.Constant(i64, 58))
            back = builder.and_(builder.sub(ir.Constant(i64, 0), rot), ir.Constant(i64, 63))
            return builder.or_(builder.lshr(x, rot), builder.shl(x, back))

        return u64(u64, u64), codegen

    @njit(inline="always")
    def pcg_next(lo, hi, ilo, ihi):
        lo, hi = pcg_step(lo, hi, ilo, ihi)
        return lo, hi, pcg_out(lo, hi)

    @njit(inline="always")
    def normal(lo, hi, ilo, ihi):
        # (numba's translation of numpy's random_standard_normal, term for
        # term, each next_uint64 a step here; returns the draw and the state)
        while 1:
            lo, hi, r = pcg_next(lo, hi, ilo, ihi)
            idx = r & 0xff
            r >>= 8
            sign = r & 0x1
            rabs = (r >> 1) & 0x000fffffffffffff
            x = rabs * wi_double[idx]
            if (sign & 0x1):
                x = -x
            if rabs < ki_double[idx]:
                return x, lo, hi
            if idx == 0:
                while 1:
                    lo, hi, r1 = pcg_next(lo, hi, ilo, ihi)
                    xx = -ziggurat_nor_inv_r * np.log1p(-((r1 >> 11) * (1.0 / 9007199254740992.0)))
                    lo, hi, r2 = pcg_next(lo, hi, ilo, ihi)
                    yy = -np.log1p(-((r2 >> 11) * (1.0 / 9007199254740992.0)))
                    if (yy + yy > xx * xx):
                        if ((rabs >> 8) & 0x1):
                            return -(ziggurat_nor_r + xx), lo, hi
                        else:
                            return ziggurat_nor_r + xx, lo, hi
            else:
                lo, hi, r3 = pcg_next(lo, hi, ilo, ihi)
                if (((fi_double[idx - 1] - fi_double[idx]) *
                        ((r3 >> 11) * (1.0 / 9007199254740992.0)) + fi_double[idx]) <
                        np.exp(-0.5 * x * x)):
                    return x, lo, hi

    @njit(inline="always")
    def fill_normal_pcg(gen, out, n):
        lo, hi, ilo, ihi = pcg_load(gen)
        for i in range(n):
            x, lo, hi = normal(lo, hi, ilo, ihi)
            out[i] = x
        pcg_store(gen, lo, hi)

    @njit(inline="always")
    def fill_uniform_pcg(gen, out, n):
        lo, hi, ilo, ihi = pcg_load(gen)
        for i in range(n):
            lo, hi, r = pcg_next(lo, hi, ilo, ihi)
            out[i] = (r >> np.uint64(11)) * (1.0 / 9007199254740992.0)
        pcg_store(gen, lo, hi)

    @njit(inline="always")
    def advance_pcg(gen, n):
        lo, hi, ilo, ihi = pcg_load(gen)
        for _ in range(n):
            lo, hi, r = pcg_next(lo, hi, ilo, ihi)
        pcg_store(gen, lo, hi)

    return fill_normal_pcg, fill_uniform_pcg, advance_pcg


def prefetch(a, i) -> None:
    """Ask for row ``i`` of ``a`` to be brought into the caches: nothing in
    Python; compiled, a prefetch instruction (``_prefetcher``)."""


def prefetch_write(a, i) -> None:
    """``prefetch`` of a row about to be written."""


# how near the core a read hint brings its line (LLVM's locality: 3 every
# cache level, x86 ``prefetcht0``; 1 the outer levels, ``prefetcht2``). A
# hint into the first level holds one of its dozen or so line-fill buffers
# until the line arrives, so at most that many of a loop's scattered lines
# are in flight; into the second level the hints queue there, several
# dozen deep. Measured on 10^4 SwarmBot runs (bench/kernel_loops.py, seven
# alternated passes, every loop's hints at once): store_links 52-84 ns a
# heard message against 66-95 at 3, join_runs 33-52 ns an edge against
# 47-57, the run's CPU 0.93-1.22 s against 1.00-1.30 (locality 2 between).
# A write hint is ``prefetchw`` (into the first level, owned) where the
# processor has it, whatever the locality.
READ_LOCALITY = 1


def _prefetcher(write: bool):
    """A numba intrinsic issuing LLVM's prefetch of row ``i`` of an array
    (for reading, into the outer caches, ``READ_LOCALITY``; or for writing):
    a hint, never a change of any value; None if this numba cannot make one
    (``vm.backends.hints``, whose hints the VM's kernels take too)."""
    from ..vm.backends.hints import prefetcher

    return prefetcher(write, 3 if write else READ_LOCALITY)


_COMPILED: dict = {}


def _compiled(fn, pcg: bool = False):
    """``fn`` compiled (on first use, or loaded from numba's cache); with
    ``pcg``, its draws (``normal``, ``uniform``) those of a PCG64 generator
    inlined (``_pcg64_draws``; a loop compiled apart, under its own name)."""
    name = fn.__name__ + ("_pcg64" if pcg else "")
    hit = _COMPILED.get(name)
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
        for hint, write in (("prefetch", False), ("prefetch_write", True)):
            if hint not in _COMPILED:
                _COMPILED[hint] = _prefetcher(write) or njit(inline="always")(
                    prefetch_write if write else prefetch)
            hints[hint] = _COMPILED[hint]
        kind = "pcg64_draws" if pcg else "generic_draws"
        if kind not in _COMPILED:
            _COMPILED[kind] = _pcg64_draws() if pcg else _generic_draws()
        draws = dict(zip(("fill_normal", "fill_uniform", "advance"), _COMPILED[kind]))
        loop = types.FunctionType(fn.__code__,
                                  dict(fn.__globals__, measured_vector=inner, **hints, **draws),
                                  name, fn.__defaults__, fn.__closure__)
        loop.__qualname__ = name   # (numba's cache is by name: one file per loop)
        hit = _COMPILED[name] = njit(cache=True, nogil=True)(loop)
    return hit


def _inline_draws(gen) -> bool:
    """Whether a loop drawing from ``gen`` is the one with PCG64's draws inlined."""
    if not is_pcg64(gen):
        return False
    if "pcg64_draws" not in _COMPILED:
        _COMPILED["pcg64_draws"] = _pcg64_draws()
    return _COMPILED["pcg64_draws"] is not None


# generator -> (generator, its PCG64 state's address): held, so the address
# stays its (a few kernels' generators; emptied when full)
_STATES: dict = {}


def _draws_of(gen) -> tuple:
    """(what a loop drawing from ``gen`` is given for it, whether PCG64's
    draws are inlined): for an inlined PCG64, the address of its state as
    an integer, not the Generator, whose unboxing on every call (its ctypes
    interface read, three function pointers cast) costs a call ~7 us, of
    the loop's ~60-100 us at 10^4 devices; the same draws either way."""
    hit = _STATES.get(id(gen))
    if hit is not None and hit[0] is gen:
        return hit[1], True
    if not _inline_draws(gen):
        return gen, False
    if len(_STATES) >= 16:
        _STATES.clear()
    addr = int(gen.bit_generator.ctypes.state.value)
    _STATES[id(gen)] = (gen, addr)
    return addr, True


def store_measured(*args) -> None:
    """``store_measured_py``, compiled."""
    _compiled(store_measured_py)(*args)


def store_links(gen, *args) -> int:
    """``store_links_py``, compiled."""
    g, pcg = _draws_of(gen)
    return _compiled(store_links_py, pcg)(g, *args)


def sender_rows(*args) -> None:
    """``sender_rows_py``, compiled."""
    _compiled(sender_rows_py)(*args)


def expiry(*args) -> None:
    """``expiry_py``, compiled."""
    _compiled(expiry_py)(*args)


def links_of(*args) -> None:
    """``links_of_py``, compiled."""
    _compiled(links_of_py)(*args)


def arrivals(gen, *args) -> int:
    """``arrivals_py``, compiled."""
    g, pcg = _draws_of(gen)
    return _compiled(arrivals_py, pcg)(g, *args)


__all__ = ["HAVE_NUMBA", "AUTO_MESSAGES", "may_compile", "use_compiled", "trig_agrees", "store_measured",
           "store_measured_py", "store_links", "store_links_py", "sender_rows", "sender_rows_py",
           "links_of", "links_of_py", "expiry", "expiry_py",
           "arrivals", "arrivals_py"]
