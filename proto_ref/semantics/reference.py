"""The synchronous driver: the reference run of a program on a Medium.

Round timing (the contract the discrete path's ideal platform reproduces):

* Every point fires in every round; round ``k`` (k = 0, 1, ...) happens at
  time ``t_k = k · period`` (``period`` is the medium's, 1 s by default).
* ``dt`` is 0 at a point's first evaluation (round 0) and ``period`` after.
* In round ``k`` a point x evaluates the whole program once. For an
  ``nbr e`` it sees its own value of ``e`` computed in this same round on
  the self edge, and for every other neighbour y in its *current*
  neighbourhood N_k(x) the value of ``e`` that y exported in round ``k−1``
  — present only if y was in the domain of that ``nbr`` in round ``k−1``.
  In round 0 nothing has been received: only the self edge is present.
* ``nbr-lag`` is therefore ``period`` on every edge except the self edge
  (0); ``nbr-range``/``nbr-vec`` are exact and measured at the positions
  of round ``k`` (before that round's motion).
* Sensors are read at the positions and time of round ``k``.
* After the round, the actuators are resolved (conflict rule in
  ``interpret.py``); if the program drove ``mov`` and a ``Motion`` is
  given, the points move for one period and the medium (weights,
  neighbourhoods) is rebuilt for round ``k+1``. Points keep their indices,
  so exports of round ``k`` still reach round ``k+1`` by index.

An ``on_round`` callback (optional) is an outside force on the medium:
called before round ``k`` as ``on_round(k, t_k, medium)``, it may return
new positions for the points (same shape), and round ``k`` then runs on
the medium moved there (e.g. a region's matter displaced, as a
perturbation displaces the swarm's devices). The positions of such a
round are kept in ``trace.info["moved_before"][k]``.

The trace records, for each round, the program's value at every point,
the positions after the round, and the resolved actuators.
"""

from __future__ import annotations


import numpy as np

from ..language.errors import ScenarioError
from ..runtime import (BLOCK_EDGES, Neighbourhood, RoundInput, RoundOutput,  # noqa: F401
                       RoundRecord, Trace, blocks_of, previous_round_receiver, sensor_reader)
from .incremental import Incremental, eligible, logged
from .interpret import Evaluator
from .values import zeros_like


def sub_hood(hood: Neighbourhood, b0: int, b1: int) -> Neighbourhood:
    """Rows [b0, b1) of a neighbourhood: observers renumbered, ``dst`` global."""
    if b0 == 0 and b1 == hood.n:
        return hood
    e0, e1 = int(hood.indptr[b0]), int(hood.indptr[b1])
    return Neighbourhood(n=b1 - b0, indptr=hood.indptr[b0:b1 + 1] - e0,
                         src=hood.src[e0:e1] - b0, dst=hood.dst[e0:e1], vec=hood.vec[e0:e1],
                         lag=hood.lag[e0:e1], weight=hood.weight[e0:e1],
                         is_self=hood.is_self[e0:e1])


def _listing_self_edges(h: Neighbourhood) -> Neighbourhood:
    """``h``, told its self edges (``self_edges``, and ``self_rows`` their
    observers) when each row has exactly one: the evaluator then takes
    them as they are and the + summaries skip a pass over the edges
    (``prim_impl.hood._present``). Once per neighbourhood and block."""
    if getattr(h, "self_edges", None) is None:
        is_self = np.asarray(h.is_self)
        indptr = np.asarray(h.indptr)
        if is_self.dtype == bool and indptr.shape[0] == h.n + 1:
            idx = np.flatnonzero(is_self)
            if idx.size == h.n and ((idx >= indptr[:-1]).all() and (idx < indptr[1:]).all()):
                h.self_edges, h.self_rows = idx, np.asarray(h.src)[idx]
    return h


def _concat(parts: list):
    """Block values (runtime values over consecutive rows) as one value."""
    if len(parts) == 1:
        return parts[0]
    if isinstance(parts[0], tuple):
        return tuple(_concat([p[i] for p in parts]) for i in range(len(parts[0])))
    return np.concatenate([np.asarray(p) for p in parts])


def _merge(dicts: list, sizes: list) -> dict:
    """Per-block ``{key: (value, mask)}`` as one dict over all points."""
    if len(dicts) == 1:
        return dicts[0]
    out = {}
    for key in dicts[0]:
        if not all(key in d for d in dicts):
            # Not reached in some block (it cannot happen: every block runs
            # the same code); absent there rather than guessed.
            like = next(d[key][0] for d in dicts if key in d)
            parts = [d[key] if key in d else (zeros_like(_rows(like, m)), np.zeros(m, bool))
                     for d, m in zip(dicts, sizes)]
        else:
            parts = [d[key] for d in dicts]
        out[key] = (_concat([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))
    return out


def _rows(like, m: int):
    if isinstance(like, tuple):
        return tuple(_rows(x, m) for x in like)
    return np.zeros(m)


class _BlockedEvaluator:
    """One ``Evaluator`` per block of points, each holding its block's state."""

    def __init__(self, program, rng, blocks):
        self.blocks = blocks
        self.evaluators = [Evaluator(program, rng) for _ in blocks]
        self._hood = None
        self._subs = None

    def step(self, medium, hood, t: float, dt: float, first: bool, environment, previous,
             logs=None):
        """One round of every point; ``logs`` (a list) gets each block's
        sensor readings (``incremental.logged``)."""
        if hood is not self._hood:
            self._hood = hood
            self._subs = [_listing_self_edges(sub_hood(hood, b0, b1)) for b0, b1 in self.blocks]
        outs = []
        for (b0, b1), ev, sub in zip(self.blocks, self.evaluators, self._subs):
            m = b1 - b0
            sensors = sensor_reader(environment, medium, t, b0, b1)
            if logs is not None:
                logs.append([])
                sensors = logged(sensors, logs[-1])
            inp = RoundInput(t=t, dt=np.full(m, dt), hood=sub, sensors=sensors,
                             received=previous_round_receiver(previous, sub), first=np.full(m, first))
            outs.append(ev.step(inp))
        sizes = [b1 - b0 for b0, b1 in self.blocks]
        return RoundOutput(value=_concat([o.value for o in outs]),
                           exports=_merge([o.exports for o in outs], sizes),
                           actuators=_merge([o.actuators for o in outs], sizes))


def run(program, medium, *, rounds: int, environment=None, rng=None, motion=None,
        record: bool = True, on_round=None, watch=(), incremental: bool = True) -> Trace:
    """Run ``program`` synchronously on ``medium`` for ``rounds`` rounds.

    Args:
        program: a ``core.Program``.
        medium: a ``Medium`` (fine mesh or device set).
        rounds: number of rounds (≥ 1).
        environment: a ``space.sensors.Environment`` (default: all defaults).
        rng: the generator random primitives draw from.
        motion: a ``motion.Motion`` that moves the points when ``mov`` is
            actuated (None: points never move).
        record: keep every round in the trace (False keeps the last only).
        on_round: ``(k, t, medium) -> positions | None`` called before each
            round; positions move the medium there for that round on.
        watch: point indices whose round (value, probes, neighbours,
            received exports) is kept in ``trace.info["watch"]`` as
            ``{point: [snapshot per round]}`` (see ``proto_ref.watch``).
        incremental: on a medium that did not move, evaluate only the
            points whose inputs changed (``incremental.py``; the same trace
            bit for bit). False evaluates every point every round.

    Returns:
        A ``runtime.Trace`` with engine "reference".
    """
    from ..space.sensors import Environment

    if rounds < 1:
        raise ScenarioError(f"rounds must be at least 1, got {rounds}", key="rounds")
    environment = environment if environment is not None else Environment()
    rng = rng if rng is not None else np.random.default_rng(0)
    period = float(getattr(medium, "period", 1.0))
    trace = Trace(engine="reference", info={"period": period, "rounds": rounds})
    previous: dict = {}
    hood = medium.neighbourhood()
    evaluator = _BlockedEvaluator(program, rng, blocks_of(np.asarray(hood.indptr)))
    trace.info["blocks"] = len(evaluator.blocks)
    # points whose inputs did not change keep their outputs (incremental.py)
    inc = Incremental(program, rng, evaluator) if incremental and eligible(
        program, motion=motion, watch=watch, environment=environment) else None
    for k in range(rounds):
        t = k * period
        if on_round is not None:
            moved = on_round(k, t, medium)
            if moved is not None:
                medium, hood = medium.moved(moved), None
                trace.info.setdefault("moved_before", {})[k] = np.array(medium.positions)
        if hood is None:   # rebuilt only when the points have moved
            hood = medium.neighbourhood()
        heard = previous
        dt = 0.0 if k == 0 else period
        out = inc.step(k, medium, hood, t, dt, environment) if inc is not None else None
        if out is None:
            logs = None
            if inc is not None:
                inc.sync()
                logs = []
            out = evaluator.step(medium, hood, t, dt, k == 0, environment, previous, logs)
            if inc is not None:
                inc.observe(k, hood, out, logs)
        previous = out.exports
        if watch:
            seen = trace.info.setdefault("watch", {})
            for i, snap in _watched(watch, hood, heard, out).items():
                seen.setdefault(i, []).append({**snap, "t": t})
        if motion is not None and "mov" in out.actuators:
            moved = motion.apply(medium, *out.actuators["mov"], period)
            if moved is not medium:
                medium, hood = moved, None
        rec = RoundRecord(t=t, value=out.value, positions=np.array(medium.positions),
                          actuators=out.actuators, fired=np.ones(medium.n, dtype=bool),
                          alive=np.ones(medium.n, dtype=bool))
        if record or k == rounds - 1:
            trace.rounds.append(rec)
    trace.info["medium"] = medium
    return trace


def _watched(ids, hood, heard: dict, out: RoundOutput) -> dict:
    """Snapshots of the watched points: what they heard from round k-1."""
    from ..watch import received_from, snapshot

    got = {}
    for i in ids:
        nbrs = hood.dst[hood.indptr[i]:hood.indptr[i + 1]]
        nbrs = nbrs[nbrs != i]
        got[int(i)] = snapshot(int(i), value=out.value, actuators=out.actuators, neighbours=nbrs,
                               received=received_from(heard, nbrs, _path_name))
    return got


def _path_name(key) -> str:
    """An export's alignment key as text (the path of its ``nbr`` node)."""
    return key if isinstance(key, str) else "/".join(map(str, key)) if isinstance(
        key, tuple) else str(key)
