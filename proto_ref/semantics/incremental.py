"""Reference rounds that recompute only the points whose inputs changed.

A point's round is a function of its own inputs alone: its feedback state,
the exports its neighbours made in the round before, its sensor readings,
``dt``, whether it is its first evaluation, and its edges (the denotation
is computed row by row). When none of those changed since the round
before, the point's outputs — value, exports, new state, actuators — are
those of the round before, bit for bit. So, on a medium that did not move,
round k evaluates only the *dirty* points: those whose state changed in
round k−1, those with a neighbour whose export changed in round k−1, and
those whose sensors now read differently (re-read with the arguments of
their last evaluation); every other point keeps its outputs. A converged
region costs a comparison, a settled run almost nothing.

That is exact only where every row is computed from that row's inputs
with the same floating-point operations whatever the other rows are.
``eligible`` accepts programs whose primitives are exact per element
(arithmetic, comparisons, selection, tuples, sensors, actuators, measures
and summaries: the measures are cut from the whole medium's blocks, the
summaries reduce each point's own edges in their order) and refuses
random primitives (their draws are per block), transcendental and vector
functions (numpy may take a vector or a scalar loop by an array's length
and layout), functions applied by folds and maps, motion and watched
points; and sensor sources it cannot re-read safely (a callable of time
not marked ``pure``, which may draw noise; an environment class of one's
own). Anything unexpected in a round — a value of another shape, an
error — discards the partial round and runs the whole medium as before:
sensors are pure functions of place, time and point (``space.sensors``),
so the readings taken meanwhile change nothing.
"""

from __future__ import annotations

import inspect

import numpy as np

from ..language import primitives as _primitives
from ..language.core import Call, Lambda, Let, Lit, Nbr, Prim, Rep, Restrict, Var
from ..runtime import (MediumInfo, Neighbourhood, RoundInput, RoundOutput, blocks_of,
                       previous_round_receiver, sensor_reader, take)
from .interpret import Evaluator, _fit_rows, path_key
from .values import Field

# Pointwise primitives whose every result row is an exactly rounded (or
# exact) function of that row's arguments, the same in numpy's every loop.
EXACT = frozenset({
    "+", "-", "*", "/", "neg", "mod", "rem", "floor", "ceil", "round", "abs", "sqrt",
    "max", "min", "denormalize", "denormalizeN", "=", "<", ">", "<=", ">=", "is-zero",
    "is-neg", "is-pos", "not", "xor", "muxand", "muxor", "mux", "all", "null", "tup",
    "len", "elt", "1st", "2nd", "3rd", "nul-tup", "slice", "find", "position", "assoc",
})
_KINDS = frozenset({"sensor", "actuator", "measure", "summary", "time"})
WHOLE_ABOVE = 0.8      # share of the edges dirty above which a round runs whole


class _Unsupported(Exception):
    """A value or a round this module does not reproduce: run it whole."""


def pure(fn):
    """Mark a sensor source (a callable of positions and time) as a function
    of place and time alone, so a reference run may re-read it."""
    fn.pure = True
    return fn


def _pure_source(f) -> bool:
    if f is None or not callable(f) or hasattr(f, "contains") or getattr(f, "pure", False):
        return True
    if getattr(f, "by_index", False):
        return False
    try:                           # a region of the positions alone, as the kernel keeps it
        return len(inspect.signature(f).parameters) == 1
    except (TypeError, ValueError):
        return False


def pure_environment(environment) -> bool:
    """Whether re-reading ``environment`` changes nothing: every source a
    constant, a region with ``contains``, a callable of the positions alone,
    or one marked ``pure``. A callable of time may draw noise or count its
    calls, and an environment class of one's own may read in any way."""
    from ..space.sensors import Environment

    if environment is None:
        return True
    if type(environment) is not Environment:
        return False
    return all(_pure_source(layer.value) and _pure_source(layer.region)
               for layers in environment.layers.values() for layer in layers)


def eligible(program, *, motion=None, watch=(), environment=None) -> bool:
    """Whether ``program`` may run incrementally (see the module's note)."""
    if motion is not None or watch or not pure_environment(environment):
        return False
    nodes = [program.main, *(d.body for d in program.defs)]
    while nodes:
        node = nodes.pop()
        if isinstance(node, Prim):
            p = _primitives.lookup(node.op)
            if p is None or not (p.name in EXACT or p.kind in _KINDS):
                return False
            if p.kind == "measure" and node.args:
                return False
            nodes.extend(node.args)
        elif isinstance(node, (Lit, Var)):
            continue
        elif isinstance(node, Let):
            nodes.extend(e for _, e in node.bindings)
            nodes.append(node.body)
        elif isinstance(node, Lambda):
            nodes.append(node.body)
        elif isinstance(node, Call):
            nodes.append(node.fn)
            nodes.extend(node.args)
        elif isinstance(node, Restrict):
            nodes.extend((node.domain, node.body))
        elif isinstance(node, Rep):
            nodes.extend((node.init, node.evolve))
        elif isinstance(node, Nbr):
            nodes.append(node.body)
        else:
            return False
    return True


# ---------------------------------------------------------------------------
# Values over all points, and what changed in them

def _check(v, n: int) -> None:
    """A value over n points this module can compare and merge, or raise."""
    if isinstance(v, tuple):
        for x in v:
            _check(x, n)
        return
    if not isinstance(v, np.ndarray) or v.shape != (n,) or v.dtype not in (np.float64, bool):
        raise _Unsupported


def _differs(a, b, m: int) -> np.ndarray:
    """Per row, whether two values differ in any bit (tuples: any element)."""
    if isinstance(a, tuple) or isinstance(b, tuple):
        if not (isinstance(a, tuple) and isinstance(b, tuple)) or len(a) != len(b):
            raise _Unsupported
        out = np.zeros(m, dtype=bool)
        for x, y in zip(a, b):
            out |= _differs(x, y, m)
        return out
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != (m,) or b.shape != (m,) or a.dtype != b.dtype:
        raise _Unsupported
    if a.dtype == np.float64:
        # bits, not values: -0.0 is not 0.0 and a nan equals itself
        return a.view(np.uint64) != b.view(np.uint64)
    if a.dtype == bool:
        return a != b
    raise _Unsupported


def _put(full, rows: np.ndarray, part):
    """A copy of ``full`` (over all points) holding ``part`` at ``rows``."""
    if isinstance(full, tuple):
        if not isinstance(part, tuple) or len(part) != len(full):
            raise _Unsupported
        return tuple(_put(f, rows, p) for f, p in zip(full, part))
    out = np.array(full, copy=True)
    out[rows] = part
    return out


def _copy(v):
    return tuple(_copy(x) for x in v) if isinstance(v, tuple) else np.array(v, copy=True)


class _Snapshot:
    """Every point's outputs of its last evaluation (which are the round's)."""

    def __init__(self, n, state, exports, value, actuators, sensors):
        self.n = n
        self.state = state          # key -> (value, domain mask)
        self.exports = exports      # key -> (value, domain mask)
        self.value = value
        self.actuators = actuators  # name -> (value, driven mask)
        self.sensors = sensors      # [(name, args, reading)] in evaluation order
        for group in (state, exports, actuators):
            for v, m in group.values():
                _check(v, n)
                _check(m, n)
        _check(value, n)
        for _, args, reading in sensors:
            for a in args:
                _check(a, n)
            _check(reading, n)


def _pairs_differ(old: dict, new: dict, rows: np.ndarray | None, m: int) -> np.ndarray:
    """Per row (of ``rows``, or all), whether ``key -> (value, mask)`` differ."""
    if old.keys() != new.keys():
        raise _Unsupported
    out = np.zeros(m, dtype=bool)
    for key, (v, mask) in new.items():
        ov, om = old[key]
        if rows is not None:
            ov, om = take(ov, rows), om[rows]
        out |= _differs(ov, v, m) | _differs(om, mask, m)
    return out


def _merge_logs(logs: list) -> list:
    """The blocks' sensor readings as one log over all points."""
    from .reference import _concat

    first = logs[0]
    if any(len(g) != len(first) for g in logs):
        raise _Unsupported
    out = []
    for i, (name, args, _) in enumerate(first):
        calls = [g[i] for g in logs]
        if any(c[0] != name or len(c[1]) != len(args) for c in calls):
            raise _Unsupported
        out.append((name, tuple(_concat([c[1][j] for c in calls]) for j in range(len(args))),
                    _concat([c[2] for c in calls])))
    return out


def logged(sensors, log: list):
    """``sensors`` that also appends each reading to ``log``."""
    def read(name, args):
        value = sensors(name, args)
        log.append((name, args, value))
        return value
    return read


# ---------------------------------------------------------------------------
# Evaluating some points of the medium

class _RowsEvaluator(Evaluator):
    """An evaluator of a subset of the medium's points whose measures are
    cut from the whole medium's (each computed on the blocks the whole
    medium's evaluation uses, so they are those arrays bit for bit)."""

    def __init__(self, program, rng, measures):
        super().__init__(program, rng)
        self.edge_measure = measures      # primitive -> value over all edges
        self.edges = None                 # this batch's RowsHood (cuts the edges)

    def _measure(self, node, p, args, mask, path):
        if args or self._fn_depth or mask is None:
            return super()._measure(node, p, args, mask, path)
        valid = self._presence(path_key(path), mask)
        value = self._measures.get(p.name)      # emptied by each new batch's hood
        if value is None:
            whole, by_self = self.edge_measure(p)
            if by_self is not None:
                # one value on the self edges and one elsewhere (nbr-lag on a
                # synchronous medium): written at the self edges, not gathered
                # (and not np.where's pass over is_self)
                value = np.full(self._hood.n_edges, by_self[1])
                value[self._self_idx] = by_self[0]
            else:
                value = self.edges.cut(whole)
            self._measures[p.name] = value
        return Field(value, valid)


class RowsHood:
    """The neighbourhood of some points of a medium (a ``Neighbourhood`` in
    all but name): observers renumbered, ``dst`` global. Only what a round
    reads is gathered at once; the vectors, lags and weights, read by the
    measures (which are cut from the whole medium's) and int-hood, and the
    observers ``src`` (the evaluator broadcasts by ``indptr``), are gathered
    if asked. ``self_off`` (each row's self edge, as its offset in the row,
    when every row has exactly one) places the self edges from the rows
    instead of gathering ``is_self`` over every edge."""

    def __init__(self, hood: Neighbourhood, rows: np.ndarray, self_off=None):
        indptr = np.asarray(hood.indptr)
        starts = indptr[rows]
        lens = indptr[rows + 1] - starts
        ptr = np.zeros(rows.size + 1, dtype=np.int64)
        np.cumsum(lens, out=ptr[1:])
        self._whole, self._rows, self._lens, self._starts = hood, rows, lens, starts
        self._runs = _edge_runs(rows, indptr, int(ptr[-1]))
        self._edges = self._src = None
        self.n, self.indptr = int(rows.size), ptr
        self.csr = True              # src is repeat(arange(n), degree) by construction
        self.dst = self.cut(hood.dst)
        if self_off is None:
            self.is_self = self.cut(hood.is_self)
            self.self_edges = self.self_rows = None
        else:
            # (each row's one self edge, ascending: np.flatnonzero(is_self))
            self.self_edges = ptr[:-1] + self_off[rows]
            self.self_rows = np.arange(rows.size)        # src at them
            self.is_self = np.zeros(int(ptr[-1]), dtype=bool)
            self.is_self[self.self_edges] = True

    def cut(self, a) -> np.ndarray:
        """``a`` (over the whole medium's edges) at this batch's edges, in
        their order: the runs of consecutive rows copied as slices, which
        is a gather without its index (tuples: each element)."""
        if isinstance(a, tuple):
            return tuple(self.cut(x) for x in a)
        if self._runs is None:
            return np.take(a, self.edges, axis=0)
        return np.concatenate([a[i:j] for i, j in self._runs], axis=0)

    @property
    def edges(self) -> np.ndarray:
        """This batch's edges among the whole medium's."""
        if self._edges is None:
            self._edges = np.repeat(self._starts - self.indptr[:-1], self._lens)
            self._edges += np.arange(self.indptr[-1])
        return self._edges

    @property
    def src(self) -> np.ndarray:
        if self._src is None:
            self._src = np.repeat(np.arange(self.n), self._lens)
        return self._src

    @property
    def n_edges(self) -> int:
        return int(self.indptr[-1])

    @property
    def vec(self) -> np.ndarray:
        return self.cut(self._whole.vec)

    @property
    def weight(self) -> np.ndarray:
        return self.cut(self._whole.weight)

    @property
    def lag(self) -> np.ndarray:
        return self.cut(self._whole.lag)

    @property
    def range(self) -> np.ndarray:
        return self.cut(self._whole.range)


RUN_EDGES = 64     # mean edges per run of rows below which a batch is gathered by index


def _edge_runs(rows: np.ndarray, indptr: np.ndarray, n_edges: int):
    """The edge ranges [e0, e1) of the maximal runs of consecutive ``rows``
    (ascending), as a list of pairs; None when the runs are so many and
    short that one gather by index is cheaper than their slices."""
    if not rows.size or not n_edges:
        return None
    brk = np.flatnonzero(np.diff(rows) != 1)
    if RUN_EDGES * (brk.size + 1) > n_edges:
        return None
    first = np.concatenate([rows[:1], rows[brk + 1]])
    last = np.concatenate([rows[brk], rows[-1:]])
    return list(zip(indptr[first].tolist(), indptr[last + 1].tolist()))


def _rows_reader(environment, medium, t: float, rows: np.ndarray):
    """``sensors(name, args)`` at points ``rows`` of a medium (their
    positions and weights gathered at the first reading: most partial
    rounds cut every reading from one over all points)."""
    cut: list = []

    def sensors(name, args):
        if not cut:
            weights = np.asarray(medium.weights)[rows]
            cut.extend((np.asarray(medium.positions)[rows], MediumInfo(
                radius=float(medium.radius), weights=weights, dim=int(medium.dim),
                n=int(rows.size))))
        positions, info = cut
        return environment.values(name, args, positions, t, rows, info)
    return sensors


def _known_reader(known: list, rows: np.ndarray, read):
    """``read`` (``sensors(name, args)`` at ``rows``), except that the i-th
    reading of a round whose name and arguments at ``rows`` are those of
    ``known[i]`` (name, arguments, reading over all points, all read now)
    is cut from it: a reading is a function of place, time and point
    (``space.sensors``), whichever points are read with it."""
    calls = iter(known)

    def same(a, full) -> bool:
        try:
            return not _differs(a, take(full, rows), rows.size).any()
        except _Unsupported:
            return False

    def sensors(name, args):
        entry = next(calls, None)
        if entry is not None and entry[0] == name and len(entry[1]) == len(args) and all(
                same(a, full) for a, full in zip(args, entry[1])):
            return take(entry[2], rows)
        return read(name, args)
    return sensors


def _timeless(environment, name: str) -> bool:
    """Whether sensor ``name`` reads the same at a point whenever it is read
    (on a medium that did not move): every source of it a constant, a
    region with ``contains``, or a callable of the positions alone. A source
    of time (a callable of positions and time, or a region carried by its
    points) may read otherwise."""
    from ..space.sensors import Environment

    if environment is None:
        return True
    canon = Environment._canonical(name, None)[0]
    return all(_of_place(layer.value, region=False) and _of_place(layer.region, region=True)
               for key, layers in environment.layers.items() if key[0] == canon
               for layer in layers)


def _of_place(f, *, region: bool) -> bool:
    if f is None or not callable(f):
        return True
    if region and hasattr(f, "contains"):
        return True          # what space.sensors asks of a region first
    if getattr(f, "by_index", False):
        return False
    try:
        return len(inspect.signature(f).parameters) == 1
    except (TypeError, ValueError):
        return False


class Incremental:
    """The incremental side of a reference run (see the module's note).

    ``observe`` takes each round the whole medium ran; ``step`` runs a
    round on the dirty points only, or returns None when that round must
    run whole (the caller then calls ``sync`` and runs it).
    """

    def __init__(self, program, rng, blocked):
        self.blocked = blocked
        self.ev = _RowsEvaluator(program, rng, self._edge_measure)
        self.snap = None
        self.hood = None             # the neighbourhood of the snapshot's round
        self.changed = None          # points whose state or exports changed then
        self.exported = None
        self.stale = False           # the blocks' states are older than the snapshot
        self._measures: dict = {}
        self._heard = None           # (hood, transposed indptr, observers)
        self._self_off = None        # (hood, each row's self edge offset or None)
        self._known: list = []       # this round's readings over all points (_dirty)
        self.active = True
        self.rounds_run = 0          # rounds that ran on part of the medium
        self.points_run = 0

    # ------------------------------------------------------ whole rounds
    def observe(self, k: int, hood, out: RoundOutput, logs: list) -> None:
        """Record a round the whole medium ran (the blocks' evaluators)."""
        if not self.active:
            return
        from .reference import _merge

        sizes = [b1 - b0 for b0, b1 in self.blocked.blocks]
        states = [ev._state for ev in self.blocked.evaluators]
        try:
            if any(s.keys() != states[0].keys() for s in states):
                raise _Unsupported
            snap = _Snapshot(hood.n, _merge(states, sizes), out.exports, out.value,
                             out.actuators, _merge_logs(logs))
            if self.snap is None or hood is not self.hood:
                changed = exported = np.ones(hood.n, dtype=bool)
            else:
                changed = _pairs_differ(self.snap.state, snap.state, None, hood.n)
                exported = _pairs_differ(self.snap.exports, snap.exports, None, hood.n)
        except _Unsupported:
            self.active = False
            self.snap = None
            return
        self.snap, self.hood, self.changed, self.exported = snap, hood, changed, exported

    def sync(self) -> None:
        """Give the blocks' evaluators the snapshot's state (before they run)."""
        if not self.stale:
            return
        for (b0, b1), ev in zip(self.blocked.blocks, self.blocked.evaluators):
            ev._state = {key: (_slice(v, b0, b1), np.array(m[b0:b1]))
                         for key, (v, m) in self.snap.state.items()}
        self.stale = False

    # ------------------------------------------------------ partial rounds
    def step(self, k: int, medium, hood, t: float, dt: float, environment):
        """Round ``k`` on the dirty points, or None (run it whole)."""
        if not self.active or self.snap is None or k < 2 or hood is not self.hood:
            return None
        try:
            dirty = self._dirty(medium, hood, t, environment)
            rows = np.flatnonzero(dirty)
            indptr = np.asarray(hood.indptr)
            if (indptr[rows + 1] - indptr[rows]).sum() > WHOLE_ABOVE * hood.n_edges:
                # cutting the batch (its runs' slices, the observers of its
                # senders) costs about a quarter of evaluating it: past this
                # share of the edges the whole medium is cheaper
                return None
            out = self._run(rows, medium, hood, t, dt, environment)
        except _Unsupported:
            return None
        except Exception:       # noqa: BLE001 — the whole round says what is wrong
            return None
        self.stale = True
        self.rounds_run += 1
        self.points_run += int(rows.size)
        return out

    def _dirty(self, medium, hood, t, environment) -> np.ndarray:
        dirty = self.changed.copy()
        senders = np.flatnonzero(self.exported)
        if senders.size:
            dirty |= self._hearing(hood, senders)
        # every point's reading now, per logged read: the partial round's
        # points take theirs from it rather than reading again
        self._known = known = []
        read = None
        timeless: dict = {}
        for name, args, reading in self.snap.sensors:
            if name not in timeless:
                timeless[name] = _timeless(environment, name)
            if timeless[name]:
                # of place alone, on a medium that did not move: the reading
                # logged is the reading now
                known.append((name, args, reading))
                continue
            if read is None:
                read = sensor_reader(environment, medium, t)
            now = read(name, args)
            dirty |= _differs(reading, now, hood.n)
            known.append((name, args, now))
        return dirty

    def _hearing(self, hood, senders: np.ndarray) -> np.ndarray:
        """The points with an edge to one of ``senders``: through the
        transposed edges when they are few, else over every edge."""
        if self._heard is None or self._heard[0] is not hood:
            dst = np.asarray(hood.dst)
            if dst.size and (dst.min() < 0 or dst.max() >= hood.n):
                raise _Unsupported
            # (the same stable order by a narrower key: numpy radix-sorts
            # 16-bit keys, where int64 ones take a comparison sort)
            key = dst.astype(np.uint16) if hood.n <= 1 << 16 else dst
            order = np.argsort(key, kind="stable")
            ptr = np.zeros(hood.n + 1, dtype=np.int64)
            np.cumsum(np.bincount(dst, minlength=hood.n), out=ptr[1:])
            self._heard = (hood, ptr, np.asarray(hood.src)[order])
        _, ptr, observers = self._heard
        starts, lens = ptr[senders], ptr[senders + 1] - ptr[senders]
        total = int(lens.sum())
        runs = _edge_runs(senders, ptr, total)
        if runs is not None:
            # the senders in runs of consecutive points: their observers are
            # slices of the transposed edges, marked without an index built
            out = np.zeros(hood.n, dtype=bool)
            for i, j in runs:
                out[observers[i:j]] = True
            return out
        if 8 * total > observers.size:
            # many: one pass of booleans over every edge is cheaper
            indptr = np.asarray(hood.indptr)
            heard = np.take(self.exported, hood.dst)
            nonempty = indptr[1:] > indptr[:-1]
            out = np.zeros(hood.n, dtype=bool)
            out[nonempty] = np.logical_or.reduceat(heard, indptr[:-1][nonempty])
            return out
        out = np.zeros(hood.n, dtype=bool)
        if total:
            offs = np.zeros(senders.size, dtype=np.int64)
            np.cumsum(lens[:-1], out=offs[1:])
            out[observers[np.arange(total) + np.repeat(starts - offs, lens)]] = True
        return out

    def _run(self, rows, medium, hood, t, dt, environment) -> RoundOutput:
        snap, n = self.snap, hood.n
        state, exports = dict(snap.state), dict(snap.exports)
        value, actuators = snap.value, dict(snap.actuators)
        sensors = list(snap.sensors)
        changed = np.zeros(n, dtype=bool)
        exported = np.zeros(n, dtype=bool)
        if rows.size:
            deg = np.diff(np.asarray(hood.indptr))[rows]
            ptr = np.concatenate([[0], np.cumsum(deg)])
            for c0, c1 in blocks_of(ptr):
                part = rows[c0:c1]
                got = self._chunk(part, medium, hood, t, dt, environment, snap)
                m = part.size
                new_state, out, log = got
                if new_state.keys() != state.keys() or out.exports.keys() != exports.keys() \
                        or out.actuators.keys() != actuators.keys() or len(log) != len(sensors):
                    raise _Unsupported
                changed[part] |= _pairs_differ(snap.state, new_state, part, m)
                exported[part] |= _pairs_differ(snap.exports, out.exports, part, m)
                for key, (v, mk) in new_state.items():
                    sv, sm = state[key]
                    state[key] = (_put(sv, part, v), _put(sm, part, mk))
                for key, (v, mk) in out.exports.items():
                    sv, sm = exports[key]
                    exports[key] = (_put(sv, part, v), _put(sm, part, mk))
                for key, (v, mk) in out.actuators.items():
                    sv, sm = actuators[key]
                    actuators[key] = (_put(sv, part, v), _put(sm, part, mk))
                value = _put(value, part, out.value)
                for i, (name, args, reading) in enumerate(log):
                    sname, sargs, sread = sensors[i]
                    if name != sname or len(args) != len(sargs):
                        raise _Unsupported
                    sensors[i] = (name, tuple(_put(a, part, b) for a, b in zip(sargs, args)),
                                  _put(sread, part, reading))
        self.snap = _Snapshot(n, state, exports, value, actuators, sensors)
        self.changed, self.exported = changed, exported
        # the trace keeps its own arrays, as a whole round's are its own
        return RoundOutput(value=_copy(value) if not rows.size else value, exports=exports,
                           actuators={k: (_copy(v), _copy(m)) for k, (v, m) in
                                      actuators.items()} if not rows.size else actuators)

    def _chunk(self, rows, medium, hood, t, dt, environment, snap):
        sub = RowsHood(hood, rows, self._self_offsets(hood))
        ev = self.ev
        ev.edges = sub
        ev._state = {key: (take(v, rows), m[rows]) for key, (v, m) in snap.state.items()}
        m = rows.size
        log: list = []
        inp = RoundInput(t=t, dt=np.full(m, dt), hood=sub,
                         sensors=logged(_known_reader(self._known, rows, _rows_reader(
                             environment, medium, t, rows)), log),
                         received=_receiver(snap.exports, sub, snap.n),
                         first=np.full(m, False))
        out = ev.step(inp)
        return ev._state, out, log

    def _self_offsets(self, hood):
        """Each row's self edge as its offset in the row, when every row of
        ``hood`` (in CSR order) has exactly one; else None."""
        if self._self_off is None or self._self_off[0] is not hood:
            off = None
            is_self = np.asarray(hood.is_self)
            if is_self.dtype == bool:
                indptr = np.asarray(hood.indptr)
                idx = np.flatnonzero(is_self)
                if idx.size == hood.n and (not idx.size or (
                        (idx >= indptr[:-1]).all() and (idx < indptr[1:]).all())):
                    off = idx - indptr[:-1]
            self._self_off = (hood, off)
        return self._self_off[1]

    def _edge_measure(self, p):
        """Measure ``p`` over all edges, computed block by block as the whole
        medium's evaluation computes it, and (self-edge value, other value)
        when it takes only those two (by their bits), else None."""
        got = self._measures.get(p.name)
        if got is not None and got[0] is self.hood:
            return got[1], got[2]
        from .reference import _concat, sub_hood

        parts = []
        with np.errstate(all="ignore"):
            for b0, b1 in self.blocked.blocks:
                h = sub_hood(self.hood, b0, b1)
                parts.append(_fit_rows(p.impl(h), h.n_edges))
        value = _concat(parts)
        by_self = _two_valued(value, np.asarray(self.hood.is_self, dtype=bool))
        self._measures[p.name] = (self.hood, value, by_self)
        return value, by_self


def _two_valued(value, is_self: np.ndarray):
    """(a, b) if ``value`` is ``a`` on every self edge and ``b`` on every
    other edge, bit for bit (float64 scalars); else None."""
    if not isinstance(value, np.ndarray) or value.dtype != np.float64 \
            or value.shape != is_self.shape:
        return None
    if not is_self.size:
        return np.float64(0.0), np.float64(0.0)
    bits = value.view(np.uint64)
    first_self, first_other = np.argmax(is_self), np.argmin(is_self)
    has_self, has_other = bool(is_self[first_self]), not is_self[first_other]
    a = value[first_self] if has_self else np.float64(0.0)
    b = value[first_other] if has_other else np.float64(0.0)
    # (one comparison with the two candidates' bits laid out, not two
    # boolean selections of the edges)
    if not (bits == np.where(is_self, a.view(np.uint64), b.view(np.uint64))).all():
        return None
    return a, b


def _receiver(exports: dict, hood, n: int):
    """``runtime.previous_round_receiver``, except that an export bit-identical
    to one already received in this batch (distance-to's two ``nbr d``) is
    copied from that one's edges instead of gathered again. The copy holds
    the first one's own values on the self edges; the evaluator overwrites
    exactly those with its own, as it does on a fresh gather."""
    base = previous_round_receiver(exports, hood)
    seen: list = []

    def same(a, b) -> bool:
        try:
            return a is b or not _differs(a, b, n).any()
        except _Unsupported:
            return False

    def received(key):
        entry = exports.get(key)
        if entry is None or (isinstance(entry[0], tuple) and not entry[0]):
            return base(key)
        for (v, m), (vals, valid) in seen:
            if same(v, entry[0]) and same(m, entry[1]):
                return _copy(vals), valid.copy()
        got = base(key)
        seen.append((entry, got))
        return got
    received.fresh = True
    return received


def _slice(v, b0: int, b1: int):
    if isinstance(v, tuple):
        return tuple(_slice(x, b0, b1) for x in v)
    return np.array(v[b0:b1])
