"""Delivery's compiled store (kernel/compiled.py) against the numpy path: the
same record bits, expiry bounds and random stream; the Python loop numba
compiles runs here without numba too."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from proto_ref.kernel import compiled, radio
from proto_ref.kernel.neighbourhood import LinkMeasures, Localiser, NeighbourTable

from .fakes import python_loops

N = 30


def _links(rng):
    """A static link graph: every ordered pair of distinct devices within
    range, as (sender, receiver, true vector) of each link id."""
    pos = rng.uniform(0.0, 3.0, (N, 2))
    d = pos[:, None, :] - pos[None, :, :]
    s, r = np.nonzero((np.einsum("ijk,ijk->ij", d, d) <= 1.0) & ~np.eye(N, dtype=bool))
    return s, r, pos[s] - pos[r]


def _run(compiled_store, bearing, capacity=32, seed=3):
    """Three instants of messages into a fresh table (the first admits
    some links, the second refreshes known neighbours and admits new ones
    as capacity allows, the third only refreshes); (record, senders,
    soonest, the generator's next draw)."""
    rng = np.random.default_rng(seed)
    send, recv, true = _links(rng)
    token = object()
    loc_model = SimpleNamespace(coordinates="relative", range_error=0.02,
                                bearing_error_deg=bearing, error_at_range=0.5)
    draws = np.random.default_rng(seed + 1)
    loc = Localiser(loc_model, 1.0, draws)
    table = NeighbourTable(N, capacity, 2)
    first = rng.random(len(send)) > 0.4
    for t in (0.0, 1.0, 2.0):
        heard = np.flatnonzero(first if t == 0 else rng.random(len(send)) > 0.2)
        if t == 2.0:   # known neighbours only
            known = table.lookup(recv[heard], send[heard], (token, heard, len(send))) >= 0
            heard = heard[known]
        tx = np.unique(send[heard])
        via = np.searchsorted(tx, send[heard])
        ids = heard.astype(np.int64)
        m = len(heard)
        vec = LinkMeasures(loc, lambda h=heard: true[h], m, (token, ids, lambda: true))
        payload = {"x": (rng.normal(size=(len(tx), 2)), rng.random(len(tx)) > 0.3),
                   "y": (np.zeros((len(tx), 0)), rng.random(len(tx)) > 0.5)}
        table.receive(recv[heard], send[heard], t, np.full(len(tx), t - 0.5),
                      t + rng.uniform(2.0, 4.0, len(tx)), vec, rng.random(len(tx)), payload,
                      links=(token, ids, len(send)), via=via, compiled=compiled_store)
    return table.record.copy(), table.sender.copy(), table.soonest.copy(), draws.random()


def _same(a, b):
    for x, y in zip(a, b):
        assert np.array_equal(np.asarray(x).view(np.int64), np.asarray(y).view(np.int64))


@pytest.mark.parametrize("bearing,capacity", [(2.0, 32), (0.0, 32), (2.0, 3)])
def test_python_loop_stores_the_numpy_bits(monkeypatch, bearing, capacity):
    """The loop numba compiles, run as Python: the numpy path's bits."""
    calls = []

    def loop(*args):
        calls.append(int((args[1] < 0).sum()))
        compiled.store_measured_py(*args)

    monkeypatch.setattr(compiled, "store_measured", loop)
    _same(_run(True, bearing, capacity), _run(False, bearing, capacity))
    assert len(calls) == 3 and calls[1] > 0 and calls[2] == 0   # new ones, then none


@pytest.mark.skipif(not compiled.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("bearing,capacity", [(2.0, 32), (0.0, 32), (2.0, 3)])
def test_compiled_loop_stores_the_numpy_bits(bearing, capacity):
    _same(_run(True, bearing, capacity), _run(False, bearing, capacity))


def test_the_loop_follows_the_backend():
    """numba always, auto on large instants, the numpy backends never; and
    never without numba."""
    big = compiled.AUTO_MESSAGES
    assert compiled.use_compiled("numba", 1) == compiled.HAVE_NUMBA
    assert compiled.use_compiled("auto", big) == compiled.HAVE_NUMBA
    assert not compiled.use_compiled("auto", big - 1)
    assert not compiled.use_compiled("fused", big) and not compiled.use_compiled(None, big)
    assert compiled.may_compile("auto") == compiled.HAVE_NUMBA
    assert not compiled.may_compile("fused") and not compiled.may_compile("interp")


def _swarmbot(variant=None):
    """SwarmBot, or a variant: no bearing error ("range"), a transmit loss
    and two-packet messages ("tx")."""
    from dataclasses import replace

    from proto_ref.platforms.platform import load_platform

    p = load_platform("swarmbot")
    if variant == "range":
        return replace(p, localisation=replace(p.localisation, bearing_error_deg=0.0))
    if variant == "tx":
        return replace(p, comm=replace(p.comm, tx_loss=0.1, packet_bytes=12))
    return p


def _swarm(backend, rounds=8, faults=False, platform=None):
    """A SwarmBot run (noise, loss, tables; with faults: kills, a move and
    newcomers, so the link graph changes and slots are searched again):
    (each round's value, the message counts)."""
    from .media import faulted_swarm

    kernel, trace = faulted_swarm(_swarmbot(platform), backend, rounds, faults)
    return [np.asarray(r.value) for r in trace.rounds], dict(kernel.stats)


def _same_runs(a, b):
    assert a[1] == b[1]
    assert len(a[0]) == len(b[0])
    for x, y in zip(a[0], b[0]):
        assert np.array_equal(x, y, equal_nan=True)


@pytest.mark.parametrize("faults,platform", [(False, None), (True, None), (False, "range"),
                                             (False, "tx")])
def test_swarmbot_run_is_the_same_with_the_python_loops(monkeypatch, faults, platform):
    """The loops as Python, forced on (as without numba): a whole run's
    rounds and counts are the numpy path's, bit for bit; the loops stored
    messages and found new ones to hand back."""
    from proto_ref.kernel import kernel as K

    plain = _swarm("fused", faults=faults, platform=platform)
    misses = []

    def links(*args):
        n = compiled.store_links_py(*args)
        misses.append(n)
        return n

    monkeypatch.setattr(K, "use_compiled", lambda backend, m: True)
    monkeypatch.setattr(compiled, "may_compile", lambda backend: True)
    python_loops(monkeypatch)
    monkeypatch.setattr(compiled, "store_links", links)
    looped = _swarm("fused", faults=faults, platform=platform)
    _same_runs(plain, looped)
    assert misses and max(misses) > 0 and min(misses) == 0


@pytest.mark.skipif(not compiled.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("faults,platform", [(False, None), (True, None), (False, "range"),
                                             (False, "tx")])
def test_swarmbot_run_is_the_same_with_the_compiled_loops(faults, platform):
    """Under the numba backend the compiled loops store the messages and
    the run is the fused backend's, bit for bit."""
    calls = []
    real = compiled.store_links

    def counted(*args):
        calls.append(1)
        return real(*args)

    plain = _swarm("fused", faults=faults, platform=platform)
    try:
        compiled.store_links = counted
        jit = _swarm("numba", faults=faults, platform=platform)
    finally:
        compiled.store_links = real
    assert calls, "the loop was not used"
    _same_runs(plain, jit)


def test_link_geometry_is_the_same_by_blocks():
    """A graph's geometry computed a block of links at a time is the whole
    computation's, bit for bit (zero vectors included)."""
    v = np.random.default_rng(7).normal(size=(1000, 2))
    v[[3, 500]] = 0.0
    loc = Localiser(SimpleNamespace(coordinates="relative", range_error=0.02,
                                    bearing_error_deg=2.0, error_at_range=0.5),
                    1.0, np.random.default_rng(0))
    whole = loc._geometry_of(v, block=len(v))
    _same([whole], [loc._geometry_of(v, block=77)])
    assert np.array_equal(whole[3], [0.0, 0.0, 0.0, 0.0])


def test_link_geometry_is_the_masked_division():
    """The geometry's unit vectors (every link divided, the ones of no
    length or NaN length zeroed after) are those of a division masked to
    the links of positive length, bit for bit: zero, NaN, infinite and
    subnormal vectors, -0 coordinates."""
    rng = np.random.default_rng(8)
    v = rng.normal(size=(400, 2))
    v[:8] = [[0.0, 0.0], [-0.0, 0.0], [np.nan, 1.0], [np.inf, 0.0], [5e-324, 0.0],
             [1e-300, -1e-300], [-0.0, 3.0], [np.inf, np.inf]]
    l = SimpleNamespace(coordinates="relative", range_error=0.02, bearing_error_deg=2.0,
                        error_at_range=0.5)
    loc = Localiser(l, 1.0, np.random.default_rng(0))
    with np.errstate(invalid="ignore", over="ignore"):
        got = loc._geometry_of(v)
        r = np.sqrt(np.einsum("ij,ij->i", v, v))
        want = np.zeros((len(v), 4))
        want[:, 0] = r
        want[:, 1] = l.range_error * r / l.error_at_range
        np.divide(v, r[:, None], out=want[:, 2:], where=r[:, None] > 0)
    _same([got], [want])


@pytest.mark.parametrize("bearing", [2.0, 0.0])
def test_vectors_are_the_same_by_blocks(monkeypatch, bearing):
    """Messages' vectors computed a block at a time are the whole
    computation's, bit for bit (and a subset's are those of its messages)."""
    from proto_ref.kernel import neighbourhood

    rng = np.random.default_rng(11)
    v = rng.normal(size=(300, 2))
    loc = Localiser(SimpleNamespace(coordinates="relative", range_error=0.02,
                                    bearing_error_deg=bearing, error_at_range=0.5),
                    1.0, np.random.default_rng(0))
    token = object()
    ids = rng.integers(0, len(v), 1000)
    plan = loc.link_draws(len(ids), (token, ids, lambda: v))

    def fresh():
        geometry, i, z, c, s, floor = plan
        return (geometry, i, z.copy(), None if c is None else c.copy(),
                None if s is None else s.copy(), floor)

    whole = loc.vectors(fresh())
    part = loc.vectors(fresh(), sub=np.arange(100, 400))
    monkeypatch.setattr(neighbourhood, "VECTOR_BLOCK", 64)
    _same([whole, part], [loc.vectors(fresh()), loc.vectors(fresh(), sub=np.arange(100, 400))])
    _same([part], [whole[100:400]])


def _arrivals_case(seed, tx_loss, rx_loss, mixed):
    """Senders over a random CSR link graph, their packets (all alike, or
    ``mixed``) and a fresh generator."""
    rng = np.random.default_rng(seed)
    n = 40
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(rng.integers(0, 6, n), out=indptr[1:])
    tx = np.sort(rng.choice(n, 25, replace=False)).astype(np.int64)
    packets = rng.integers(1, 4, len(tx)) if mixed else np.full(len(tx), 2)
    comm = SimpleNamespace(tx_loss=tx_loss, rx_loss=rx_loss, model="line-of-sight")
    return tx, indptr, packets, comm


@pytest.mark.parametrize("tx_loss,rx_loss,mixed", [(0.0, 0.05, False), (0.3, 0.2, True),
                                                   (0.2, 0.0, False), (0.0, 0.5, True)])
@pytest.mark.parametrize("jit", [False, True])
def test_arrivals_are_radio_deliver(tx_loss, rx_loss, mixed, jit):
    """The compiled arrivals (and the Python loop numba compiles) give
    ``radio.deliver``'s mask and leave the generator where it leaves it."""
    from proto_ref.kernel.radio import deliver

    if jit and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    tx, indptr, packets, comm = _arrivals_case(5, tx_loss, rx_loss, mixed)
    lens = indptr[tx + 1] - indptr[tx]
    q = np.repeat(np.arange(len(tx)), lens)
    graph = SimpleNamespace(reach_probability=lambda d: 1.0)
    a, b = np.random.default_rng(9), np.random.default_rng(9)
    want = deliver(graph, comm, tx, q, None, packets, a)
    kmax = int(packets.max())
    ok = np.ones(len(q) + 7, dtype=bool)          # (a kept buffer, longer than needed)
    txd = np.empty(len(tx) + 3)
    run = compiled.arrivals if jit else compiled.arrivals_py
    u = np.empty(len(q) + 5)
    m = run(b, tx, indptr, packets, kmax, bool(packets.min() >= kmax), tx_loss, rx_loss, ok, txd,
            u)
    assert m == int(want.sum()) and np.array_equal(ok[:len(q)], want)
    assert 0 < m < len(q)
    assert a.random() == b.random()


@pytest.mark.parametrize("mixed", [False, True])
@pytest.mark.parametrize("jit", [False, True])
def test_arrivals_skipping_the_last_reach_draws(mixed, jit):
    """The arrivals without their last reach draws, the stream then jumped
    over them (``radio.skip``), give the same mask and leave the generator
    in the same state as the arrivals that draw them."""
    if jit and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    tx, indptr, packets, _comm = _arrivals_case(7, 0.2, 0.3, mixed)
    links = int((indptr[tx + 1] - indptr[tx]).sum())
    kmax = int(packets.max())
    single = bool(packets.min() >= kmax)
    run = compiled.arrivals if jit else compiled.arrivals_py
    got = []
    for reach_last in (True, False):
        gen = np.random.default_rng(3)
        assert radio.can_skip(gen)
        ok, txd = np.zeros(links, dtype=bool), np.empty(len(tx))
        m = run(gen, tx, indptr, packets, kmax, single, 0.2, 0.3, ok, txd, np.empty(links),
                reach_last)
        if not reach_last:
            radio.skip(gen, links)
        got.append((m, ok, gen.bit_generator.state))
    assert got[0][0] == got[1][0] and np.array_equal(got[0][1], got[1][1])
    assert got[0][2] == got[1][2]


def test_only_a_pcg64_without_a_buffered_half_is_skipped():
    """A generator whose jump would not be its draws' is drawn from."""
    gen = np.random.default_rng(0)
    assert radio.can_skip(gen)
    gen.integers(0, 10, dtype=np.int32)   # (a 32-bit draw: its other half kept)
    assert not radio.can_skip(gen)
    assert not radio.can_skip(np.random.Generator(np.random.Philox(0)))
    assert not radio.can_skip(np.random.RandomState(0))
    # (the flag read in place, as the state dictionary has it)
    for bits in (np.random.PCG64, np.random.PCG64DXSM):
        gen = np.random.Generator(bits(2))
        for _ in range(5):
            assert radio.can_skip(gen) == (not gen.bit_generator.state["has_uint32"])
            gen.integers(0, 10, dtype=np.int32)
        assert radio._half_flag(gen.bit_generator) is not None


@pytest.mark.parametrize("jit", [False, True])
def test_links_of_is_numpys_count(jit):
    """The senders' links and their packets' most and fewest (at least and
    at most one, as numpy's ``initial=1``), compiled and as Python."""
    if jit and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    run = compiled.links_of if jit else compiled.links_of_py
    tx, indptr, packets, _comm = _arrivals_case(9, 0.2, 0.3, True)
    for sel, pk in ((tx, packets), (tx[:0], packets[:0]), (tx[:3], np.zeros(3, np.int64)),
                    (tx, np.full(len(tx), 2))):
        out = np.empty(3, dtype=np.int64)
        run(sel, indptr, pk, out)
        want = (int(indptr[sel + 1].sum() - indptr[sel].sum()), int(pk.max(initial=1)),
                int(pk.min(initial=1)))
        assert tuple(int(x) for x in out) == want


@pytest.mark.skipif(not compiled.HAVE_NUMBA, reason="numba not installed")
def test_compiled_draws_are_numpys():
    """numba's Generator methods draw numpy's values from the same stream
    (enough normals to take the ziggurat's rare branches), and the cosine
    and sine compiled are numpy's, bit for bit."""
    from numba import njit

    @njit
    def draw(gen, out, theta, c, s):
        for i in range(out.shape[0]):
            out[i] = gen.standard_normal()
        for i in range(out.shape[0]):
            a = gen.standard_normal() * theta
            a = a + 0.0
            c[i] = math.cos(a)
            s[i] = math.sin(a)
        return gen.random()

    m = 200_000
    a, b = np.random.default_rng(21), np.random.default_rng(21)
    z, c, s = np.empty(m), np.empty(m), np.empty(m)
    theta = math.radians(2.0)
    last = draw(b, z, theta, c, s)
    want = a.standard_normal(m)
    ang = a.standard_normal(m)
    ang *= theta
    ang += 0.0
    _same([z, c, s], [want, np.cos(ang), np.sin(ang)])
    assert last == a.random()


@pytest.mark.parametrize("bearing,capacity", [(2.0, 32), (0.0, 3)])
def test_numpy_store_is_the_same_by_blocks(monkeypatch, bearing, capacity):
    """Known neighbours' messages stored a block at a time (blocks of
    several sizes, one not dividing the instant) leave the table, the
    bounds and the stream as one block does."""
    from proto_ref.kernel import neighbourhood

    whole = _run(False, bearing, capacity)
    for block in (1, 7, 64):
        monkeypatch.setattr(neighbourhood, "STORE_BLOCK", block)
        _same(_run(False, bearing, capacity), whole)


@pytest.mark.parametrize("faults,platform", [(False, None), (True, None), (False, "tx")])
def test_swarmbot_run_is_the_same_by_the_numpy_static_path(monkeypatch, faults, platform):
    """The numpy path of a static ranging swarm (``Kernel._deliver_static``:
    the heard links' slots looked up first, all-known instants stored at
    once) against the general one it stands for: the same run, bit for
    bit; it stored instants itself and handed some (new neighbours) on."""
    from proto_ref.kernel import kernel as K

    real = K.Kernel._deliver_static
    monkeypatch.setattr(K.Kernel, "_deliver_static", lambda self, *args: False)
    general = _swarm("fused", faults=faults, platform=platform)
    calls = {"static": 0, "handed": 0}
    receive = K.Kernel._receive

    def static(self, *args):
        calls["static"] += 1
        return real(self, *args)

    def handed_on(self, *args):
        calls["handed"] += 1
        return receive(self, *args)

    monkeypatch.setattr(K.Kernel, "_deliver_static", static)
    monkeypatch.setattr(K.Kernel, "_receive", handed_on)
    _same_runs(general, _swarm("fused", faults=faults, platform=platform))
    assert calls["static"] > calls["handed"] > 0


def test_huge_page_arrays_are_zeroed_aligned_and_their_own():
    """A large table's arrays on huge pages: zero, 64-byte (here 2 MiB)
    aligned rows, writable, and each its own memory."""
    from proto_ref.kernel import neighbourhood

    a = neighbourhood._aligned((70_000, 8))
    b = neighbourhood._aligned((70_000, 8))
    assert a.shape == (70_000, 8) and a.dtype == np.float64 and a.flags.c_contiguous
    assert a.ctypes.data % 64 == 0 and not a.any()
    a[-1, -1] = 1.0
    assert b[-1, -1] == 0.0 and not np.shares_memory(a, b)


@pytest.mark.parametrize("backend", ["fused", "numba"])
def test_swarmbot_run_is_the_same_on_huge_pages(monkeypatch, backend):
    """Every table and geometry array on huge pages (even a small swarm's,
    through growing and widening rows): the same run, bit for bit."""
    from proto_ref.kernel import neighbourhood

    if backend == "numba" and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    plain = _swarm(backend, faults=True)
    monkeypatch.setattr(neighbourhood, "HUGE_BYTES", 0)
    _same_runs(plain, _swarm(backend, faults=True))


def test_numpy_trigonometry_is_the_c_librarys_here():
    """The compiled bearing draws call the C library's cosine and sine;
    the check that numpy's are the same holds on this machine (else the
    kernel would deliver by numpy, as below) and is asked once."""
    assert compiled.trig_agrees() is True
    assert compiled._TRIG == [True]


def test_trigonometry_unlike_numpys_keeps_delivery_in_numpy(monkeypatch):
    """Where numpy's cosine or sine are not the C library's, the compiled
    delivery is declined before anything is drawn, and the run is the
    numpy path's."""
    from proto_ref.kernel import kernel as K

    plain = _swarm("fused", faults=False, platform=None)
    used = []
    monkeypatch.setattr(K, "use_compiled", lambda backend, m: True)
    monkeypatch.setattr(compiled, "may_compile", lambda backend: True)
    monkeypatch.setattr(compiled, "_TRIG", [False])
    monkeypatch.setattr(compiled, "store_links", lambda *a: used.append(1))
    monkeypatch.setattr(compiled, "arrivals", lambda *a: used.append(1))
    monkeypatch.setattr(compiled, "store_measured", compiled.store_measured_py)
    declined = _swarm("fused", faults=False, platform=None)
    assert not used
    _same_runs(plain, declined)


def _store_links_case(seed, heard, known, bearing, early, width=8):
    """A random static graph's broadcast for ``store_links``: senders,
    links, their arrivals (a share ``heard`` of the candidates), a link
    cache with a share ``known`` of the links in slots, a table's records
    and bounds (``early``: some rows' bounds above every expiry sent)."""
    rng = np.random.default_rng(seed)
    n = 40
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(rng.integers(0, 7, n), out=indptr[1:])
    size = int(indptr[-1])
    j_all = rng.integers(0, n, size).astype(np.int64)
    tx = np.sort(rng.choice(n, 25, replace=False)).astype(np.int64)
    lens = indptr[tx + 1] - indptr[tx]
    ok = np.zeros(int(lens.sum()) + 5, dtype=bool)   # (a kept buffer, longer than needed)
    ok[:int(lens.sum())] = rng.random(int(lens.sum())) < heard
    slots = rng.permutation(n * 4)[:size]
    cache = np.where(rng.random(size) < known, slots, -1).astype(np.int64)
    record = rng.normal(size=(n * 4, width))
    rows = rng.normal(size=(len(tx), width))
    rows[:, 0] = rng.uniform(5.0, 6.0, len(tx))
    soonest = rng.uniform(1.0, 2.0, n)
    if early:
        soonest[::3] = np.inf
    geometry = np.column_stack([rng.uniform(0.1, 1.0, size), rng.uniform(0.0, 0.05, size),
                                rng.normal(size=(size, 2))])
    return (int(ok.sum()), tx, indptr, j_all, ok, cache, record, rows, soonest, geometry,
            math.radians(bearing), 0.01, 3)


def _store_links_reference(noise, m, tx, indptr, j_all, ok, cache, record, rows, soonest,
                           geometry, theta, floor, vcol):
    """What ``store_links`` does, as one plain pass: every range draw,
    then per heard message its bearing draw, bound and record; the misses'
    (message, sender row, link, cosine, sine)."""
    z = [noise.standard_normal() for _ in range(m)]
    i, e, miss = 0, 0, []
    for q, d in enumerate(tx):
        for k in range(indptr[d], indptr[d + 1]):
            e += 1
            if not ok[e - 1]:
                continue
            c, s = 1.0, 0.0
            if theta > 0:
                a = noise.standard_normal() * theta + 0.0
                c, s = math.cos(a), math.sin(a)
            soonest[j_all[k]] = min(soonest[j_all[k]], rows[q, 0])
            if cache[k] < 0:
                miss.append((i, q, k, c, s))
            else:
                x, y = compiled.measured_vector(geometry, k, z[i], c, s, floor, theta > 0)
                record[cache[k]] = rows[q]
                record[cache[k], vcol:vcol + 2] = x, y
            i += 1
    return np.array(z), miss


@pytest.mark.parametrize("heard,known,bearing,early,width", [
    (0.9, 0.8, 2.0, False, 8), (0.9, 0.8, 2.0, True, 8), (0.9, 0.8, 0.0, True, 8),
    (0.9, 0.8, 2.0, False, 16),   # a record wider than a line
    (0.0, 0.8, 2.0, False, 8),    # no message heard
    (0.9, 0.0, 2.0, True, 8),     # every one a new neighbour
    (1.0, 1.0, 0.0, False, 8)])
@pytest.mark.parametrize("jit", [False, True])
def test_store_links_is_one_plain_pass(heard, known, bearing, early, width, jit):
    """The loop (its three passes) stores what one plain pass over the
    messages stores: the same records, bounds, range draws and misses, the
    generator left in the same state."""
    if jit and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    case = _store_links_case(4, heard, known, bearing, early, width)
    m, tx, rows = case[0], case[1], case[7]
    want = [a.copy() if isinstance(a, np.ndarray) else a for a in case]
    a, b = np.random.default_rng(2), np.random.default_rng(2)
    z_want, miss_want = _store_links_reference(a, *want)
    got = [x.copy() if isinstance(x, np.ndarray) else x for x in case]
    k = len(got[4])
    z, c, s = np.empty(k), np.empty(k), np.empty(k)
    link, via, slot, miss = (np.empty(k, dtype=np.int64) for _ in range(4))
    run = compiled.store_links if jit else compiled.store_links_py
    n_miss = run(b, *got, z, c, s, link, via, slot, miss)
    _same([got[6], got[8], z[:m]], [want[6], want[8], z_want])
    assert a.random() == b.random()
    mi = miss[:n_miss]
    rotate = bearing > 0
    assert [(i, via[i], link[i]) + ((c[i], s[i]) if rotate else (1.0, 0.0)) for i in mi] \
        == [tuple(x) for x in miss_want]
    assert n_miss == len(miss_want) and (n_miss == m if known == 0 else n_miss < m or m == 0)
    assert (m == 0) == (heard == 0) and len(rows) == len(tx)


def _compiled_or_twin(monkeypatch, jit, name):
    """The compiled loop ``name`` (skipped without numba), or its plain-Python
    twin ``name_py`` in its place."""
    if jit and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    if not jit:
        monkeypatch.setattr(compiled, name, getattr(compiled, name + "_py"))


@pytest.mark.parametrize("jit", [False, True])
def test_sender_rows_are_the_records(monkeypatch, jit):
    """Senders' record rows read straight from the outbox (values of
    widths 0, 1 and 3, validity bits over two bit columns, invalid rows)
    are ``_records`` of the gathered payload, bit for bit; a key the table
    has no columns for, or no key, is left to numpy."""
    _compiled_or_twin(monkeypatch, jit, "sender_rows")
    rng = np.random.default_rng(8)
    n = 50
    widths = [1, 0, 3] * 20    # (60 keys: a second bit column)
    blocks = {k: rng.normal(size=(n, w)) for k, w in enumerate(widths)}
    valid = {k: rng.random(n) > 0.3 for k in blocks}
    tx = np.sort(rng.choice(n, 17, replace=False)).astype(np.int64)
    expires, stamp, weight = rng.uniform(3, 4, len(tx)), rng.normal(size=n), rng.random(n)
    table = NeighbourTable(n, 8, 2)
    assert table.sender_rows(tx, expires, stamp, weight, blocks, valid) is None   # (no columns yet)
    payload = {k: (blocks[k][tx], valid[k][tx]) for k in blocks}
    want = table._records(expires, stamp[tx], weight[tx], payload, None)
    got = table.sender_rows(tx, expires, stamp, weight, blocks, valid)
    assert len(table._bit_cols) == 2 and got.shape == want.shape
    _same([got], [want])
    assert table.sender_rows(tx, expires, stamp, weight, {}, {}) is None
    none = table.sender_rows(tx[:0], expires[:0], stamp, weight, blocks, valid)
    assert none.shape == (0, want.shape[1])


@pytest.mark.skipif(not compiled.HAVE_NUMBA, reason="numba not installed")
def test_inlined_pcg64_draws_are_numpys():
    """The loops' draws with PCG64's step inlined give numpy's values
    (enough normals to take the ziggurat's rare branches) and leave the
    generator where numpy leaves it; other generators are drawn through
    their own functions."""
    from numba import njit

    assert compiled.is_pcg64(np.random.default_rng(0))
    assert not compiled.is_pcg64(np.random.Generator(np.random.Philox(0)))
    assert not compiled.is_pcg64(np.random.Generator(np.random.PCG64DXSM(0)))
    fill_normal, fill_uniform, advance = compiled._pcg64_draws()

    @njit
    def draws(gen, a, b):
        fill_normal(gen, a, a.shape[0])
        fill_uniform(gen, b, 7)
        advance(gen, 5)
        fill_uniform(gen, b[7:], b.shape[0] - 7)

    a, b = np.empty(300_000), np.empty(20)
    gen, ref = np.random.default_rng(11), np.random.default_rng(11)
    draws(gen, a, b)
    want_a = ref.standard_normal(len(a))
    want_b = np.concatenate([ref.random(7), ref.random(5)[:0], ref.random(13)])
    _same([a, b], [want_a, want_b])
    assert gen.bit_generator.state == ref.bit_generator.state
    # the same draws given the generator's state by its address (how the
    # kernel's loops are handed it: ``_draws_of``), the stream left as numpy's
    arg, inlined = compiled._draws_of(gen)
    assert inlined and arg == gen.bit_generator.ctypes.state.value
    assert compiled._draws_of(gen) == (arg, True)
    a2, b2 = np.empty(len(a)), np.empty(len(b))
    draws(arg, a2, b2)
    _same([a2, b2], [ref.standard_normal(len(a)),
                     np.concatenate([ref.random(7), ref.random(5)[:0], ref.random(13)])])
    assert gen.bit_generator.state == ref.bit_generator.state
    other = np.random.Generator(np.random.Philox(0))
    got, inlined = compiled._draws_of(other)
    assert got is other and not inlined


@pytest.mark.skipif(not compiled.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("bits", [np.random.PCG64, np.random.Philox])
def test_compiled_loops_draw_as_python_on_any_generator(bits):
    """``store_links`` and ``arrivals`` compiled (PCG64's draws inlined, or
    another generator's own) store and draw as their Python loops."""
    case = _store_links_case(5, 0.9, 0.7, 2.0, True)
    out = []
    for run in (compiled.store_links, compiled.store_links_py):
        got = [x.copy() if isinstance(x, np.ndarray) else x for x in case]
        k = len(got[4])
        bufs = [np.empty(k) for _ in range(3)] + [np.zeros(k, dtype=np.int64) for _ in range(4)]
        gen = np.random.Generator(bits(6))
        n = run(gen, *got, *bufs)
        out.append([got[6], got[8], bufs[0][:got[0]], bufs[6][:n], np.array([gen.random()])])
    _same(out[0], out[1])
    tx, indptr, packets, _comm = _arrivals_case(9, 0.2, 0.3, True)
    links = int((indptr[tx + 1] - indptr[tx]).sum())
    got = []
    for run in (compiled.arrivals, compiled.arrivals_py):
        gen = np.random.Generator(bits(4))
        ok = np.zeros(links, dtype=bool)
        m = run(gen, tx, indptr, packets, int(packets.max()), False, 0.2, 0.3, ok,
                np.empty(len(tx)), np.empty(links))
        got.append((m, ok, gen.random()))
    assert got[0][0] == got[1][0] and np.array_equal(got[0][1], got[1][1])
    assert got[0][2] == got[1][2]


@pytest.mark.parametrize("jit", [False, True])
@pytest.mark.parametrize("enabled", [False, True])
@pytest.mark.parametrize("timeout", [2.5, math.inf, math.nan, 0.0])
def test_compiled_expiry_is_the_kernels(monkeypatch, jit, enabled, timeout):
    """The senders' entry timeouts by one loop (``Kernel._expiry_compiled``,
    ``compiled.expiry``; and the Python loop numba compiles) are
    ``Kernel._expiry``'s bits: backing off or not, a NaN or infinite
    timeout, NaN, zero and strided periods."""
    from proto_ref.kernel.kernel import Kernel

    _compiled_or_twin(monkeypatch, jit, "expiry")
    rng = np.random.default_rng(4)
    n = 300
    state = rng.uniform(0.5, 1.5, (n, 3))
    state[:5, 1] = [np.nan, 0.0, -0.0, np.inf, 1e-300]
    backoff = radio.Backoff(n, 6, enabled)
    backoff.b[:] = rng.integers(0, 7, n)
    fake = SimpleNamespace(clocks=SimpleNamespace(period=state[:, 1]), backoff=backoff,
                           platform=SimpleNamespace(neighbours=SimpleNamespace(timeout=timeout)))
    fake._expiry = lambda tx, t: Kernel._expiry(fake, tx, t)
    for tx in (np.arange(n), np.sort(rng.choice(n, 40, replace=False)), np.arange(0)):
        tx = tx.astype(np.int64)
        _same([Kernel._expiry_compiled(fake, tx, 12.75)], [Kernel._expiry(fake, tx, 12.75)])
