"""The discrete kernel: the event loop that turns the VM into a swarm.

Time advances from instant to instant (clocks.py). At each instant, in
this order:

1. the physics moves the bodies from the previous instant (``mov``);
2. the faults due now are applied (faults.py);
3. the devices whose broadcast falls now send the exports of their last
   execution (radio.py: links, loss, packets, backoff) and the receivers
   store them in their neighbour tables (neighbourhood.py) — or, on a
   *blackboard* platform (the paper's simulator), post them where every
   current neighbour reads them;
4. the devices whose clocks fire now run the script as ONE batch: their
   neighbourhood is built from their tables (or the actual neighbourhood
   on a blackboard) with the platform's measurements, sensors are read
   through the platform's handlers (defaults for what it lacks), and the
   results — value, exports, actuators after the conflict rule — are
   applied: exports wait for the next broadcast, ``mov`` goes to the
   physics, other actuators are recorded.

The kernel talks to whatever executes the program through ``DeviceBatch``
(what one batch sees) and an *executor* with ``step(batch) ->
runtime.RoundOutput``; the VM provides one (engine.py adapts it).

Records (records.py): ``RoundRecord`` k holds every device's value after
its own k-th execution.
"""

from __future__ import annotations

import math

import numpy as np

from ..runtime import RoundOutput, Trace, UniformLag, nonzero_count
from ..space.physics import Physics, velocity_columns
from . import clocks as _clocks   # (by module: a test's patch of a loop is seen)
from .clocks import Clocks
from .faults import Schedule
from . import compiled
# (by module: a test's patch of its rule is seen; an import in the batch's
# function was paid every instant)
from . import compiled_join
from .grouping import BoardSegment, Segment, TableJoin
from .locality import inverse
from .compiled import use_compiled
from .neighbourhood import LinkMeasures, Localiser, NeighbourTable
from .records import Recorder
from .radio import Backoff, CommGraph, airtime, can_skip, deliver, layout, packets_for
from .store import SlotStore, spans, width
from .topology import BLOCK_EDGES, LazyVectors, Topology, TopologyCache, _build
from .timing import RoundTiming
from .sensing import SensorCache as _SensorCache

# Sensors every platform answers (geometry and identity of the kernel).
ALWAYS_SENSED = ("mid", "hood-radius", "area", "density")
# Sensors of the body itself, read from the physics where a platform lists
# them by name (on "*" platforms they come from the Environment, as on the
# reference side).
BODY_SENSED = ("speed", "bearing", "radius", "wall-bump")
# Observers per piece of an exact vector column (about 250 k edges at 15
# neighbours: temporaries the allocator reuses, not an edge-sized mapping).
VEC_PIECE = 1 << 14
# Static readings a kernel keeps by (sensor, rows, arguments) (``DeviceBatch.sensors``):
# a large batch's blocks and their sensors fit (61 blocks at 10^6 devices).
SENSED_KEPT = 512


def ball_measure(radius: float, dim: int) -> float:
    return {1: 2.0 * radius, 2: math.pi * radius ** 2, 3: 4.0 / 3.0 * math.pi * radius ** 3}[dim]


class _Info:
    """What the Environment may know about the devices it is read on."""

    def __init__(self, radius, weights, dim, n):
        self.radius, self.weights, self.dim, self.n = radius, weights, dim, n


class DeviceBatch:
    """The devices that fire at one instant, as the executor sees them.

    Attributes:
        n: batch size; ``rows``: global device ids; ``t``: the instant;
        ``dt``: (n,) time since each device's previous execution (its own
        clock), 0 at the first; ``first``: (n,) bool; ``hood``: a
        ``runtime.Neighbourhood`` (dst = global ids, CSR by observer).
    """

    def __init__(self, kernel, rows, t, dt, first, hood, received):
        self.kernel = kernel
        self.rows = rows
        self.n = len(rows)
        self.t = t
        self.dt = dt
        self.first = first
        self.hood = hood
        self._received = received

    def sensors(self, name: str, args: tuple = ()):
        """The platform's reading of sensor ``name`` on the batch (defaults if absent).

        A static reading (``sensing.SensorCache``'s kind) of a batch that
        recurs as the same rows array, with the same argument objects, is
        kept here between rounds and only its pokes applied again: the
        cache's own look-up (its key, a comparison of the rows) cost more
        than the reading of a synchronous round's small swarm."""
        hit = self._kept_reading(name, args)
        if hit is not None:
            return hit
        k = self.kernel
        raw = k._sense_raw(name, args, self.rows, self.t)
        self._keep_reading(name, args, raw)
        return k._poked(name, args, self.rows, raw)

    def _memo_key(self, name: str, args: tuple):
        k = self.kernel
        memo = k.__dict__.get("_sensed")
        if memo is None:
            memo = k._sensed = {}
        # (by the rows too: each block of a large batch recurs on its own, 61
        # of them at 10^6 devices; kept by sensor alone they evicted each
        # other every block, and every block read its sensors afresh)
        return memo, _reading_key(name, self.rows, args)

    def _kept_reading(self, name: str, args: tuple):
        """The reading kept for this batch's rows array and arguments (its
        pokes applied), or None."""
        k = self.kernel
        memo = k.__dict__.get("_sensed")
        if memo is None:
            return None   # (nothing kept yet)
        rows = self.rows
        hit = memo.get(_reading_key(name, rows, args))
        if hit is not None:
            h_rows, h_args, h_version, h_weights, h_layers, h_env, value = hit
            # (the weights refreshed when due, as every reading does)
            weights = k.weights_now()
            # (the arguments are the kept ones: the key holds their ids, and the
            # kept objects are held, so a live object of such an id is one)
            if (h_rows is rows and weights is h_weights and k.pos_version == h_version
                    and k.environment is h_env):
                now, kept = h_env.layers.get(h_layers[0], ()), h_layers[1]
                if len(now) != len(kept):
                    return None
                if len(kept) == 1:   # (one layer, the common case: no iterator made)
                    if now[0] is not kept[0]:
                        return None
                else:
                    for a, b in zip(now, kept):   # (the same objects, by identity)
                        if a is not b:
                            return None
                return k._poked(name, args, rows, value) if k.pokes else value
        return None

    def _keep_reading(self, name: str, args: tuple, raw) -> None:
        """Keep ``raw`` (before pokes) for this batch's rows array and
        arguments where it is a static reading (``_static_reading``)."""
        k = self.kernel
        rows = self.rows
        kept = _static_reading(k, name, args, rows)
        if kept is not None:
            memo, key = self._memo_key(name, args)
            held = k.__dict__.get("_sensed_rows", 0)
            if len(memo) >= SENSED_KEPT or held > 4 * k.n + (1 << 20):
                memo.clear()   # (bounded: its readings' rows at most a few swarms')
                held = 0
            k._sensed_rows = held + len(rows)
            # (kept as one read-only copy, handed out itself on every hit: no
            # view made a round; a write through it raises, never reaches a
            # later round)
            memo[key] = (rows, tuple(args), k.pos_version, k.weights_now(), kept,
                         k.environment, _frozen_copy(raw))

    def received(self, key):
        """(values over the hood's edges, valid mask) of export ``key``; None if never sent."""
        return self._received(key)

    def read_state(self, key):
        """(value over the batch, valid mask): the feedback state of ``key``."""
        return self.kernel.state.read(key, self.rows)

    def write_state(self, key, value, mask=None) -> None:
        self.kernel.state.write(key, self.rows, value, mask)

    def state_keys(self):
        return list(self.kernel.state.keys())

    def drop_state(self, key) -> None:
        """The batch's devices forget ``key`` (a feedback not reached this round)."""
        if key in self.kernel.state.valid:
            self.kernel.state.valid[key][self.rows] = False


def _static_reading(kernel, name: str, args: tuple, rows):
    """``(layers key, layers)`` of a reading ``DeviceBatch.sensors`` may keep:
    one the sensor cache would keep (``Kernel.sense_kept``'s kinds, static
    sources: no GPS fix, no body, no count weights, not time), read with
    arguments that cannot change in place (read-only arrays, as the VM's
    literals are); None otherwise."""
    p = kernel.platform
    if (name in BODY_SENSED and name in p.devices.sensors
            or not (name in ALWAYS_SENSED or p.has_sensor(name))
            or name == "coord" and p.localisation.coordinates == "global"
            or name in ("area", "density") and p.localisation.weights != "medium"
            or type(kernel.sensor_cache).read is not _SensorCache.read):
        return None
    for a in args:
        if type(a) is not np.ndarray or a.flags.writeable:
            return None
    found = kernel.sensor_cache._key(name, args, rows)
    if found is None:
        return None
    key, layers = found
    canon = kernel.environment._canonical(name, None)[0]
    return (canon, key[1]), layers


def _reading_key(name: str, rows, args: tuple) -> tuple:
    """The key a reading is kept by (``DeviceBatch._memo_key``): the sensor,
    the rows array's and the arguments' ids (none or one argument, the
    common cases, without an iterator)."""
    if not args:
        return (name, id(rows))
    if len(args) == 1:
        return (name, id(rows), id(args[0]))
    return (name, id(rows), *map(id, args))


def _all_true(a) -> bool:
    """``a.all()`` of an array by numpy's count of its nonzero items: the same
    answer, a fifth of the time on a small swarm's validity (2.5 -> 0.5 us at
    10^3) and no slower on a large one."""
    return nonzero_count(a) == a.size


def _read_only(v):
    """A kept reading handed out again: a read-only view of each column (the
    kept arrays are never written, and a write through the view would
    raise, never reach a later round), not a copy (two copies of a column a
    round: 8 MB each at 10^6 devices)."""
    if isinstance(v, tuple):
        return tuple(_read_only(x) for x in v)
    out = v.view()
    out.flags.writeable = False
    return out


def _frozen_copy(v):
    """A read-only copy of a reading (each column copied, then frozen)."""
    if isinstance(v, tuple):
        return tuple(_frozen_copy(x) for x in v)
    out = np.array(v, copy=True)
    out.flags.writeable = False
    return out


def _copy_value(v):
    if isinstance(v, tuple):
        return tuple(_copy_value(x) for x in v)
    return np.array(v, copy=True)


def _reader(get):
    """A ``received`` over a segment's values as they were read."""
    def received(key):
        return get(key)
    received.fresh = True
    return received


class GroupBatch(DeviceBatch):
    """Several instants' batches as one: each segment's sensors read at its own
    instant (grouping.py)."""

    def __init__(self, kernel, segments, rows, hood, received, recurring: bool = False):
        dt = np.concatenate([s.dt for s in segments])
        first = np.concatenate([s.first for s in segments])
        super().__init__(kernel, rows, segments[-1].t, dt, first, hood, received)
        self.segments = segments
        # whether ``rows`` is an array a recurring group is handed again (its
        # static readings then kept by it, as a batch's)
        self.recurring = recurring

    def sensors(self, name: str, args: tuple = ()):
        from .grouping import _concat

        def parts(read):
            out, a = [], 0
            for s in self.segments:
                b = a + s.n
                sub = tuple(_slice_rows(x, a, b, self.n) for x in args)
                out.append(read(name, sub, s.rows, s.t))
                a = b
            return _concat(out)

        # a static reading is the same at every member's instant: read (and
        # kept) over the whole group, pokes applied to the whole group
        # (a group that recurs, as its members do, is handed the same joined
        # rows array (grouping.BoardJoin): its static readings kept as a
        # batch's are, by that array)
        if self.recurring:
            hit = self._kept_reading(name, args)
            if hit is not None:
                return hit
        k = self.kernel
        raw = k.sense_kept(name, args, self.rows, lambda: parts(k._sense_raw), poked=False)
        if raw is not None:
            if self.recurring:
                self._keep_reading(name, args, raw)
            return k._poked(name, args, self.rows, raw)
        never = getattr(k.sensor_cache, "never_kept", None)   # (a test's stand-in: none)
        if never is not None and never(name, args, self.rows):
            # (no member's reading is one the cache keeps either, a source of
            # time, say: each read straight, the cache's look-up not paid a
            # member; the same values, the cache answers them by the same read)
            def uncached(name, args, rows, t):
                return k._poked(name, args, rows, k._sense_raw(name, args, rows, t, False))
            return parts(uncached)
        return parts(k.sense)


class _Behind:
    """The executions a group's members have fired and not recorded yet, as
    ``Recorder.emit_complete`` asks for them while ``flush`` records the
    members in instant order: ``recorded()`` is the clocks' counts less one
    on every row of a member after the current one (the members' rows are
    disjoint). Made when first asked, then each member's rows put back as
    it comes up (one gather and scatter of its rows, not a swarm-sized
    indicator and subtraction a member); made afresh if a clock moved."""

    def __init__(self, clocks, segments):
        self.clocks, self.segments = clocks, segments
        self.i = 0
        # [clocks' serial, counts less the later members, the member they are
        # of, the count array]
        self._counts = None

    def at(self, i: int) -> None:
        self.i = i

    def recorded(self) -> np.ndarray:
        clocks, segs, i = self.clocks, self.segments, self.i
        kept = self._counts
        count = clocks.count
        if kept is None or kept[0] != clocks.serial or kept[3] is not count or kept[2] > i:
            b = np.zeros(count.shape[0], dtype=np.int64)
            for later in segs[i + 1:]:
                b[later.rows] = 1
            kept = self._counts = [clocks.serial, count - b, i, count]
        out = kept[1]
        while kept[2] < i:   # (the members since come up: no longer behind)
            kept[2] += 1
            rows = segs[kept[2]].rows
            out[rows] = count[rows]
        return out


def _slice_rows(v, a, b, n):
    """Rows [a, b) of a value over the batch's ``n`` rows (others as they are)."""
    if isinstance(v, tuple):
        return tuple(_slice_rows(x, a, b, n) for x in v)
    arr = np.asarray(v)
    return arr[a:b] if arr.ndim and arr.shape[0] == n else v


class Kernel:
    """A swarm of devices running one program on one platform.

    Args:
        executor: has ``step(batch: DeviceBatch) -> RoundOutput``.
        positions: (n, d) initial true positions.
        platform: a ``platforms.Platform``.
        radius: communication range (default: the platform's).
        weights: (n,) measure weights of the initial devices (for
            ``localisation.weights = "medium"``).
        weights_fn: ``positions, alive -> weights`` to recompute weights
            after motion or faults (None: count estimate when needed).
        manifold: walls, obstacles, line of sight (None: unbounded).
        environment: a ``space.sensors.Environment``.
        rng: the one generator every random choice draws from.
        faults: events (faults.py).
        record: "all" rounds or "final" only.
        ids: the user device of each row (rows in the kernel's own order,
            ``locality``), or None: rows are the user's devices.
    """

    def __init__(self, executor, positions, *, platform, radius=None, weights=None,
                 weights_fn=None, manifold=None, environment=None, rng=None, faults=(),
                 record="all", distribution=None, ids=None):
        from ..space.sensors import Environment

        self.executor = executor
        # the user device of each row (``locality``: rows in space order), or
        # None: rows are the user's devices; ``positions`` and ``weights`` come
        # in the kernel's order, records and sensor indices go out in the user's
        self.ids = ids
        self.user_rows = None if ids is None else inverse(ids)
        self.distribution = distribution   # kernel.distribution.Distribution, or None
        self.platform = p = platform
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.schedule = Schedule(faults)
        pos0 = np.atleast_2d(np.asarray(positions, dtype=float))
        n0, self.dim = pos0.shape
        self.n = n = n0 + self.schedule.added
        self.n_started = n0
        self.positions = np.zeros((n, self.dim))
        self.positions[:n0] = pos0
        self.alive = np.zeros(n, dtype=bool)
        self.alive[:n0] = True
        self.radius = float(p.comm.range if radius is None else radius)
        self.manifold = manifold
        self.environment = environment if environment is not None else Environment()
        from .sensing import SensorCache

        self.sensor_cache = SensorCache(self.environment)   # static readings (sensing.py)
        self.record_mode = record
        self.weights_fn = weights_fn
        self.weights = np.full(n, ball_measure(self.radius / 2, self.dim))
        if weights is not None:
            self.weights[:n0] = np.asarray(weights, dtype=float)
        self.est_weight = self.weights.copy()

        self.clocks = Clocks(n, p.clock, self.rng)
        self.graph = CommGraph(p.comm, self.radius, manifold, self.rng)
        self.graph.ids = ids   # (a row's links in the user's order: ``locality``)
        self.localiser = Localiser(p.localisation, self.radius, self.rng)
        # (a blackboard's table is never written: only the own slots)
        self.table = NeighbourTable(n, p.neighbours.capacity, self.dim,
                                    width=1 if p.neighbours.discovery == "blackboard" else None)
        self.blackboard = p.neighbours.discovery == "blackboard"
        self.topologies = TopologyCache()   # batch edge structure between rounds
        self._topo_by_rows: dict = {}       # id(rows) -> (rows, version, topology, batches)
        self.timing = RoundTiming(p.timing)   # exports, first dt, nbr-lag (timing.py)
        self.backoff = Backoff(n, p.comm.backoff_cap, p.comm.backoff)
        self.sizes = layout(p.name)
        self.physics = Physics(p.body, manifold, self.rng)
        self.velocity = np.zeros((n, self.dim))
        self.constraints = []   # driven devices: positions set from outside (faults.Drive)
        from .grouping import Group

        self.group = Group(n)          # deferred executions (grouping.py)
        self._groupable = None

        self.state = SlotStore(n, order="F")   # VM feedback state (read column by column)
        self.pending = SlotStore(n)    # exports of the last execution, not yet sent
        self.outbox = SlotStore(n)     # exports as last broadcast
        self.outbox_stamp = np.full(n, np.nan)
        self.busy_until = np.full(n, -np.inf)
        # no device's radio is busy past this (``_busy_after``): a broadcast
        # instant later than it reads no device's ``busy_until``
        self._busy_max = -math.inf
        self.pokes: dict = {}          # (sensor, index) -> (mask over devices, value)
        self.actuators = SlotStore(n)
        self.value = SlotStore(n)
        self.t = 0.0
        self.physics_t = 0.0
        self.pos_version = 0           # bumped whenever a body moves
        self.weights_version = 0 if weights is not None else -1
        self.weights_time = 0.0
        self.round_base = np.zeros(n, dtype=np.int64)   # newcomers' first round index
        self.based = False   # whether some round_base is not 0 (else it is not added)
        self.rounds = 1
        self.stats = {"messages": 0, "packets": 0, "receipts": 0, "skipped_busy": 0,
                      "backoff_skips": 0, "batches": 0, "executions": 0, "dropped_capacity": 0,
                      "groups": 0}
        self.trace = Trace(engine="vm", info={"platform": p.name})
        self.recorder = Recorder(self)
        self.clocks.start(np.arange(n0), 0.0)

    # ------------------------------------------------------------ running
    def run(self, rounds: int, progress=None) -> Trace:
        """Run until every live device has executed ``rounds`` times.
        ``progress(done, rounds)`` is called whenever the slowest live
        device completes a round (a progress bar's feed)."""
        self.clocks.set_limit(None, np.maximum(rounds - self.round_base, 1))
        # (the clocks' and the expiry's compiled loops follow the backend, as
        # delivery's do, by compiled's own rule: they run only where numba
        # is, even where delivery's loop is forced on as Python)
        self.clocks.compiled = self.table.compiled = compiled.use_compiled(self._backend(),
                                                                           self.n)
        self.outbox.compiled = self.clocks.compiled
        self.rounds = rounds
        self._done = None
        shown = -1
        clocks = self.clocks
        while True:
            done = self._rounds_done(rounds)
            if progress is not None and done != shown:
                shown = done
                progress(min(done, rounds), rounds)
            if done >= rounds:
                break
            t = clocks.next_instant()
            sched = self.schedule
            if sched.pos < len(sched.events):   # (``Schedule.next_time``: an event left)
                t = min(t, sched.events[sched.pos].t)
            if not math.isfinite(t):
                break
            self.instant(t)
        self.flush()
        self._finish()
        self.trace.info.update(self.stats)
        self.trace.info["rounds"] = rounds
        return self.trace

    _done = None       # rounds the slowest live device has executed (None: to count)
    _at_done = 0       # live devices at that count
    _live = 0          # live devices when counted

    def _rounds_done(self, rounds: int) -> int:
        """The rounds the slowest live device has executed (``rounds`` when none
        is live). Counted once and kept: it moves only when the last devices
        at that count fire (``_fired``) or a fault changes who is live."""
        if self._tally is not None:
            self._settle()
        if self._done is None:
            live = self.alive
            if self.clocks.compiled:   # (one pass: no temporaries over the swarm)
                least, at, n = _clocks.slowest(self.clocks.count, self.round_base, live,
                                                  self.based)
                if not n:
                    return rounds
                self._done, self._at_done, self._live = int(least), int(at), int(n)
                return self._done
            if not live.any():
                return rounds
            c = (self.clocks.count + self.round_base)[live]
            self._done = int(c.min())
            self._at_done = int(np.count_nonzero(c == self._done))
            self._live = int(c.shape[0])
        return self._done

    # the rows whose hits at the slowest count the clocks tally as they fire
    # them (``Clocks.watch``), not yet settled
    _tally = None

    def _fired(self, rows: np.ndarray) -> None:
        """``rows`` are about to execute: the slowest count may move on."""
        if self._tally is not None:
            self._settle()
        if self._done is not None:
            if len(rows) == self._at_done == self._live:
                # the whole live swarm fires, all at the slowest count (the
                # rows due are distinct running devices, and running is live)
                self._done += 1
                return
            if not self.based and self.clocks.fires_compiled():
                # (how many are at the slowest count is counted by the clocks'
                # loop as it fires the rows, where each row's count is read
                # anyway: a gather of the counts here costs a cache miss a
                # row; numpy's fire gathers them after this one, at no miss)
                self.clocks.watch = self._done
                self.clocks.tally = None
                self._tally = rows
                return
            c = self.clocks.count[rows]
            if self.based:   # (no round base: every one 0, not gathered and added)
                c = c + self.round_base[rows]
            self._hits(rows, int(np.count_nonzero(c == self._done)))

    def _settle(self) -> None:
        """The tallied rows' hits at the slowest count taken into it (counted
        now where the clocks have not fired them)."""
        rows, self._tally = self._tally, None
        got, clocks = self.clocks.tally, self.clocks
        clocks.watch, clocks.tally = -1, None
        if self._done is None:
            return   # (a fault since: counted afresh)
        if got is not None and got[0] is rows:
            hits = got[1]
        else:
            hits = int(np.count_nonzero(clocks.count[rows] == self._done))
        self._hits(rows, hits)

    def _hits(self, rows: np.ndarray, hits: int) -> None:
        if hits == self._at_done == len(rows) == self._live:
            # the whole live swarm at the slowest count fired (synchronous)
            self._done += 1
            return
        self._at_done -= hits
        if self._at_done <= 0:
            self._done = None

    def instant(self, t: float) -> None:
        # Bodies move lazily: only when something at this instant looks at
        # them, so a synchronous platform integrates each period in one step
        # exactly as the reference's motion does.
        # Deferred executions (grouping.py) run before anything could see
        # their results: a fault, a member's broadcast, a member firing again.
        sched = self.schedule
        # (``Schedule.due``'s look without its call where no event is left)
        due = sched.due(t) if sched.pos < len(sched.events) else ()
        if due:
            self._done = None   # who is live, and their counts, may change
            self.flush()
            self.advance(t)
        for ev in due:
            ev.apply(self)
        send = self.clocks.due_send(t)
        if len(send):
            g = self.group
            if not g.segments:
                pass   # nothing deferred: nothing to run first, nothing to save
            elif self._in_group(send, t, 1) or g.full(BLOCK_EDGES):
                self.flush()
            elif self.blackboard:
                # the waiting segments read the board as it is now (grouping.Overwritten)
                board, stamps = self.timing.board(self)
                if g.kept.conflicts(send, self.pending, board):
                    self.flush()
                else:
                    g.kept.save(board, stamps, send, t)
            if not self.blackboard:
                self.advance(t)
            self.broadcast(send, t)
        fire = self.clocks.due_fire(t)
        if len(fire):
            self._fired(fire)
            self.advance(t)
            if self._can_group():
                if self._in_group(fire, t, 0):
                    self.flush()
                self._defer(fire, t)
            else:
                self.flush()
                self.execute(fire, t)
        self.t = t

    # ------------------------------------------------------------ grouping
    def _in_group(self, rows: np.ndarray, t: float, sending: int) -> bool:
        """Whether some of ``rows`` (due at ``t`` to execute, or ``sending``)
        executed in the group (``Group.has_any``). Every execution since the
        group's first one is in it, so none is where that first one is less
        than a period (a half period) before ``t``: a device is due to
        execute again no sooner, nor to send after its execution
        (``Clocks.apart``); then the rows are not looked up."""
        g = self.group
        if g.segments and t - g.segments[0].t < self.clocks.apart(t)[sending]:
            return False
        return g.has_any(rows)

    def _can_group(self) -> bool:
        """Whether executions may be deferred and run together (grouping.py)."""
        if self._groupable is None:
            self._groupable = self._static_groupable()
        # (watched devices are snapshotted batch by batch: not grouped)
        return self._groupable and not self.constraints and not self.watch

    def _static_groupable(self) -> bool:
        p = self.platform
        machine = getattr(self.executor, "machine", None)
        script = getattr(machine, "script", None)
        if (script is None or p.clock.synchronous or self.distribution is not None
                or getattr(self.executor, "trace", None) is not None):
            return False
        timing = getattr(self, "timing", None)
        if timing is not None and (timing.exports != "broadcast" or timing.first_dt_mode != "zero"
                                   or timing.nbr_lag_mode != "age"):
            # a live board changes with every execution; triple runs, the first
            # dt and the lags as dt are applied batch by batch (execute)
            return False
        if p.localisation.coordinates == "global" and p.localisation.gps_error > 0:
            return False   # a coord reading draws a GPS fix: it must happen at its instant
        from ..vm import isa

        ops = {op for _pc, op, _o in isa.instructions(script.code)}
        if isa.Op.RANDOM in ops:
            return False   # a group would draw in another order
        return not ("mov" in script.prims and p.has_actuator("mov"))

    def _defer(self, rows: np.ndarray, t: float) -> None:
        """Read the batch's inputs now; run it with the group later."""
        if self.blackboard:
            self._defer_board(rows, t)
            return
        loc = self.platform.localisation
        if loc.measure_at != "fire" and loc.coordinates != "global":
            self._defer_table(rows, t)
            return
        hood, received = self._hood(rows, t)
        if self.group.edges + hood.n_edges > BLOCK_EDGES:
            self.flush()   # a group stays within the size of one block
        dt, first = self.clocks.fire(rows, t)
        keys = set(self.outbox.keys()) | (set() if self.blackboard else set(self.table.keys))
        board = {key: received(key) for key in keys}
        self.group.add(Segment(rows, t, hood, board.get, dt, first))

    def _defer_table(self, rows: np.ndarray, t: float) -> None:
        """A table batch deferred: its structure read now and its records
        copied now into the group's columns (grouping.TableJoin), as ``_hood``
        reads them; decoded once for the whole group when it runs. (Vectors
        measured at firing and GPS fixes draw at their instant: ``_defer``
        reads those batches whole.)"""
        table = self.table
        self._table_due(t)
        topo = None   # (None: the runs read straight from the table, ``TableJoin.add_runs``)
        backend = self._backend()
        # the batch's edges (its rows' entries and own slots), counted only
        # where they decide something (the compiled join counts its runs):
        # at least one a row, at most the table's width a row
        m = None
        if compiled.may_compile(backend):
            if not compiled_join.use_compiled_join(backend, len(rows)):
                m = TableJoin.edges_of(table, rows)
                if not compiled_join.use_compiled_join(backend, m):
                    topo = self._table_topo(rows, t, due=False)
        else:
            topo = self._table_topo(rows, t, due=False)
            m = topo.n_edges
        weights = self.weights_now()
        g = self.group
        if g.edges + (len(rows) * table.width if m is None else m) > BLOCK_EDGES:
            if m is None:
                m = TableJoin.edges_of(table, rows)
            if g.edges + m > BLOCK_EDGES:
                self.flush()   # a group stays within the size of one block
        shapes = self._export_shapes()
        if g.table_join is not None and not g.table_join.fits(table, shapes):
            self.flush()   # the table's layout or an export's shape changed
            shapes = self._export_shapes()
        dt, first = self.clocks.fire(rows, t)
        g.add_table(table, topo, rows, t, dt, first, weights, shapes,
                    self.platform.localisation.weights == "medium", edges=m)

    def _export_shapes(self) -> dict:
        """The shape a table batch reads each export with (as ``_reader``)."""
        out_shapes, table_shapes = self.outbox.shapes, self.table.shapes
        return {key: out_shapes.get(key, table_shapes.get(key)) for key in self.table.keys}

    def _defer_board(self, rows: np.ndarray, t: float) -> None:
        """A blackboard batch deferred: its structure, vectors and weights read
        now, the board's values and ages when the group runs (grouping.py)."""
        topo = self._board_topo(rows)
        vec = self._fire_vectors(topo)
        weight = self._board_weights(topo)
        if self.group.edges + topo.n_edges > BLOCK_EDGES:
            self.flush()   # a group stays within the size of one block
        dt, first = self.clocks.fire(rows, t)
        self.group.add(BoardSegment(rows, t, topo, vec, weight, dt, first))

    def flush(self) -> None:
        """Run the deferred batches as one, then apply each at its instant."""
        g = self.group
        if not len(g):
            return
        segs = list(g.segments)
        if self.blackboard:
            board, stamps = self.timing.board(self)
            join = g.board_join()
            hood, received = join.read(segs, board, stamps, g.kept, self.clocks.period)
            rows = join.rows
            if len(segs) == 1:
                s = segs[0]
                out = self.executor.step(DeviceBatch(self, rows, s.t, s.dt, s.first, hood,
                                                     received))
                g.clear()
                self.stats["groups"] += 1
                self._executed(rows, s.t, hood, out)
                return
        elif g.table_join is not None:
            hood, received = g.table_join.read()
            if len(segs) == 1:   # (its own rows array: the clocks hand it out again)
                s = segs[0]
                out = self.executor.step(DeviceBatch(self, s.rows, s.t, s.dt, s.first, hood,
                                                     received))
                g.clear()
                self.stats["groups"] += 1
                self._executed(s.rows, s.t, hood, out)
                return
            rows = g.rows()
        elif len(segs) == 1:
            s = segs[0]
            out = self.executor.step(DeviceBatch(self, s.rows, s.t, s.dt, s.first, s.hood,
                                                 _reader(s.received)))
            g.clear()
            self.stats["groups"] += 1
            self._executed(s.rows, s.t, s.hood, out)
            return
        else:
            rows, hood, received = g.rows(), g.hood(), g.received()
        # (a blackboard group's rows: its joined structure's, the same array
        # while the group recurs)
        out = self.executor.step(GroupBatch(self, segs, rows, hood, received,
                                            recurring=self.blackboard))
        parts = g.split(out)
        g.clear()
        self.stats["groups"] += 1
        self.stats["batches"] += len(segs)
        self.stats["executions"] += len(rows)
        # The exports of the members (disjoint rows, read by no one before
        # the members send) are applied at once. What a finished round's
        # record reads (actuators, values, weights) is applied and recorded
        # member by member, in instant order, as the batches would have been.
        self._apply(rows, RoundOutput(value=None, exports=out.exports, actuators={}))
        behind = _Behind(self.clocks, segs)
        for i, (s, part) in enumerate(zip(segs, parts)):
            behind.at(i)
            self._actuate(s.rows, part.actuators)
            if self.platform.localisation.weights == "count":
                sizes = np.diff(s.indptr)
                self.est_weight[s.rows] = ball_measure(self.radius, self.dim) / np.maximum(sizes, 1)
            self.recorder.record(s.rows, s.t, part, behind=behind)

    def advance(self, t: float) -> None:
        """Move the bodies from the last instant to ``t`` (their mov velocities),
        then put driven devices (``faults.Drive``) where their drive says. A
        drive that ends in between hands its devices back to their own motion
        at its end, so the step is split there."""
        if not self.constraints:   # (no drive: one step, nothing to place)
            self._move_bodies(t)
            return
        ends = sorted(c.drive.end for c in self.constraints if self.physics_t < c.drive.end < t)
        for end in ends:
            self._move_bodies(end)
            self._constrain(end)
        self._move_bodies(t)
        self._constrain(t)

    def _constrain(self, t: float) -> None:
        for c in self.constraints:
            if t <= c.drive.end:
                c.place(self, t)

    _still = True   # no body has a velocity (checked again after any is set)

    def _moving(self) -> bool:
        """Whether any body has a velocity (a scan of every device only after
        one was set: a swarm that never moves never scans)."""
        if self._still:
            return False
        if self.velocity.any():
            return True
        self._still = True
        return False

    def _move_bodies(self, t: float) -> None:
        dt = t - self.physics_t
        if dt > 0 and self._moving():
            moving = self.alive & np.any(self.velocity != 0, axis=1)
            self.positions = self.physics.step(self.positions, self.velocity, dt, moving)
            self.pos_version += 1
        self.physics_t = max(self.physics_t, t)
        self.t = t

    # ------------------------------------------------------------ faults
    def kill(self, idx: np.ndarray) -> None:
        self._done = None
        self.pos_version += 1
        self.alive[idx] = False
        self.clocks.stop(idx)
        self.velocity[idx] = 0.0
        self.table.forget_device(idx)
        self.outbox.clear(idx)
        self.outbox_stamp[idx] = np.nan
        self._stamps_one = None

    def add(self, positions: np.ndarray) -> None:
        self._done = None
        m = len(positions)
        idx = np.arange(self.n_started, self.n_started + m)
        self.n_started += m
        self.positions[idx] = positions
        self.alive[idx] = True
        for store in (self.state, self.pending, self.outbox, self.actuators, self.value):
            store.clear(idx)
        self.backoff.reset(idx)
        self.outbox_stamp[idx] = np.nan
        self._stamps_one = None
        self.velocity[idx] = 0.0
        # A newcomer's records start at the round the swarm is in.
        older = self.alive & (np.arange(self.n) < idx[0])
        done = (self.clocks.count + self.round_base)[older]
        self.round_base[idx] = int(done.min()) if done.size else 0
        self.based = self.based or bool(self.round_base[idx].any())
        self.clocks.start(idx, self.t)
        self.clocks.set_limit(idx, np.maximum(self.rounds - self.round_base[idx], 1))
        self.pos_version += 1

    def fresh_program(self, idx: np.ndarray) -> None:
        """Devices ``idx`` start a newly loaded program: no state, nothing to send."""
        for store in (self.state, self.pending, self.outbox):
            store.clear(idx)
        self.outbox_stamp[idx] = np.nan
        self._stamps_one = None
        self.backoff.reset(idx)

    def displace(self, idx: np.ndarray, vector: np.ndarray) -> None:
        v = np.zeros(self.dim)
        v[: min(len(vector), self.dim)] = vector[: self.dim]
        self.positions[idx] = self.positions[idx] + v
        self.pos_version += 1

    def poke(self, sensor, index, idx, value) -> None:
        key = (sensor, index)
        mask, old = self.pokes.get(key, (np.zeros(self.n, dtype=bool), value))
        mask = mask.copy()
        mask[idx] = True
        self.pokes[key] = (mask, value)

    # ------------------------------------------------------------ sensing
    def sense(self, name: str, args: tuple, rows: np.ndarray, t: float):
        return self._poked(name, args, rows, self._sense_raw(name, args, rows, t))

    def _sense_raw(self, name: str, args: tuple, rows: np.ndarray, t: float,
                   cached: bool = True):
        """The platform's reading before pokes (``cached`` False: not asked of
        the sensor cache, for a reading it is known not to keep)."""
        p = self.platform
        gps = name == "coord" and p.localisation.coordinates == "global"
        # (a GPS fix is drawn, and the weights refreshed when due, on every
        # reading, whichever branch answers: the random stream and the
        # weights' refresh times do not depend on the branch)
        fix = self.localiser.gps(self.positions[rows]) if gps else None
        weights = self.weights_now()

        def read():
            pos = fix if gps else self.positions[rows]
            info = _Info(self.radius, weights[rows], self.dim, len(rows))
            index = rows if self.ids is None else self.ids[rows]
            return self.environment.values(name, args, pos, t, index, info)

        if name in BODY_SENSED and name in p.devices.sensors:
            value = self._body_sense(name, rows)
        elif name in ALWAYS_SENSED or p.has_sensor(name):
            if (gps or (name in ("area", "density") and p.localisation.weights != "medium")
                    or not cached):
                value = read()   # a fresh fix; count weights change in place
            else:
                value = self.sensor_cache.read(name, args, rows, (self.pos_version, weights), read,
                                               self._read_swarm(name, args, t, weights))
        else:  # the default result for a device the platform lacks
            value = tuple(np.zeros(len(rows)) for _ in range(self.dim)) if name == "coord" \
                else np.zeros(len(rows))
        return value

    def sense_kept(self, name: str, args: tuple, rows: np.ndarray, parts, poked: bool = True):
        """A group's reading of a static sensor (sensing.py) over all its rows at
        once, kept between groups like a batch's; None when the reading is not
        one that may be kept (then every segment reads at its own instant).
        ``parts()``: the segments' readings before pokes (on a miss)."""
        p = self.platform
        if (name in BODY_SENSED and name in p.devices.sensors
                or not (name in ALWAYS_SENSED or p.has_sensor(name))
                or name == "coord" and p.localisation.coordinates == "global"
                or name in ("area", "density") and p.localisation.weights != "medium"):
            return None
        read_kept = getattr(self.sensor_cache, "read_kept", None)   # (a test's stand-in: none)
        if read_kept is None:
            return None
        weights = self.weights_now()
        value = read_kept(name, args, rows, (self.pos_version, weights), parts,
                          self._read_swarm(name, args, self.t, weights))
        if value is None or not poked:
            return value   # (``poked`` False: before pokes)
        return self._poked(name, args, rows, value)

    def _read_swarm(self, name: str, args: tuple, t: float, weights: np.ndarray):
        """``compute_all`` of a static reading (sensing.SensorCache): sensor
        ``name`` read on every device started so far (a newcomer's start
        moves the positions' version, so the reading is made again). Only
        asked for when the reading may be kept, so ``args`` is empty or one
        channel column whose rows all name the same channel."""
        def read():
            m = self.n_started
            sub = tuple(np.full(m, np.asarray(a, dtype=float).flat[0]) for a in args)
            # (the weights are read by the defaults alone, which never write
            # them; the positions are copied only for a sensor with sources,
            # whose user code might: 24 MB of fresh pages a sensor at 10^6)
            info = _Info(self.radius, _read_only(weights[:m]), self.dim, m)
            pos = self.positions[:m]
            pos = pos.copy() if self.environment.sourced(name) else _read_only(pos)
            index = np.arange(m) if self.ids is None else self.ids[:m]
            return self.environment.values(name, sub, pos, t, index, info)
        return read

    def _poked(self, name: str, args: tuple, rows: np.ndarray, value):
        """A reading with the pokes (faults.Poke) of its sensor applied."""
        if not self.pokes:
            return value
        index = None
        if args:
            a = np.asarray(args[0])
            index = int(a.flat[0]) if a.size else None
        poke = self.pokes.get((name, index)) or self.pokes.get((name, None))
        if poke is not None:
            mask, v = poke
            m = mask[rows]
            if m.any():
                value = np.where(m, float(v), value) if not isinstance(value, tuple) else value
        return value

    def _body_sense(self, name: str, rows: np.ndarray) -> np.ndarray:
        """Sensors of the robot's own body (a hardware platform lists them)."""
        v = self.velocity[rows]
        if name == "speed":
            return np.sqrt(np.einsum("ij,ij->i", v, v))
        if name == "bearing":   # heading of the motion, radians
            return np.arctan2(v[:, 1], v[:, 0]) if self.dim > 1 else np.zeros(len(rows))
        if name == "radius":
            return np.full(len(rows), float(self.platform.body.radius))
        bumped = self.physics.bumped
        return bumped[rows].astype(float) if bumped is not None else np.zeros(len(rows))

    def weights_now(self) -> np.ndarray:
        """Measure weights: the medium's (recomputed after motion) or the count estimate."""
        if self.platform.localisation.weights != "medium":
            return self.est_weight
        if self.weights_version == self.pos_version or self.weights_fn is None:
            return self.weights   # (not stale: nothing to refresh, whenever due)
        # Free-running devices move at every instant; the weights (a Voronoi
        # decomposition of the whole swarm) are refreshed once per period,
        # as often as any device could notice. Synchronous: every round.
        due = self.platform.clock.synchronous or \
            self.t - self.weights_time >= self.platform.clock.period - 1e-12
        if due or self.weights_version < 0:
            self.weights = np.asarray(self.weights_fn(self.positions, self.alive), dtype=float)
            self.weights_version = self.pos_version
            self.weights_time = self.t
        return self.weights

    # ------------------------------------------------------------ radio
    def broadcast(self, send: np.ndarray, t: float) -> None:
        """The devices ``send`` broadcast the exports of their last execution."""
        self.clocks.sent(send)
        tx = self._transmitting(send, t)
        if len(tx) == 0:
            return
        comm = self.platform.comm
        air = self._airtime(comm)
        if math.isinf(comm.packet_bytes):
            k = 1   # (packets_for's answer whatever the exports' size)
        else:
            numbers = sum(width(self.pending.shapes[k]) for k in self.pending.keys())
            coords = self.dim if self.platform.localisation.coordinates == "global" else 0
            k = packets_for(numbers, comm, coords * self.sizes["coordinate"], self.sizes)
        script_pkt = None
        if self.distribution is not None:
            script_pkt = self.distribution.outgoing(tx, t)
            k_each = np.full(len(tx), k)
            k_each += script_pkt >= 0
            # on air for its packets (a script packet adds one)
            busy = t + k_each * air
            self.busy_until[tx] = busy
            self._busy_after(float(busy.max(initial=-math.inf)))
            packets = int(k_each.sum())
        else:
            if air:   # (no airtime: never busy at a later instant, nothing to keep)
                busy = t + k * air
                self.busy_until[tx] = busy
                self._busy_after(float(busy))
            packets = k * len(tx)
        if not (self._exchangeable() and self.outbox.exchange_keys(self.pending, tx)):
            self.outbox.copy_keys(self.pending, tx)
        at = spans(tx) or tx   # (the whole swarm: a slice, no gather)
        # (a synchronous swarm's one time, the clocks' owed write: a fill)
        stamp = self.clocks.last_fire_over(at)
        self.outbox_stamp[at] = stamp
        # (every device's stamp that one time, not NaN: ``_board_lag`` reads it)
        self._stamps_one = (stamp if type(stamp) is float and stamp == stamp
                            and type(at) is slice and at.start == 0 and at.stop
                            and at.stop == self.outbox_stamp.shape[0] else None)
        self.stats["messages"] += len(tx)
        self.stats["packets"] += packets
        if not self.blackboard:
            self._deliver(tx, t, np.full(len(tx), k), script_pkt)
        elif script_pkt is not None:   # the blackboard: everyone in range hears
            q, j, _d = self.graph.links(self.positions, self.alive, tx, self._links_version())
            self.fresh_program(self.distribution.heard(j, tx[q], script_pkt[q], t))

    _air = (None, 0.0)   # (comm, its airtime of one packet): ``_airtime``

    def _airtime(self, comm) -> float:
        """``airtime(1, comm)``, kept while the platform's comm (frozen) is the same."""
        kept = self._air
        if kept[0] is not comm:
            kept = self._air = (comm, airtime(1, comm))
        return kept[1]

    def _exchangeable(self) -> bool:
        """Whether a broadcast may hand the pending exports to the outbox by
        exchanging the stores' blocks (``SlotStore.exchange_keys``), the
        pending store left with the outbox's old ones: nothing reads a
        device's pending exports before its next execution rewrites them
        (it sends once per execution; no live board reads them, no deferred
        execution waits to write them, no program version installs)."""
        return (self.timing.exports != "live" and self.distribution is None
                and not self.group.segments)

    def _transmitting(self, send: np.ndarray, t: float) -> np.ndarray:
        """The senders that go on air: not backing off, radio not busy (``send``
        itself when all do)."""
        if self.backoff.enabled:   # only backoff asks whether the exports changed
            changed = self._changed(send)
            if self.distribution is not None:   # a helper never backs off
                changed |= self.distribution.helping_until[send] >= t
            go = self.backoff.decide(send, changed)
            self.stats["backoff_skips"] += int((~go).sum())
            if self._busy_max <= t:   # (every radio free: none read)
                return send[go]
            free = self.busy_until[send] <= t
            self.stats["skipped_busy"] += int((go & ~free).sum())
            return send[go & free]
        if not self._airtime(self.platform.comm):
            return send   # no airtime: never busy at a later instant than it sent
        if self._busy_max <= t:
            # every radio free by ``t`` (the common case: a radio is busy
            # for milliseconds, a device sends once a period): no gather of
            # the senders' ``busy_until``, whose lines a 10^4 swarm's table
            # traffic has evicted (~30 us an instant in a run)
            return send
        free = self.busy_until[send] <= t
        if free.all():
            return send
        self.stats["skipped_busy"] += int((~free).sum())
        return send[free]


    def _busy_after(self, until: float) -> None:
        """A radio is now busy until ``until``: the bound of them all follows
        (a NaN, never below ``t``, disables the bound)."""
        if not until <= self._busy_max:
            self._busy_max = until if until == until else math.inf

    def _changed(self, send: np.ndarray) -> np.ndarray:
        """Whether each sender's exports differ from what it last broadcast."""
        changed = np.zeros(len(send), dtype=bool)
        for key in self.pending.keys():
            a, va = self.pending.blocks[key][send], self.pending.valid[key][send]
            if key not in self.outbox.blocks or self.outbox.shapes[key] != self.pending.shapes[key]:
                changed |= True
                continue
            b, vb = self.outbox.blocks[key][send], self.outbox.valid[key][send]
            same = (va == vb) & (~va | np.all((a == b) | (np.isnan(a) & np.isnan(b)), axis=1))
            changed |= ~same
        never = np.isnan(self.outbox_stamp[send])
        return changed | never

    def _deliver(self, tx: np.ndarray, t: float, packets: np.ndarray, script_pkt=None) -> None:
        if script_pkt is None and (self._deliver_compiled(tx, t, packets)
                                   or self._deliver_static(tx, t, packets)):
            return
        q, j, d, link = self.graph.links(self.positions, self.alive, tx, self._links_version(),
                                         ids=True)
        ok = deliver(self.graph, self.platform.comm, tx, q, d, packets, self.rng)
        if script_pkt is not None:
            # the script packet travels on its own: lost or heard independently
            # of the export packets (every packet's header carries the version)
            got = deliver(self.graph, self.platform.comm, tx, q, d, np.ones(len(tx), np.int64),
                          self.rng) & (script_pkt[q] >= 0)
            any_ = ok | got
            pkt = np.where(got, script_pkt[q], -1)[any_]
            self.fresh_program(self.distribution.heard(j[any_], tx[q[any_]], pkt, t))
        if not ok.all():
            heard = np.flatnonzero(ok)
            q, j = q[heard], j[heard]
            if link is not None:
                link = (link[0], link[1][heard], link[2])
        self._receive(tx, t, q, j, link)

    def _receive(self, tx: np.ndarray, t: float, q: np.ndarray, j: np.ndarray, link) -> None:
        """The heard messages (sender row ``q``, receiver ``j``, link ids
        ``link`` or None) stored in the neighbour tables."""
        s = tx[q]
        loc = self.localiser
        pos = self.positions
        # measurements are drawn in link order (the random stream's order);
        # the messages stay in it: the table admits each receiver's in
        # arrival order and finds known neighbours by their link
        if self.platform.localisation.coordinates == "global":
            fix = loc.gps(pos[tx])
            vec = fix[q]   # the sender's global fix; made relative at the receiver's execution
        else:
            def all_true():
                return self._link_vectors(link[0])

            # measured into the table's records, in link order
            vec = LinkMeasures(loc, lambda: np.take(pos, s, axis=0) - np.take(pos, j, axis=0),
                               len(q), None if link is None else (link[0], link[1], all_true))
        expires, payload = self._sent(tx, t)
        # what is sent is the sender's: over the senders, each message its sender's row
        stored = self.table.receive(j, s, t, self.outbox_stamp[tx], expires, vec,
                                    self.est_weight[tx], payload, links=link, via=q,
                                    compiled=use_compiled(self._backend(), len(q)))
        n_stored = int(np.count_nonzero(stored))
        self.stats["receipts"] += n_stored
        self.stats["dropped_capacity"] += len(stored) - n_stored

    def _static_links(self):
        """(token, indptr, link ends) of the swarm's static link graph when an
        instant's messages are measured on it by geometry (a ranging platform
        in 2-D, a disc radio, nothing moving); else None."""
        version = self._links_version()
        if (version is None or self.platform.comm.model == "probabilistic"
                or not self.localiser.by_geometry(self.dim)):
            return None
        token, indptr, j_all, _d = self.graph.static(self.positions, self.alive, version)
        return token, indptr, j_all

    def _deliver_static(self, tx: np.ndarray, t: float, packets: np.ndarray) -> bool:
        """``_deliver`` of an instant on a static ranging swarm (where the
        compiled loops would apply) by numpy: the candidate links' arrivals
        drawn, then the heard ones' link ids; when every one's slot is known
        (the common case) their receivers are their slots' rows and they are
        stored at once (``NeighbourTable._store_known``, as ``receive``
        stores them), else they are received as ``_deliver`` receives them.
        The same draws in the same order. False (nothing done, nothing
        drawn) where it does not apply."""
        static = self._static_links()
        if static is None:
            return False
        token, indptr, j_all = static
        comm, loc = self.platform.comm, self.localiser
        lo = np.take(indptr, tx)
        lens = np.take(indptr, tx + 1)
        lens -= lo
        ends = np.cumsum(lens)
        q = np.repeat(np.arange(len(tx)), lens)
        ok = deliver(self.graph, comm, tx, q, None, packets, self.rng)
        heard = np.flatnonzero(ok)
        q = np.take(q, heard)
        # each heard message's link: its sender's first link id, on by its
        # place among the candidates (as ``CommGraph.links`` numbers them)
        lo -= ends - lens
        sel = np.take(lo, q)
        sel += heard
        m = len(q)
        if m == 0:
            return True
        table = self.table
        size = len(j_all)
        slot = np.take(table._link_cache((token, None, size)), sel)
        if slot.min() < 0:   # a new neighbour (or one not seen on this graph)
            self._receive(tx, t, q, np.take(j_all, sel), (token, sel, size))
            return True

        def all_true():
            return self._link_vectors(token)

        expires, payload = self._sent(tx, t)
        rows = table._records(expires, self.outbox_stamp[tx], self.est_weight[tx], payload, None)
        plan = loc.link_draws(m, (token, sel, all_true))
        # (a known neighbour's slot is in its receiver's row of the table)
        table._store_known(slot, q, rows, None, plan, loc, None)
        self.stats["receipts"] += m
        return True

    def _sent(self, tx: np.ndarray, t: float):
        """(expiry, payload) of what senders ``tx`` send at ``t``, over them."""
        return self._expiry(tx, t), self._payload(tx)

    def _expiry(self, tx: np.ndarray, t: float) -> np.ndarray:
        """When the entries of senders ``tx``'s messages at ``t`` expire, over them."""
        # The entry's own timeout: the platform's, or — for a sender backing
        # off — long enough that one lost message does not drop it (per
        # sender, then to its messages).
        period = self.clocks.period[tx]
        if self.backoff.enabled:
            gap = 2 * (self.backoff.interval(tx) + 1) * period
        else:   # (R = 1: four periods, the same product)
            gap = period * 4
        expires = np.maximum(self.platform.neighbours.timeout, gap)
        expires += t
        return expires

    def _expiry_compiled(self, tx: np.ndarray, t: float) -> np.ndarray:
        """``_expiry`` by one compiled loop (``compiled.expiry``: the same
        terms in the same order), not eight numpy calls and their
        temporaries an instant; numpy's where the loop does not apply."""
        period, b = self.clocks.period, self.backoff.b
        rounds = self.backoff._table
        if (tx.dtype != np.int64 or period.dtype != np.float64
                or (self.backoff.enabled and rounds is None)):
            return self._expiry(tx, t)
        out = np.empty(len(tx))
        compiled.expiry(tx, period, b, rounds if rounds is not None else b[:0],
                        self.backoff._lo, bool(self.backoff.enabled),
                        float(self.platform.neighbours.timeout), float(t), out)
        return out

    def _payload(self, tx: np.ndarray) -> dict:
        """What senders ``tx`` send, per export key (values, validity) over them."""
        outbox = self.outbox
        return {key: (_rows_of(outbox.blocks[key], tx), outbox.valid[key][tx])
                for key in outbox.keys()}

    def _deliver_compiled(self, tx: np.ndarray, t: float, packets: np.ndarray) -> bool:
        """``_deliver`` of an instant on a static ranging swarm by two
        compiled loops over the senders' links (``compiled.arrivals``, then
        ``compiled.store_links``): the same draws in the same order
        (arrivals, then the heard messages' noise), the same table. The
        messages it finds no slot for (new neighbours) are then received as
        ``_deliver`` receives them. False (nothing done, nothing drawn)
        where it does not apply."""
        backend = self._backend()
        if not compiled.may_compile(backend):   # (a numpy backend: asked once, cheaply)
            return False
        if not compiled.trig_agrees():   # (the loops' bearing draws would round otherwise)
            return False
        static = self._static_links()
        if static is None:
            return False
        token, indptr, j_all = static
        comm, loc = self.platform.comm, self.localiser
        if tx.dtype == np.int64 and packets.dtype == np.int64:
            # the senders' links and the most and fewest packets, by one loop
            counts = np.empty(3, dtype=np.int64)
            compiled.links_of(tx, indptr, packets, counts)
            n_links, kmax, fewest = counts.tolist()
        else:
            n_links = int(np.take(indptr, tx + 1).sum() - np.take(indptr, tx).sum())
            kmax, fewest = int(packets.max(initial=1)), int(packets.min(initial=1))
        if not use_compiled(backend, n_links):
            return False
        buf = self._delivery_buffers(len(tx), n_links)
        ok = buf["ok"]
        if n_links == 0:
            return True
        if comm.tx_loss > 0 or comm.rx_loss > 0:   # (else every message arrives, nothing drawn)
            single = fewest >= kmax
            # (the last reach draws, read by no compiled model, jumped over
            # where the generator can jump: the same stream, ~2 % of a run)
            skip = can_skip(self.rng)
            m = compiled.arrivals(self.rng, tx, indptr, packets, kmax, single,
                                  float(comm.tx_loss), float(comm.rx_loss), ok, buf["txd"],
                                  buf["u"], not skip)
            if skip:   # (``radio.skip``, whose question is answered)
                self.rng.bit_generator.advance(n_links)
        else:
            ok[:n_links] = True
            m = n_links
        if m == 0:
            return True

        def all_true():
            return self._link_vectors(token)

        expires = self._expiry_compiled(tx, t)
        table = self.table
        size = len(j_all)
        # the senders' record rows read from the outbox by one loop (numpy's
        # gathers where it does not apply)
        rows = (table.sender_rows(tx, expires, self.outbox_stamp, self.est_weight,
                                  self.outbox.blocks, self.outbox.valid)
                if tx.dtype == np.int64 else None)
        if rows is None:
            rows = table._records(expires, self.outbox_stamp[tx], self.est_weight[tx],
                                  self._payload(tx), None)
        geometry = loc.geometry(token, all_true)
        theta = math.radians(loc.loc.bearing_error_deg)
        z, c, s, link, via = (buf[k] for k in ("z", "c", "s", "link", "via"))
        n_miss = compiled.store_links(loc.rng, m, tx, indptr, j_all, ok,
                                      table._link_cache((token, None, size)), table.record, rows,
                                      table.soonest, geometry, theta, loc.floor,
                                      table.fields["vec"].start, z, c, s, link, via, buf["slot"],
                                      buf["miss"])
        stored = m - n_miss
        if n_miss:   # (new neighbours: each one's link, sender and draws by its number)
            mi = buf["miss"][:n_miss]
            mq, ml = np.take(via, mi), np.take(link, mi)
            rotate = theta > 0
            vec = loc.vectors((geometry, ml, np.take(z, mi), np.take(c, mi) if rotate else None,
                               np.take(s, mi) if rotate else None, loc.floor))
            got = table.receive(np.take(j_all, ml), np.take(tx, mq), t, self.outbox_stamp[tx],
                                expires, vec, self.est_weight[tx], self._payload(tx),
                                links=(token, ml, size), via=mq)
            stored += int(np.count_nonzero(got))
        self.stats["receipts"] += stored
        self.stats["dropped_capacity"] += m - stored
        return True

    def _delivery_buffers(self, senders: int, links: int) -> dict:
        """The compiled delivery's work arrays, kept between instants (grown
        by half): a fresh one per instant would be memory the caches have
        not seen. Every entry is written before it is read."""
        buf = getattr(self, "_dbuf", None)
        if buf is None or len(buf["txd"]) < senders or len(buf["ok"]) < links:
            grow = 1 if buf is None else 1.5
            s = max(senders, int(grow * (0 if buf is None else len(buf["txd"]))))
            k = max(links, int(grow * (0 if buf is None else len(buf["ok"]))))
            buf = self._dbuf = {"txd": np.empty(s), "ok": np.empty(k, dtype=bool),
                                "z": np.empty(k), "c": np.empty(k), "s": np.empty(k),
                                "u": np.empty(k),
                                **{n: np.empty(k, dtype=np.int64)
                                   for n in ("link", "via", "slot", "miss")}}
        return buf

    def _link_vectors(self, token) -> np.ndarray:
        """True sender - receiver vectors of every link of the graph ``token``."""
        a, b = self.graph.link_ends(token)
        v = np.take(self.positions, a, axis=0)
        v -= np.take(self.positions, b, axis=0)   # (in place: one graph-sized array fewer)
        return v

    def _backend(self):
        """The VM backend's name (``vm.backends``), None if not one machine's:
        delivery's compiled loop follows it (``compiled.use_compiled``)."""
        return getattr(getattr(self.executor, "machine", None), "backend", None)

    # ------------------------------------------------------------ execution
    def _run_block(self, sub, t: float, dt, first, hood, received):
        """The script's round on one block (or a one-block batch) ``sub``: its
        lags set, its output (watched where asked)."""
        timing, step = self.timing, self.executor.step
        if timing.nbr_lag_mode == "period":   # (``RoundTiming.lag``'s one case)
            timing.lag(hood, dt)
        if timing.runs == 1:   # (one run: no closure for the policy to call)
            out = step(DeviceBatch(self, sub, t, dt, first, hood, received))
        else:
            out = timing.step(lambda d, f: step(
                DeviceBatch(self, sub, t, d, f, hood, received)), dt, first)
        if self.watch:
            self._watch(sub, t, hood, received, out)
        return out

    def execute(self, rows: np.ndarray, t: float) -> None:
        """Run the script once on the devices ``rows`` firing at ``t``."""
        if self.distribution is None:
            # a large batch runs in blocks of edges (topology.BLOCK_EDGES); every
            # block is read before any runs and applied after all ran, so no
            # block sees another's results, as in one batch
            parts = self._hood(rows, t, blocked=True)
            dt, first = self._fire(rows, t)
            if len(parts) == 1:   # (the batch's own array: what the clocks know it by)
                _sub, _b, hood, received = parts[0]
                self._executed(rows, t, hood, self._run_block(rows, t, dt, first, hood,
                                                              received))
                return
            outs = [self._run_block(sub, t, dt[b0:b1], first[b0:b1], hood, received)
                    for sub, (b0, b1), hood, received in parts]
            last = len(parts) - 1
            # (the blocks are the batch's rows: under their limits when it is)
            below = last > 0 and self.clocks.below_limit(rows)
            for i, ((sub, _b, hood, _r), out) in enumerate(zip(parts, outs)):
                self._executed(sub, t, hood, out, emit=i == last, below=below)
            self.stats["batches"] -= len(parts) - 1   # one batch, however many blocks
            return
        # one batch per installed program version; devices without one idle
        from .distribution import VersionView

        dt_all, first_all = self._fire(rows, t)
        version = self.distribution.installed[rows]
        for v in np.unique(version[version >= 0]):
            sel = version == v
            sub = rows[sel]
            hood, received = self._hood(sub, t)
            self.timing.lag(hood, dt_all[sel])
            # (a newly installed program starts from empty state: fresh_program)
            ex = self.distribution.versions[v].executor
            out = self.timing.step(lambda d, f: VersionView(
                DeviceBatch(self, sub, t, d, f, hood, received), int(v)).step_with(ex),
                dt_all[sel], first_all[sel])
            self._watch(sub, t, hood, received, out)
            self._executed(sub, t, hood, out)
        idle = rows[version < 0]
        if len(idle):
            self._record(idle, t, None)

    watch = frozenset()   # device ids whose executions are kept (eval --watch)

    def _watch(self, rows, t, hood, received, out) -> None:
        """Keep the watched devices' executions of this batch (off the hot
        path: nothing happens unless a device is watched)."""
        if not self.watch:
            return
        from ..watch import snapshot

        for r in np.flatnonzero(np.isin(rows, list(self.watch))):
            e0, e1 = int(hood.indptr[r]), int(hood.indptr[r + 1])
            nbrs = [int(hood.dst[e]) for e in range(e0, e1)]   # global ids
            heard = {}
            for key in out.exports:
                got = received(key)
                if got is None or got[0] is None:
                    continue
                values, valid = got
                vals = {nbrs[e - e0]: _edge_value(values, e) for e in range(e0, e1)
                        if bool(np.asarray(valid)[e]) and not bool(hood.is_self[e])}
                if vals:
                    heard[f"slot {key}"] = vals
            snap = snapshot(int(r), value=out.value, actuators=out.actuators,
                            neighbours=nbrs, received=heard)
            snap["neighbours"] = sorted(j for j in nbrs if j != int(rows[r]))
            snap["t"] = float(t)
            self.trace.info.setdefault("watch", {}).setdefault(int(rows[r]), []).append(snap)

    def _fire(self, rows, t, hood=None):
        """Clock the batch: (dt, first) as the timing policy gives them."""
        dt, first = self.clocks.fire(rows, t)
        if self.timing.first_dt_mode != "zero":   # (the periods gathered only when used)
            dt = self.timing.first_dt(dt, first, self.clocks.period[rows])
        if hood is not None:
            self.timing.lag(hood, dt)
        return dt, first

    def _executed(self, rows, t, hood, out, emit: bool = True, below: bool = False) -> None:
        self.stats["batches"] += 1
        self.stats["executions"] += len(rows)
        self._apply(rows, out)
        if self.platform.localisation.weights == "count":
            sizes = np.diff(hood.indptr)
            self.est_weight[rows] = ball_measure(self.radius, self.dim) / np.maximum(sizes, 1)
        self.recorder.record(rows, t, out, emit, below=below)   # (``_record``'s call)

    def _hood(self, rows: np.ndarray, t: float, blocked: bool = False):
        """The batch's neighbourhood and its ``received`` reader; ``blocked``:
        a list of (rows, (b0, b1), hood, received) of its blocks instead.

        The edge structure is kept between rounds (topology.py) while the
        links or tables it came from are unchanged; the measurements and
        received values are read into edge order every batch."""
        if blocked and self.blackboard:
            got = self._steady_hood(rows, t)
            if got is not None:
                return got
        loc = self.platform.localisation
        if self.blackboard:
            # (a batch run now, blocked, may have its exact vectors made when read)
            topo, vec = self._board_structure(rows, self._static_vectors if blocked
                                              else self._fire_vectors, blocked)
            board, stamps = self.timing.board(self)
            lag = self._board_lag(topo, stamps, t)
        else:
            table = self.table
            topo = self._table_topo(rows, t)
            # the batch's slots' records, read once (one row per edge)
            board = table.records_of(topo.hood_entries)
            if loc.measure_at == "fire":
                vec = (self._static_vectors if blocked else self._fire_vectors)(topo)
            elif loc.coordinates == "global":
                vec = topo.scatter(table.field("vec", board)[topo.where]
                                   - self.localiser.gps(self.positions[topo.obs]))
            else:
                vec = table.field("vec", board)
                vec[topo.self_idx] = 0.0
            lag = t - board[:, table.fields["stamp"]]
            lag[topo.self_idx] = 0.0
        weights = self.weights_now()
        reuse = blocked and self.blackboard and loc.weights == "medium"
        if reuse:
            kept = self._kept_hoods
            if (kept is not None and kept[0] is topo and kept[1] is vec and kept[2] is lag
                    and kept[3] is weights and kept[4] is board):
                # a recurring batch on an unchanged board, vectors, lags and
                # weights (a synchronous round): its hoods again, fresh readers
                return self._kept_blocks_read(kept[5], board)
        if loc.weights == "medium":
            # (gathered when a program first reads a weight: most never do)
            def w():
                return topo.cached("weight", (weights,), lambda: weights[topo.dst])
        elif self.blackboard:   # the count estimate; the self edge's is its own
            w = self.est_weight[topo.dst]
        else:
            w = self.table.field("weight", board)
            w[topo.self_idx] = weights[rows]
        if not blocked:
            return topo.hood(vec, lag, w), self._reader(topo, board)
        age = _static_age(topo, lag) if self.blackboard else None
        blocks = []
        for b0, b1 in topo.blocks():
            sub = topo if (b0, b1) == (0, len(rows)) else topo.block(b0, b1)
            if sub is topo:
                hood, sub_board = topo.hood(vec, lag, w), board
            else:
                e0, e1 = sub.span
                hood = sub.hood(_vec_part(sub, vec), _lag_part(sub, lag),
                                _part_of(sub, "weight", w))
                sub_board = board if self.blackboard else board[e0:e1]
            if age is not None:
                hood.lag_uniform = (hood.lag_lazy, age)
            blocks.append((sub, (b0, b1), hood, sub_board))
        # (the rows array, topology and board held, so none is another's while kept)
        self._kept_hoods = (topo, vec, lag, weights, board, blocks) if reuse else None
        return self._blocks_read(blocks, None)

    def _steady_hood(self, rows, t: float):
        """``_hood``'s blocks of a recurring blocked blackboard batch on an
        unchanged board, vectors, lags and weights (a synchronous round), by
        the kept structure's and kept hoods' checks in one frame (what
        ``_board_structure`` and the kept hoods' test ask, for bodies at
        rest, medium weights and exact vectors); None where one of them does
        not hold (``_hood`` then looks everything up)."""
        kb, kh = self._kept_board, self._kept_hoods
        if (kb is None or kh is None or kb[0] is not rows or not self._still
                or kb[1] != self.pos_version or kb[2] is not self.topologies.batches
                or kb[3] is not self.positions or self.localiser.noisy
                or self.platform.localisation.weights != "medium"):
            return None
        topo = kb[4]
        board, stamps = self.timing.board(self)
        lag = self._board_lag(topo, stamps, t)
        weights = self.weights_now()
        if not (kh[0] is topo and kh[1] is kb[5] and kh[2] is lag and kh[3] is weights
                and kh[4] is board):
            return None
        return self._kept_blocks_read(kh[5], board)

    def _kept_blocks_read(self, blocks, board):
        """``_blocks_read`` of kept blocks; one block's list made here."""
        if len(blocks) == 1:
            sub, bounds, hood, _b = blocks[0]
            return [(sub.rows, bounds, hood, self._reader(sub, board))]
        return self._blocks_read(blocks, board)

    # (rows, links version, the topology cache's batches, positions,
    # topology, vectors) of the last blocked blackboard batch with static
    # links and exact vectors: a recurring batch (a synchronous round) finds
    # its structure by one look (``_board_structure``; HOOD_PLAN False: never)
    _kept_board = None
    HOOD_PLAN = True

    def _board_structure(self, rows, fire_vectors, blocked: bool):
        """(topology, vectors) of a blackboard batch: ``_board_topo`` and
        ``fire_vectors``' answers, the kept ones while nothing they depend on
        changed (the rows array, the links' version, the cache's batches, the
        positions; vectors drawn with noise are drawn every batch)."""
        kept = self._kept_board
        if blocked and kept is not None and kept[0] is rows:
            version = self._links_version()
            if (version is not None and kept[1] == version and kept[2] is self.topologies.batches
                    and kept[3] is self.positions and not self.localiser.noisy):
                return kept[4], kept[5]
        topo = self._board_topo(rows)
        vec = fire_vectors(topo)
        version = self._links_version() if blocked and self.HOOD_PLAN else None
        if version is not None and not self.localiser.noisy:
            # (the rows array and positions held: no id reused while kept)
            self._kept_board = (rows, version, self.topologies.batches, self.positions, topo, vec)
        return topo, vec

    # the last blocked blackboard batch's (topology, vectors, lags, weights,
    # board, blocks): its hoods are made again only when one of these changed
    # (``_hood``); nothing writes a hood once made (the VM's locals are never
    # written in place, and a policy's lags replace the hood's array)
    _kept_hoods = None

    def _blocks_read(self, blocks: list, board):
        """``_hood``'s blocks, each with its ``received`` (new every batch: it
        remembers what it read of this batch's board); ``board``: every
        block's (else each block's own)."""
        parts = [(sub.rows, bounds, hood, self._reader(sub, sub_board if board is None else board))
                 for sub, bounds, hood, sub_board in blocks]
        if len(parts) > 1:
            _share_same(parts)
        return parts

    def _reader(self, topo: Topology, board):
        """``received(key)`` of a batch (or block) over its edges: from the
        blackboard (``_BoardReader``), or from a table's records of the batch's
        slots (``board`` then holds them, one row per edge)."""
        if self.blackboard:
            return _BoardReader(topo, board)
        decoded: dict = {}   # a table's validity bits, read once for every key

        def received(key):
            got = self.table.export(key, board, decoded)
            if got is None:
                return None
            cols, ok = got
            shape = self.outbox.shapes.get(key, self.table.shapes.get(key))
            for col in cols:
                col[topo.self_idx] = 0.0
            ok[topo.self_idx] = False
            return _build(cols, shape), ok

        def same(key, other) -> bool:
            """Whether ``received(key)`` is, bit for bit, ``received(other)``
            (a program exporting one value twice, as the two ``nbr d`` of
            distance-to): compared on the batch's records, what the two
            readings are gathered from, not gathered."""
            sa = self.outbox.shapes.get(key, self.table.shapes.get(key))
            sb = self.outbox.shapes.get(other, self.table.shapes.get(other))
            return sa == sb and self.table.same(key, other, board)

        def rows(key):
            """No column to lend: a table's records are per edge (``_BoardReader.rows``)."""
            return None

        received.fresh = True   # new arrays on every call: the evaluator may write them
        received.same = same
        received.rows = rows
        return received

    def _board_topo(self, rows) -> Topology:
        """A blackboard batch's edge structure (kept while the links are). The
        clocks hand a recurring batch the same rows array every round
        (clocks.Agenda), so it is found by identity before by value."""
        version = self._links_version()
        if version is None:
            return self._board_topology(rows)
        key = ("board", version)
        hit = self._topo_by_rows.get(id(rows))
        # (the cache's batches dict is replaced whenever it drops what it kept)
        if hit is not None and hit[0] is rows and hit[1] == key \
                and self.topologies.batches is hit[3]:
            return hit[2]
        topo = self.topologies.get(key, rows, lambda: self._board_topology(rows))
        if len(self._topo_by_rows) >= 64:
            self._topo_by_rows = {}
        # (the rows array is held, so its id is not reused while kept)
        self._topo_by_rows[id(rows)] = (rows, key, topo, self.topologies.batches)
        return topo

    def _board_weights(self, topo: Topology) -> np.ndarray:
        """The measure weight of every edge's neighbour on a blackboard."""
        weights = self.weights_now()
        if self.platform.localisation.weights == "medium":
            return topo.cached("weight", (weights,), lambda: weights[topo.dst])
        return self.est_weight[topo.dst]   # the count estimate; the self edge's is its own

    def _board_topology(self, rows) -> Topology:
        seeded = self.graph.seeded(self.positions, self.alive)
        if seeded is not None:   # the medium's runs are the hood's (self edge in place)
            if len(rows) == self.n and self.n and rows[0] == 0 and rows[-1] == self.n - 1 \
                    and np.array_equal(rows, np.arange(self.n)):
                return Topology.of_csr(rows, *seeded)
            return Topology.of_csr_rows(rows, *seeded)
        q, j, _d = self.graph.links(self.positions, self.alive, rows, self._links_version())
        indptr = np.zeros(len(rows) + 1, dtype=np.int64)
        np.cumsum(np.bincount(q, minlength=len(rows)), out=indptr[1:])
        return Topology.build(rows, indptr, j, ids=self.ids)

    def _table_topo(self, rows, t: float, due: bool = True) -> Topology:
        """A table batch's edge structure at ``t``, after the expiries (and
        prunes) due (``due``: done here); kept while none of the batch's rows
        changed membership."""
        table = self.table
        if due:
            self._table_due(t)
        return self.topologies.get(("table", table.width), rows,
                                   lambda: self._table_topology(rows), tag=table.epoch,
                                   stale=lambda built: table.changed[rows].max() > built)

    def _table_due(self, t: float) -> None:
        """The tables' expiries (and prunes) due at ``t``."""
        self.table.expire(t)
        if self.platform.neighbours.prune_out_of_range:
            self._prune()

    def _table_topology(self, rows) -> Topology:
        return Topology.of_runs(rows, *self.table.hood_of(rows))

    def _fire_vectors(self, topo: Topology) -> np.ndarray:
        """Observer → neighbour vectors measured now (exact ones kept while
        nothing moved; noisy ones drawn afresh, in the given edges' order)."""
        if self.localiser.noisy:
            return topo.scatter(self.localiser.measure(self.positions[topo.nbr]
                                                       - self.positions[topo.obs]))
        pos = self.positions

        def exact():
            # the observers' positions repeated along their runs (a sequential
            # write) instead of gathered edge by edge: the same differences,
            # a piece of rows at a time so the temporaries stay small (one
            # edge-sized repeat page-faults a fresh mapping: 1 s at 10^6)
            dst, indptr = topo.dst, topo.indptr
            vec = np.empty((len(dst), pos.shape[1]))
            obs = np.take(pos, topo.rows, axis=0)
            lens = np.diff(indptr)
            for b0 in range(0, len(obs), VEC_PIECE):
                b1 = min(b0 + VEC_PIECE, len(obs))
                e0, e1 = int(indptr[b0]), int(indptr[b1])
                part = vec[e0:e1]
                np.take(pos, dst[e0:e1], axis=0, out=part)
                part -= np.repeat(obs[b0:b1], lens[b0:b1], axis=0)
            return vec
        return topo.cached("vec", (pos, self.pos_version), exact)

    def _static_vectors(self, topo: Topology):
        """``_fire_vectors`` for a batch executed now (``execute``): exact
        vectors as a ``LazyVectors``, made only if the program reads them (a
        program that reads only ranges has them from the positions), one
        object while the positions are; noisy ones drawn now, in order."""
        if self.localiser.noisy:
            return self._fire_vectors(topo)
        pos = self.positions
        return topo.cached("vec_lazy", (pos, self.pos_version), lambda: LazyVectors(
            lambda: self._fire_vectors(topo), pos, topo.rows, topo.indptr, topo.dst))

    # the one stamp every device's last broadcast holds, where the last
    # broadcast stamped the whole swarm with one time (a synchronous round)
    # and nothing stamped since; None otherwise
    _stamps_one = None

    def _board_lag(self, topo: Topology, stamps: np.ndarray, t: float) -> np.ndarray:
        """Age of each neighbour's posted value; a neighbour not heard yet: its
        next value will be one period old (the observer's period)."""
        one = self._stamps_one
        if one is not None and stamps is self.outbox_stamp:
            # (what the comparison below finds of such stamps, without it)
            return self._same_age(topo, float(t - np.float64(one)))
        if stamps.size:
            lo = stamps[0]
            # (no NaN, one stamp: every value the same age, as below; one
            # comparison and a count, not a min and a max)
            if nonzero_count(stamps == lo) == stamps.size:
                return self._same_age(topo, float(t - lo))
        never = np.isnan(stamps)
        period = self.clocks.period
        if (never.size and nonzero_count(never) == never.size and len(period)
                and period.min() == period.max()):
            # nobody heard yet (a first round), one period: what the uniform
            # per-device ages below give, without their two arrays
            return self._same_age(topo, float(period[0]))
        if never.any() and period.min() != period.max():
            st = stamps[topo.nbr]
            return topo.scatter(np.where(np.isnan(st), period[topo.obs], t - st))
        # the age depends on the neighbour only: one value per device, one gather
        per_device = np.where(never, period[0] if len(period) else 0.0, t - stamps)
        if per_device.size and per_device.min() == per_device.max():
            # every value the same age (synchronous clocks): no gather, and the
            # same array while the age is (shared like the vectors: never written)
            return self._same_age(topo, float(per_device[0]))
        return topo.gather(per_device, topo.dst)

    @staticmethod
    def _same_age(topo: Topology, age: float) -> np.ndarray:
        """Every edge's lag ``age`` (the self edge's 0), a ``UniformLag``: the
        same array while the age is (shared like the vectors: never written)."""
        hit = topo.memo.get("lag")
        if hit is not None:
            # (``cached``'s look of its one float key, without a closure made
            # and two calls: every round of a synchronous swarm hits)
            key = hit[0]
            if len(key) == 1 and type(key[0]) is float and key[0] == age:
                return hit[1]
        def same_age():
            lag = np.full(topo.n_edges, age)
            lag[topo.self_idx] = 0.0
            lag.flags.writeable = False     # a write would reach later rounds
            return lag
        # (made when some numpy code reads it: a compiled kernel reads ``age``)
        return topo.cached("lag", (age,), lambda: UniformLag(same_age, age))

    def _links_version(self):
        """Cache key of the link graph: positions unchanged since the last
        query and not moving (a moving swarm queries per batch instead)."""
        if self._moving():
            return None
        return self.pos_version

    def _prune(self) -> None:
        table = self.table
        e = table.entries()
        d = self.positions[e // table.width] - self.positions[table.sender[e]]
        far = np.einsum("ij,ij->i", d, d) > self.radius ** 2
        table.remove(e[far])

    def _apply(self, rows: np.ndarray, out) -> None:
        pending, exports = self.pending, out.exports
        if exports.keys() == pending.blocks.keys():
            # (the same slots as last time, the common case: no slot to drop,
            # none created, so the order of the writes changes nothing)
            pending.write_all(rows, exports.items())
        else:
            for key in set(pending.keys()) | set(exports):
                if key in exports:
                    val, mask = exports[key]
                    pending.write(key, rows, val, mask)
                else:
                    pending.valid[key][rows] = False
        self.table.shapes.update(pending.shapes)
        actuators = out.actuators
        if actuators or not self._still:   # (``_actuate``'s first test, not its call)
            self._actuate(rows, actuators)

    def _actuate(self, rows: np.ndarray, actuators: dict) -> None:
        if not actuators and self._still:
            return   # (nothing actuated, no body moving: no velocity to clear)
        p = self.platform
        mov = actuators.get("mov") if p.has_actuator("mov") else None
        if mov is not None or self._moving():
            self.velocity[rows] = 0.0
        if mov is not None:
            value, mask = mov
            v = velocity_columns(value, self.dim, len(rows))
            v[~np.asarray(mask, dtype=bool)] = 0.0
            self.velocity[rows] = self.physics.velocity(v)
            self._still = False
        for name, (value, mask) in actuators.items():
            if p.has_actuator(name):
                self.actuators.write(name, rows, value, mask)

    # ------------------------------------------------------------ records
    def _record(self, rows: np.ndarray, t: float, out, emit: bool = True,
                below: bool = False) -> None:
        self.recorder.record(rows, t, out, emit, below=below)

    def _finish(self) -> None:
        # the motion after the last round (one period), so final positions match
        alive = self.alive
        # (every device live, the common case: the columns as they are, not
        # two masked gathers of every row; the same values, the same maximum)
        every = np.count_nonzero(alive) == alive.shape[0]
        last = self.clocks.last_fire if every else self.clocks.last_fire[alive]
        if last.size and np.isfinite(last).any():
            period = self.clocks.period if every else self.clocks.period[alive]
            t_end = float(np.nanmax(last + period))
            self.advance(t_end)
        self.recorder.emit_complete(final=True)


def _part_of(sub: Topology, name: str, column):
    """A block's part of a batch's ``column`` (``Topology.part``), or where the
    column is a function making it (made when first read), a function making
    the part."""
    if callable(column):
        return lambda: sub.part(name, column())
    return sub.part(name, column)


class _BoardReader:
    """``received`` of a blackboard batch (or block): ``Kernel._reader``'s, one
    object a batch rather than four closures. ``same``, ``rows`` and
    ``every`` as the readers of tables have them, ``every`` remembering its
    answers for the batch (``_share_same`` replaces both per block)."""

    fresh = True   # new arrays on every call: the evaluator may write them

    def __init__(self, topo: Topology, board):
        self.topo, self.board, self._memo = topo, board, {}

    def __call__(self, key):
        board, topo = self.board, self.topo
        if key not in board.blocks:
            return None
        return topo.values(board.blocks[key], board.valid[key], board.shapes[key], topo.dst)

    def same(self, key, other) -> bool:
        """Whether ``received(key)`` is, bit for bit, ``received(other)`` (a
        program exporting one value twice, as the two ``nbr d`` of
        distance-to): compared on the board's rows, not gathered."""
        return self.board.same(key, other)

    def lend(self, key):
        """``(rows(key), every(key))`` in one call (``jit.nbr_board``); the
        second only where the first is a column (else None)."""
        got = self.board.column(key, self.topo.dst)
        if got is None or got[0] is None:
            return got, None
        return got, self.every(key)

    def rows(self, key):
        """A scalar export ``key`` as the board holds it, not gathered:
        ``(column over devices, valid over devices, index)``, the neighbour of
        each edge being ``column[index]`` (the self edge excepted: an
        evaluator uses its own value there); None where there is no such
        column (not posted yet, a tuple). An empty export (a presence place)
        has no column: ``(None, valid, index)``."""
        return self.board.column(key, self.topo.dst)

    def absent(self, key):
        """What a compiled kernel may read for a slot no device has posted yet
        (a first round's): ``rows``' triple of a column of zeros none of whose
        rows is valid, every edge's neighbour absent (the kernel tests an
        edge's validity before its value counts, and the self edge takes the
        device's own); None where the slot was posted. The edges' values
        are then not gathered (two edge-sized arrays of fresh pages a block
        and nbr, at 10^6 devices)."""
        board = self.board
        if key in board.blocks:
            return None
        return (*_nothing_posted(board.n), self.topo.dst)

    def every(self, key) -> bool:
        """Whether ``key`` arrived on every edge but the self edges: every
        device's posted value is valid (a look over the devices, once; once
        per batch where it runs in blocks, ``_share_same``)."""
        hit = self._memo.get(key)
        if hit is None:
            board = self.board
            valid = board.valid.get(key)   # (_all_true's count, in this frame)
            hit = self._memo[key] = (valid is not None and key in board.blocks
                                     and nonzero_count(valid) == valid.size)
        return hit


_NOTHING: list = [None]


def _nothing_posted(n: int) -> tuple:
    """(zeros, all-false validity) over ``n`` rows, read only, the last kept."""
    hit = _NOTHING[0]
    if hit is None or hit[0].shape[0] != n:
        column, valid = np.zeros(n), np.zeros(n, dtype=bool)
        column.flags.writeable = valid.flags.writeable = False
        hit = _NOTHING[0] = (column, valid)
    return hit


def _static_age(topo: Topology, lag):
    """The one age of every edge but the self edges (0.0) where ``lag`` is
    ``Kernel._same_age``'s (a synchronous blackboard's), else None."""
    hit = topo.memo.get("lag")
    if hit is None or hit[1] is not lag:
        return None
    return float(hit[0][0])


def _lag_part(sub: Topology, lag):
    """A block's part of its batch's lags: of a ``UniformLag``, a lazy one of
    the block (a view of the batch's array when made), one object while the
    batch's is."""
    e0, e1 = sub.span
    if type(lag) is UniformLag:
        return sub.cached("lag_lazy", (lag,), lambda: UniformLag(lambda: lag()[e0:e1], lag.age))
    return lag[e0:e1]


def _vec_part(sub: Topology, vec):
    """A block's part of its batch's vectors (``Topology.part``); of lazy ones
    (``LazyVectors``), lazy ones of the block, one object while the batch's are."""
    if isinstance(vec, LazyVectors):
        return sub.cached("vec_lazy", (vec,), lambda: LazyVectors(
            lambda: sub.part("vec", vec()), vec.positions, sub.rows, sub.indptr, sub.dst))
    return sub.part("vec", vec)


def _share_same(parts: list) -> None:
    """The blocks of one batch read one board or one set of tables (nothing is
    sent between their executions), so whether two slots arrived identical
    (``received.same``, a comparison over every device) is asked once per
    batch, not once per block; so is whether a slot arrived from every
    device (a blackboard's ``received.every``)."""
    memo: dict = {}
    everys: dict = {}
    for _rows, _bounds, _hood, received in parts:
        each = getattr(received, "every", None)
        if each is not None:
            def every(key, each=each):
                if key not in everys:
                    everys[key] = each(key)
                return everys[key]
            received.every = every
        inner = getattr(received, "same", None)
        if inner is None:
            continue

        def same(key, other, inner=inner):
            k = (key, other)
            if k not in memo:
                memo[k] = inner(key, other)
            return memo[k]
        received.same = same


def _rows_of(block: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``block[idx]`` of an (n, w) block; one column by a 1-D take, none not at all."""
    w = block.shape[1]
    if w == 0:
        return np.zeros((len(idx), 0))
    if w == 1:
        return np.take(block[:, 0], idx)[:, None]
    return np.take(block, idx, axis=0)


def _edge_value(values, e: int):
    """One edge's received value as plain Python (tuples as lists)."""
    if isinstance(values, tuple):
        return [_edge_value(v, e) for v in values]
    return float(np.asarray(values)[e])
