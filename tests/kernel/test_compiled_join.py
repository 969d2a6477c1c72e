"""A deferred table batch's compiled join (kernel/compiled_join.py) against
the numpy join (grouping.TableJoin.add): the same columns bit for bit —
vectors, ages, weights, senders, export columns (nan, -0.0), validity bits
(invalid ones, several exports sharing a bit column), each row's first and
own edge, the rows' expiry bounds — over batches between which the
table's rows widen and new exports widen its records. The loop numba compiles runs here as Python
too, so the test needs no numba."""

import numpy as np
import pytest

from proto_ref.kernel import compiled, compiled_join
from proto_ref.kernel.grouping import TableJoin
from proto_ref.kernel.neighbourhood import NeighbourTable
from proto_ref.kernel.topology import Topology

from .fakes import python_loops

N = 40


def _receive(table, rng, t, keys, m=300):
    """``m`` random messages at ``t`` with exports ``keys`` (name -> width):
    values with nan and -0.0 among them, about a third invalid ("v" always
    valid: a key that arrived on every edge; "w" sent as "v" is)."""
    recv = rng.integers(0, N, m)
    send = rng.integers(0, N, m)
    ok = recv != send
    recv, send = recv[ok], send[ok]
    m = len(recv)
    payload = {}
    for key, w in keys.items():
        if key == "w":
            payload[key] = payload["v"]
            continue
        block = rng.normal(size=(m, w))
        if w:
            block[rng.random((m, w)) < 0.1] = np.nan
            block[rng.random((m, w)) < 0.1] = -0.0
        payload[key] = (block, np.ones(m, dtype=bool) if key == "v" else rng.random(m) > 0.3)
    table.receive(recv, send, t, t - rng.uniform(0, 1, m), t + rng.uniform(3, 6, m),
                  rng.normal(size=(m, table.dim)), rng.uniform(0.5, 2, m), payload)


def _batches(rng, dim=2):
    """A table filled in steps (its rows widening, a new
    export widening its records), each step followed by a few batches:
    [(table, [rows of each batch], t)], the table copied at each step. (The
    loop copies two columns at a time, and tells each pair apart: an odd
    count of export columns before the new export, an even one after, and
    ``dim`` 2 or 3; "v" and "w" a pair alike but at the self edges, "a"
    and "x" a pair unlike.)"""
    table = NeighbourTable(N, 20, dim, width=3)
    steps = []
    keys = {"v": 1, "w": 1, "a": 1, "x": 1, "b": 2, "c": 0, "e": 1}
    for step, t in enumerate((1.0, 2.0, 3.0, 4.0)):
        if step == 2:
            keys["d"] = 7   # a new export: the records widen
        _receive(table, rng, t, keys, m=40 if step == 0 else 150)
        # (the own slots' records are none of theirs: "w" unlike "v" there)
        table.record[np.arange(N) * table.width + table.self_pos, table.keys["w"][0]] = 7.0
        batches = [np.sort(rng.choice(N, size, replace=False)) for size in (7, 13, 1)]
        steps.append((table.width, table.record.shape, batches, t, _snapshot(table)))
    return steps


def _snapshot(table):
    """The table's arrays as they are now (receipts go on rewriting them)."""
    copy = NeighbourTable.__new__(NeighbourTable)
    copy.__dict__.update({k: (v.copy() if isinstance(v, np.ndarray) else v)
                          for k, v in table.__dict__.items()})
    copy.keys = dict(table.keys)
    copy.fields = dict(table.fields)
    return copy


def _join(steps, compiled, medium: bool):
    """Each step's batches joined into one group's columns (a new join when
    the table's layout changed), numpy's way or the compiled loop's
    (``compiled`` "mixed": by turns, as ``auto`` joins batches of unequal
    sizes)."""
    weights = np.random.default_rng(9).uniform(0.5, 2.0, N)
    out = []
    join = None
    for _width, _shape, batches, t, table in steps:
        table = _snapshot(table)   # (each way its own: the joins set its expiry bounds)
        shapes = {key: None for key in table.keys}
        if join is None or not join.fits(table, shapes):
            if join is not None:
                out.append(_columns(join))
            join = TableJoin(table, shapes, medium, 8)   # (small: it grows on the way)
        for i, rows in enumerate(batches):
            if compiled is True or (compiled == "mixed" and i % 2):
                # (every other batch not counted: the loop counts it, and on
                # the join's small columns finds it would not fit first)
                m = int(table.count[rows].sum()) + len(rows) if i % 2 else None
                span, indptr = join.add_runs(table, rows, m, t, weights)
            else:
                topo = Topology.of_runs(rows, *table.hood_of(rows))
                span, indptr = join.add(table, topo, t, weights)
            out.append((span, indptr.copy(), table.soonest.copy()))
    out.append(_columns(join))
    return out


def _columns(join):
    """The join's columns as the group reads them (the self edges as ``read``
    hands them out, whoever wrote them), its rows and which keys arrived on
    every edge."""
    e, n = join.e, join.n
    hood, received = join.read()
    cols = [join.vec[:e], join.lag[:e], join.weight[:e], join.dst[:e],
            join.col_block[:, :e], join.bit_block[:, :e], join.indptr[:n + 1],
            join.self_idx[:n], hood.is_self] + ([] if join.medium else [join.own[:n]])
    every = [received.every(key) for key in sorted(join.keys)]
    same = {(a, b): received.same(a, b) for a in join.keys for b in join.keys}
    return ([np.ascontiguousarray(c).copy() for c in cols]
            + [sorted(join.cols), sorted(join.bits), same, every])


def _same(a, b):
    """Bit for bit, through lists and tuples."""
    if isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    elif isinstance(a, np.ndarray):
        assert a.shape == b.shape and a.dtype == b.dtype
        assert np.array_equal(np.ascontiguousarray(a).view(np.uint8),
                              np.ascontiguousarray(b).view(np.uint8))
    else:
        assert a == b


def test_the_batches_widen_the_table_and_hold_nan_and_negative_zero():
    steps = _batches(np.random.default_rng(4))
    widths = [s[0] for s in steps]
    shapes = [s[1][1] for s in steps]
    assert widths[0] < widths[1] < widths[2]     # rows widened between one join's batches
    assert shapes[0] == shapes[1] < shapes[2]    # and the records, for a new join
    table = steps[-1][4]
    c, w, _bc, _bit = table.keys["a"]
    used = table.entries()
    a = table.record[used, c]
    assert np.isnan(a).any() and (np.signbit(a) & (a == 0)).any()


@pytest.mark.parametrize("medium,dim", [(False, 2), (True, 2), (False, 3)])
def test_python_loop_joins_the_numpy_columns(monkeypatch, medium, dim):
    """The loop numba compiles, run as Python: numpy's columns, bit for bit."""
    monkeypatch.setattr(compiled_join, "join_runs", compiled_join.join_runs_py)
    steps = _batches(np.random.default_rng(4), dim)
    by_loop = _join(steps, True, medium)
    _same(by_loop, _join(steps, False, medium))
    # (the keys' ANDs both ways: "v" arrived on every edge, the others not;
    # "v" and "w" alike but at the self edges, "a" and "x" not)
    everys = [cols[-1] for cols in by_loop if isinstance(cols, list)]
    assert all(True in e and False in e for e in everys)
    sames = [cols[-2] for cols in by_loop if isinstance(cols, list)]
    assert all(same["v", "w"] and same["w", "v"] and not same["a", "x"]
               and not same["a", "v"] for same in sames)
    _same(_join(steps, "mixed", medium), _join(steps, False, medium))


@pytest.mark.skipif(not compiled_join.HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("medium,dim", [(False, 2), (True, 2), (False, 3)])
def test_compiled_loop_joins_the_numpy_columns(medium, dim):
    steps = _batches(np.random.default_rng(4), dim)
    _same(_join(steps, True, medium), _join(steps, False, medium))


def test_the_kernel_joins_by_the_loop_as_by_numpy(monkeypatch):
    """A swarmbot run whose deferred batches join by the (Python) loop is the
    numpy-joined run, round for round; and the loop did run."""
    from proto_ref.kernel.engine import build_kernel
    from proto_ref.language.loader import parse
    from proto_ref.semantics.medium import Medium
    from proto_ref.space.sensors import Environment

    def run(loop: bool):
        calls = [0]

        def py_loop(*args):
            calls[0] += 1
            return compiled_join.join_runs_py(*args)

        # (as if numba were there and chosen: the loop runs as Python)
        monkeypatch.setattr(compiled, "may_compile", lambda backend: loop)
        monkeypatch.setattr(compiled_join, "use_compiled_join", lambda backend, m: loop)
        monkeypatch.setattr(compiled_join, "join_runs", py_loop)
        python_loops(monkeypatch)   # (the delivery's loops too, numba or not)
        rng = np.random.default_rng(2)
        pos = rng.uniform(0, 4, (50, 2))
        env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
        k = build_kernel(parse("(tup (distance-to (sense 1)) (sum-hood (nbr-lag)))"),
                         Medium.from_points(pos, 1.0, weights="mit"), environment=env,
                         rng=np.random.default_rng(2), platform="swarmbot")
        tr = k.run(6)
        assert k.stats["groups"] > 0
        return [np.asarray(r.value, dtype=float) for r in tr.rounds], calls[0]

    by_loop, calls = run(True)
    by_numpy, none = run(False)
    assert calls > 0 and none == 0
    for a, b in zip(by_loop, by_numpy):
        assert np.array_equal(a.view(np.int64), b.view(np.int64))
