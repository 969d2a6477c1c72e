"""``engine="vm"``: compile, then run the VM on every device through the kernel.

``run(program, medium, *, rounds, environment, rng, platform="sim")`` is
the engine signature of ``proto_ref.api``. The medium is taken as a plain
object — ``positions``, ``radius``, ``weights``, optionally ``manifold``,
``period`` and ``moved(positions)`` — so the kernel never imports the
reference. ``rounds=R`` means every device executes R rounds; record k of
the trace holds each device's value after its own k-th round.

On the ``ideal`` platform the result equals the reference driver's on the
same medium (the central differential test, tests/kernel/test_adequacy.py).
"""

from __future__ import annotations

import sys

import numpy as np

from ..language.errors import PlatformError, ScenarioError
from ..platforms import load_platform
from ..runtime import RoundInput
from ..runtime import nonzero_count
from ..vm import isa
from ..vm.machine import Machine
from . import locality
from .kernel import DeviceBatch, Kernel


class TracingMachine(Machine):
    """A Machine whose trace names global device ids instead of batch rows.

    The kernel runs the script on batches of firing devices, so the VM's
    ``trace`` (batch rows) changes from batch to batch; ``VMExecutor`` sets
    ``trace`` to the rows of the traced devices and ``trace_ids`` to their
    global ids before each batch.
    """

    trace_ids: tuple = ()

    def _trace_line(self, pc, op, operands) -> None:
        line = isa.describe_instruction(self.script, pc, op, operands)
        top = ""
        if self.stack:
            top = "  top: " + ", ".join(f"[{g}] {self._show(self.stack[-1], r)}"
                                        for r, g in zip(self.trace, self.trace_ids))
        print(f"{line}{top}", file=self.trace_out or sys.stderr)


class VMExecutor:
    """Runs a compiled script on kernel batches: swaps in each batch's state.

    The VM keeps feedback state for the batch it executes
    (``machine.state``); the kernel keeps it per device. Before a batch the
    devices' state is handed to the machine, after it the new state is
    stored back (a slot the batch did not reach is forgotten, as the VM's
    own whole-medium state would forget it).

    ``trace``: global device ids whose execution is printed (the machine
    must then be a ``TracingMachine``); each traced batch starts with a
    ``-- t = ...`` line naming the devices and their own round index.
    """

    def __init__(self, machine, trace=None):
        from ..vm.machine import BatchState

        self.machine = machine
        self._BatchState = BatchState
        self.trace = None if trace is None else np.asarray(trace, dtype=np.int64)

    def _select_trace(self, batch) -> None:
        rows = np.asarray(batch.rows)
        local = np.flatnonzero(np.isin(rows, self.trace))
        self.machine.trace = local.tolist()
        self.machine.trace_ids = tuple(int(g) for g in rows[local])
        if len(local):
            # clocks.fire has already counted this execution
            k = batch.kernel.clocks.count[rows[local]] - 1
            who = ", ".join(f"device {g} round {int(r)}"
                            for g, r in zip(self.machine.trace_ids, k))
            print(f"-- t = {batch.t:g}: {who}", file=self.machine.trace_out or sys.stderr)

    def step(self, batch):
        if self.trace is not None:
            self._select_trace(batch)
        if type(batch) is DeviceBatch:
            # (the kernel's own batch, every round's: its store and its reader
            # as ``_store`` and ``_received`` find them, without their calls)
            store = batch.kernel.state
            received = batch._received
            if not getattr(received, "fresh", False):
                received = batch.received
        else:
            store = self._store(batch)
            received = None
        rows = batch.rows
        if store is not None:
            # (every slot valid somewhere read by one call: ``read``'s, key by key)
            keys = list(store.blocks)
            slots = store.read_valid(rows)
        else:
            keys = batch.state_keys()
            slots = {}
            for key in keys:
                value, valid = batch.read_state(key)
                if nonzero_count(valid):
                    slots[key] = (value, valid)
        machine = self.machine
        machine.state = self._BatchState(slots)
        out = machine.step(RoundInput(batch.t, batch.dt, batch.hood, batch.sensors,
                                      _received(batch) if received is None else received,
                                      batch.first))
        new = machine.state.slots
        # (the same slots as before, the common case: no set to build; every
        # slot is its own store, so the order of the writes changes nothing;
        # every key in ``new`` asked by C calls, no frame)
        if len(new) == len(keys) and all(map(new.__contains__, keys)):
            if store is not None:   # (every slot by one call: write's, slot by slot)
                store.write_all(rows, new.items())
                return out
            for key, (value, mask) in new.items():
                batch.write_state(key, value, mask)
            return out
        for key in set(keys) | set(new):
            if key in new:
                value, mask = new[key]
                batch.write_state(key, value, mask)
            else:
                batch.drop_state(key)
        return out


    @staticmethod
    def _store(batch):
        """The state store a kernel's own batch reads and writes (its methods'
        own calls made straight); None for a view of a batch, which keeps
        its methods (``distribution.VersionView``)."""
        cls = type(batch)
        if cls is DeviceBatch or (cls.read_state is DeviceBatch.read_state
                                  and cls.write_state is DeviceBatch.write_state
                                  and cls.state_keys is DeviceBatch.state_keys):
            return batch.kernel.state
        return None


def _received(batch):
    """The batch's ``received``, as the function the kernel made when that says
    its arrays are new on every call (``fresh``: the VM may then write the
    self edges in place instead of copying every field); a bound method
    cannot carry the flag."""
    inner = getattr(batch, "_received", None)
    if getattr(inner, "fresh", False) and type(batch).received is DeviceBatch.received:
        return inner
    return batch.received


def medium_weights(medium, manifold):
    """``positions, alive -> weights`` for a platform whose weights are the medium's.

    All devices alive and as many as the medium: the medium rebuilt at the
    new positions (exactly what the reference does after motion); otherwise
    the Voronoi weights of the live devices.
    """
    radius = float(medium.radius)

    def weights(positions, alive):
        n0 = int(np.asarray(medium.positions).shape[0])
        if alive.all() and len(positions) == n0 and hasattr(medium, "moved"):
            return np.asarray(medium.moved(positions).weights, dtype=float)
        from ..density.voronoi import voronoi_weights

        out = np.ones(len(positions))
        live = np.flatnonzero(alive)
        if len(live):
            out[live] = voronoi_weights(positions[live], radius, manifold)
        return out
    return weights


def make_executor(script, rng, trace=None, trace_out=None, backend=None) -> VMExecutor:
    """A VM executor for ``script``; ``trace`` = global device ids to print;
    ``backend`` = the VM backend (``vm.backends``; None: the default)."""
    if trace is None:
        from ..vm.backends import make_machine

        return VMExecutor(make_machine(script, rng, backend=backend))
    # the rows are chosen per batch (VMExecutor._select_trace)
    return VMExecutor(TracingMachine(script, rng, trace_out=trace_out), trace=trace)


def check_trace(trace, n_total: int) -> np.ndarray | None:
    """``trace`` as an array of device ids in ``0..n_total-1``, or a ScenarioError."""
    if trace is None:
        return None
    ids = list(trace)
    bad = [d for d in ids if isinstance(d, bool) or not isinstance(d, (int, np.integer))]
    if bad:
        raise ScenarioError(f"trace devices must be integer device ids, got {bad[0]!r}",
                            key="trace")
    out = [int(d) for d in ids if not 0 <= int(d) < n_total]
    if out:
        raise ScenarioError(f"trace device {out[0]} does not exist: the devices are "
                            f"0..{n_total - 1}", key="trace")
    return np.unique(np.asarray(ids, dtype=np.int64))


def _distribution(updates, first_executor, first_script, rng, optimise, n_total, n0, p,
                  trace=None, trace_out=None, backend=None):
    """Program versions 0 (the program) and 1.. (``updates``), spread virally."""
    from ..compiler.api import compile_program
    from .distribution import Distribution, Version
    from .radio import layout

    def size(script):
        return len(isa.to_bytes(script)) if script is not None else 64

    versions = [Version(first_executor, size(first_script))]
    for u in updates:
        sc = u if isinstance(u, isa.Script) else compile_program(u, optimise=optimise)
        versions.append(Version(make_executor(sc, rng, trace, trace_out, backend), size(sc)))
    sizes = layout(p.name)
    header = sizes["id"] + sizes["timestamp"] + 4          # + version and digest
    dist = Distribution(n_total, versions, p.comm.packet_bytes - header,
                        helper_time=p.neighbours.timeout)
    dist.install(np.arange(n0), 0)
    return dist


def _small_auto(backend, medium, n_total: int, script=None):
    """``backend``, or ``fused`` where it is ``auto`` (numba installed) on a
    medium of fewer edges than numba's VM kernels wait for
    (``AutoMachine.min_edges``) and no devices to be added: no batch of it
    reaches them, and the fused machine's own shortcuts (the row summaries
    read off a fold's minima, ``FusedMachine``) are faster than the numba
    machine's numpy fallback, which lacks them: at 10^3 devices of
    distance-to ~20 % a round; the kernel's loops then run on numpy too, as
    under ``fused`` (below 4,096 messages ``auto`` did that already). The
    same bits either way: the backends are one semantics. (A mobile swarm
    that gathers past the bound later keeps fused: speed, not values.)

    Except where this process has already run ``script``'s kernels
    (``jit.warm``): their load, what the bound saves a short run, is paid,
    and the kernels beat the fused code on every batch size; auto keeps
    them."""
    import sys

    from ..vm import backends

    name = backends.default() if backend is None else backend
    edges = getattr(medium, "n_edges", None)
    if name != "auto" or edges is None or n_total != len(np.asarray(medium.positions)):
        return backend
    # decided without importing numba (~0.7 s cold, the most of a small
    # run): the bound is a constant until the numba machine is loaded, and
    # before that no script's kernels can be warm
    jit = sys.modules.get("proto_ref.vm.backends.jit")
    bound = jit.AutoMachine.min_edges if jit is not None else backends.AUTO_MIN_EDGES
    if int(edges) >= bound or not _numba_findable():
        return backend
    if jit is not None and script is not None and jit.warm_script(script):
        return backend
    return "fused"


def _numba_findable() -> bool:
    """Whether numba could be imported, told without importing it."""
    import importlib.util

    try:
        return importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):        # a broken or blocked install: not there
        return False


def build_kernel(program, medium, *, environment=None, rng=None, platform="sim", faults=(),
                 record="all", script=None, optimise=True, executor=None,
                 period=None, updates=None, trace=None, trace_out=None, watch=(),
                 backend=None, order="auto") -> Kernel:
    """A ready-to-run kernel for ``program`` on ``medium`` (see ``run``)."""
    from .allocator import keep_freed_memory
    from .faults import Schedule

    keep_freed_memory()   # edge-sized temporaries from the heap, not fresh mappings

    n_total = len(np.asarray(medium.positions)) + Schedule(faults).added
    if trace is not None and executor is not None:
        raise ValueError("trace needs the kernel's own VM executor (executor=None)")
    trace = check_trace(trace, n_total)
    p = load_platform(platform)
    if period is not None and float(period) != p.clock.period:
        if not float(period) > 0:
            raise PlatformError(f"round period must be > 0, got {period}", key="period")
        # a scenario's round period: the clock figures scale with it
        f = float(period) / p.clock.period
        c = p.clock
        p = p.with_(clock={"period": float(period), "period_variance": c.period_variance * f,
                           "tick": c.tick * f})
    rng = rng if rng is not None else np.random.default_rng(0)
    if executor is None:
        if script is None:
            from ..compiler.api import compile_program

            script = compile_program(program, optimise=optimise)
        # The VM draws from the caller's generator itself (so on an ideal
        # platform it sees the same stream as the reference); the kernel's
        # own randomness comes from an independent child of it.
        executor = make_executor(script, rng, trace, trace_out,
                                 _small_auto(backend, medium, n_total, script))
    backend = _small_auto(backend, medium, n_total, script)
    if script is not None:
        # the machine verified the code; the header must also fit this platform
        from ..vm.verify import header_fits

        header_fits(script, p)
    kernel_rng = rng.spawn(1)[0]
    manifold = getattr(medium, "manifold", None)
    if getattr(medium, "line_of_sight", False) and p.comm.model == "unit-disk":
        # the scenario's obstacles block communication for every platform
        p = p.with_(comm={"model": "line-of-sight"})
    positions = np.asarray(medium.positions, dtype=float)
    radius = getattr(medium, "radius", None)
    if radius is None:
        radius = p.comm.range
    if not float(radius) > 0:
        raise PlatformError(f"communication range must be > 0, got {radius}", key="radius")
    dist = None
    if updates is not None:
        dist = _distribution(updates, executor, script, rng, optimise, n_total,
                             len(positions), p, trace, trace_out, backend)
    weights = getattr(medium, "weights", None)
    ids = locality.choose(order, positions, float(radius), script=script, platform=p,
                          structural=_naming_devices(faults, trace, watch, updates, environment))
    if ids is not None:   # the kernel's own numbering: rows in space order
        positions = positions[ids]
        weights = None if weights is None else np.asarray(weights, dtype=float)[ids]
    kernel = Kernel(executor, positions, platform=p, radius=float(radius),
                    weights=weights, weights_fn=medium_weights(medium, manifold),
                    manifold=manifold, environment=environment, rng=kernel_rng, faults=faults,
                    record=record, distribution=dist, ids=ids)
    kernel.trace.info["script"] = script
    kernel.trace.info["order"] = "given" if ids is None else "locality"
    _seed_links(kernel, medium)
    if watch:
        kernel.watch = frozenset(int(i) for i in check_trace(list(watch), n_total))
    return kernel


def _naming_devices(faults, trace, watch, updates, environment) -> str | None:
    """What in a run's inputs names devices by the user's ids (so the run
    keeps the user's numbering: ``locality``), or None."""
    if faults:
        return "faults"
    if trace is not None:
        return "a VM trace"
    if watch:
        return "watched devices"
    if updates is not None:
        return "script updates"
    return locality.plain_environment(environment)


def _seed_links(kernel, medium) -> None:
    """Hand the kernel's link graph the medium's unit-disk edges (the graph
    uses them only while they are exactly its links: radio.CommGraph.seeded)."""
    from ..semantics.medium import Medium

    if isinstance(medium, Medium) and not medium.line_of_sight:
        if kernel.ids is None:
            kernel.graph.seed(medium.positions, medium.radius, medium.indptr, medium.src,
                              medium.dst)
        else:   # (the medium's edges named by the kernel's rows)
            edges = locality.relabel_edges(medium.indptr, medium.src, medium.dst,
                                           kernel.user_rows)
            kernel.graph.seed(kernel.positions[: kernel.n_started], medium.radius, *edges)


def run(program, medium, *, rounds, environment=None, rng=None, platform="sim", faults=(),
        record="all", script=None, optimise=True, period=None, updates=None, trace=None,
        trace_out=None, progress=None, watch=(), backend=None, order="auto"):
    """Run ``program`` on the devices of ``medium`` under ``platform``.

    Args:
        program: a ``core.Program`` (ignored if ``script`` is given).
        medium: the devices: ``positions`` (n, d), ``radius``, ``weights``
            (and optionally ``manifold``, ``moved``).
        rounds: every device executes this many rounds (≥ 1).
        environment: a ``space.sensors.Environment``.
        rng: a ``numpy.random.Generator``; the same seed gives a bit-identical run.
        platform: a bundled platform name, a path to a TOML file, or a Platform.
        faults: events of ``kernel.faults`` (kill, add, displace, poke, move source).
        record: "all" rounds, or "final" only (large swarms).
        period: the round period (s) if not the platform's (its clock
            variance and scheduler tick scale with it).
        updates: programs (or scripts) that are versions 1, 2, ... of the
            program; with it the kernel distributes scripts virally
            (``kernel.distribution``): ``distribution.Inject`` faults load a
            version on some devices, and added devices get theirs from
            their neighbours.
        trace: global device ids (added devices count on from the initial
            ones) whose execution the VM prints, instruction by instruction
            with the top of the stack, each batch headed by ``-- t = ...``.
        trace_out: the stream for the trace (default stderr).
        progress: ``(done, rounds)`` called as the slowest device completes
            rounds (a progress bar's feed); None for none.
        watch: global device ids whose every execution (value, probes,
            neighbours, received exports) is kept in ``trace.info["watch"]``
            (``{device: [snapshot, ...]}``, see ``proto_ref.watch``).
        backend: the VM backend (``vm.backends.BACKENDS``; None: the default).
        order: the kernel's numbering of the devices (``kernel.locality``):
            "auto" renumbers a large swarm along space where that changes
            no result, "locality" wherever the inputs name no device,
            "given" never. Records are in the user's numbering either way.

    Returns:
        A ``runtime.Trace`` with engine "vm"; ``info`` carries message and
        packet counts, batches and the platform.
    """
    if rounds < 1:
        raise ValueError("rounds must be at least 1")
    kernel = build_kernel(program, medium, environment=environment, rng=rng, platform=platform,
                          faults=faults, record=record, script=script, optimise=optimise,
                          period=period, updates=updates, trace=trace, trace_out=trace_out,
                          watch=watch, backend=backend, order=order)
    trace = kernel.run(int(rounds), progress=progress)
    trace.info["kernel"] = kernel
    return trace
