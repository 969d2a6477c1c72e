"""Running a comparison: the swarm and the reference on one scenario.

``compare(program, scenario, **overrides)`` resolves the scenario against
its manifold and platform (``resolve``), places the devices, runs the
discrete swarm (``kernel.engine``), the reference on a fine mesh and on
the refined mesh (``semantics.reference``), reads the reference at the
devices, and turns the differences into a ``Report`` (``outputs.py``).

Randomness: one ``SeedSequence(seed)`` spawns independent generators for
placement, swarm, mesh, refined mesh, reference, and the Wasserstein
projections, so each part is reproducible on its own.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..language.errors import ProtoError, ScenarioError
from . import scenario as S
from .outputs import check_actuators, compare_outputs, output_plan
from .report import SCHEMA, VIOLATION_SENTENCE, Report

STREAMS = ("placement", "swarm", "mesh", "refined_mesh", "reference", "projections",
           "faults")


# ---------------------------------------------------------------------------
# Resolving a scenario

@dataclass
class Setup:
    scenario: S.Scenario
    manifold: object
    platform: object
    count: int
    radius: float
    neighbours: float
    period: float
    rounds: int
    rngs: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    # (done, total) -> None: the current stage's round counter (progress bar)
    feed: object = field(default=None, repr=False)


def _relocate(sc: S.Scenario, err: ScenarioError, prefix: str) -> ScenarioError:
    """A ScenarioError from a lower layer, with the line of its key in the file."""
    key = err.key or prefix
    if not key.startswith(prefix):
        key = f"{prefix}.{key}"
    from .locate import split_key

    return sc.error(err.message, split_key(key), hint=err.hint)


def _density():
    try:
        from ..density import count_for_neighbours, expected_neighbours, radius_for_neighbours
    except ImportError:
        from ..density.measures import (count_for_neighbours, expected_neighbours,
                                        radius_for_neighbours)
    return radius_for_neighbours, count_for_neighbours, expected_neighbours


def resolve(sc: S.Scenario) -> Setup:
    """Close every open setting: manifold, platform, count, range, rounds."""
    from ..platforms import load_platform
    from ..space.manifold import Manifold

    if not sc.manifold:
        raise ScenarioError("the scenario needs a [manifold] table", span=sc.span(("manifold",)),
                            key="manifold")
    try:
        manifold = Manifold.from_spec(sc.manifold)
    except ScenarioError as e:
        raise _relocate(sc, e, "manifold") from None
    try:
        platform = load_platform(sc.platform)
    except ProtoError as e:
        if "platform" in sc.overridden:
            flag = sc.overridden["platform"]
            raise ScenarioError(f"{flag}: {e.message}", hint=e.hint, key=flag) from None
        raise sc.error(f"platform: {e.message}", ("platform",), hint=e.hint) from None
    if sc.exports is not None and sc.exports != platform.timing.exports:
        if sc.exports == "live" and platform.neighbours.discovery != "blackboard":
            raise sc.error(f"exports = \"live\" needs a blackboard platform; "
                           f"{platform.name} keeps neighbour tables", ("exports",),
                           hint="use \"broadcast\" or \"triple\", or platform = \"sim\"")
        platform = platform.with_(timing={"exports": sc.exports})
    sc.exports = platform.timing.exports     # resolved: the report says which ran
    period = sc.round_period or float(platform.clock.period)
    S.finish_times(sc, period)
    _check_regions(sc, manifold)
    count, radius, k = _devices(sc, manifold, platform)
    rounds = sc.rounds or _auto_rounds(manifold, radius)
    S.check_resources(sc, count, rounds)     # before any allocation
    sc.rounds, sc.count, sc.range, sc.neighbours = rounds, count, radius, k
    for p in sc.perturbations:
        if p.round >= rounds:
            raise sc.error(f"perturbation at round {p.round} is after the last round "
                           f"({rounds - 1})", p.key)
    _check_drives(sc, manifold, count)
    seeds = np.random.SeedSequence(sc.seed).spawn(len(STREAMS))
    rngs = {name: np.random.default_rng(s) for name, s in zip(STREAMS, seeds)}
    return Setup(sc, manifold, platform, count, radius, k, period, rounds, rngs)


def _check_regions(sc: S.Scenario, manifold) -> None:
    items = [(s.region, (*s.key, "region")) for s in sc.sensors.values()]
    items += [(p.region, (*p.key, "region")) for p in sc.perturbations if p.region is not None]
    for s in sc.sensors.values():
        for r, c in (*s.path, *s.jumps):
            items.append((s.region.moved_to(c), (*s.key, "path") if s.path else (*s.key,)))
    for region, key in items:
        if region.shape == "everywhere":
            continue
        if region.dim != manifold.dim:
            raise sc.error(f"the region has {region.dim} coordinates but the manifold is "
                           f"{manifold.dim}-dimensional", key)
        pts = region.samples()
        if pts.shape[0] == 0 or not np.any(manifold.contains(pts)):
            lo, hi = manifold.bounds()
            raise sc.error("the region lies outside the manifold", key,
                           hint=f"the manifold spans {np.round(lo, 3).tolist()} to "
                                f"{np.round(hi, 3).tolist()}")


def _check_drives(sc: S.Scenario, manifold, count: int) -> None:
    """A drive names existing devices and stays on the manifold."""
    ids = count + sum(p.count or 0 for p in sc.perturbations if p.kind == "add")
    for p in sc.perturbations:
        if p.kind != "drive":
            continue
        bad = [d for d in p.devices if d >= ids]
        if bad:
            raise sc.error(f"no device {bad[0]}: the ids are 0 to {ids - 1}",
                           (*p.key, "device"))
        path = np.asarray(p.path, float)
        if path.shape[1] != manifold.dim:
            raise sc.error(f"the path has {path.shape[1]} coordinates but the manifold is "
                           f"{manifold.dim}-dimensional", (*p.key, "path"))
        if not p.relative:
            # a relative path is an offset pattern: its points need not be inside
            out = np.flatnonzero(~np.asarray(manifold.contains(path), bool))
            if out.size:
                lo, hi = manifold.bounds()
                raise sc.error(f"path point {int(out[0])} lies outside the manifold",
                               (*p.key, "path", int(out[0])),
                               hint=f"the manifold spans {np.round(lo, 3).tolist()} to "
                                    f"{np.round(hi, 3).tolist()}")


def _devices(sc: S.Scenario, manifold, platform) -> tuple[int, float, float]:
    r_for, n_for, expected = _density()
    n, k, r = sc.count, sc.neighbours, sc.range
    if n is not None and k is not None:
        r = float(r_for(k, n, manifold))
    elif k is not None and r is not None:
        n = int(n_for(k, r, manifold))
    elif k is not None:
        r = float(platform.comm.range)
        n = int(n_for(k, r, manifold))
    elif n is None:
        n = 100
    if r is None:
        r = float(platform.comm.range)
    if n < 1:
        raise sc.error(f"{k} expected neighbours at range {r:g} make fewer than one device",
                       ("devices",))
    return int(n), float(r), float(expected(n, r, manifold))


def _auto_rounds(manifold, radius: float) -> int:
    """Enough rounds for a gradient to cross the manifold a few times."""
    lo, hi = manifold.bounds()
    diameter = float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)))
    return int(min(2000, math.ceil(3 * diameter / radius) + 10))


# ---------------------------------------------------------------------------
# The sensor environment

_SENSOR_KEYS = {"sense1": ("sense", 1), "sense2": ("sense", 2), "sense3": ("sense", 3),
                "is-light": ("is-light", None), "button": ("button", None)}


def build_environment(sc: S.Scenario, period: float, frozen_at: float | None = None):
    """The scenario's sensors as a ``space.sensors.Environment``.

    Sources move with time (paths, ``move-source``): a region is a callable
    of (positions, t) reading the sensor's region at round ``t / period``.
    ``frozen_at`` fixes every source at that round (the settled state of
    an epoch).
    """
    from ..space.sensors import Environment

    env = Environment()
    for name, spec in sc.sensors.items():
        sensor, index = _SENSOR_KEYS[name]
        if spec.outside != 0.0:
            env.set(sensor, spec.outside, index)
        env.set_region(sensor, index, _region_reader(spec, period, frozen_at), spec.value)
    return env


def _region_reader(spec: S.SensorSpec, period: float, frozen_at):
    """The sensor's region as a source: of the positions alone where it
    stays put (so the kernel keeps its readings), else of positions and
    time; either way a function of place and time only (``pure``: the
    reference may re-read it, see ``semantics/incremental.py``)."""
    from ..semantics.incremental import pure

    if spec.carried:
        # membership fixed at a point's first reading: a re-read returns it
        return pure(carried_region(spec.region))
    if frozen_at is not None or not spec.moves():
        region = spec.region_at(frozen_at if frozen_at is not None else 0.0)
        return _stated(lambda positions: region.contains(positions))
    # round k fires in [k·period, (k+1)·period) on every platform (the
    # reference at its start): the floor of t / period is the round; the
    # epsilon guards k·period / period rounding just below k
    return pure(_stated(
        lambda positions, t: spec.region_at(t / period + 1e-6).contains(positions)))


def _stated(fn):
    """``fn`` with its signature stated: a reading asks for it every time
    (``space.sensors`` tells sources of place from sources of place and
    time by it), and working it out costs more than the region test."""
    import inspect

    fn.__signature__ = inspect.signature(fn)
    return fn


def carried_region(region):
    """A region carried by the points inside it when each is first read.

    A point's membership is fixed at its first reading (a device's first
    execution, a mesh point's first round, an added device's arrival), so
    it travels with the device; one reader serves one run (the indices of
    a swarm and of a mesh are different points).
    """
    member = np.zeros(0, dtype=np.int8)          # 0 unknown, 1 in, -1 out

    def read(positions, t, index):
        nonlocal member
        index = np.asarray(index, dtype=np.int64)
        if index.size and index.max() >= member.size:
            member = np.concatenate([member, np.zeros(index.max() + 1 - member.size, np.int8)])
        new = member[index] == 0
        if new.any():
            inside = region.contains(np.asarray(positions)[new])
            member[index[new]] = np.where(inside, 1, -1)
        return member[index] == 1
    read.by_index = True
    return read


# ---------------------------------------------------------------------------
# The runs

def load_program(program, path=()):
    """(Program, file name, source text) from a Program, a path, or Proto text.

    A string is a file if it names one or ends in ``.proto``; otherwise it
    is Proto source text.
    """
    from ..language import loader
    from ..language.core import Program

    if isinstance(program, Program):
        return program, getattr(program, "filename", "<program>"), None
    from ..filekind import check_program

    check_program(program)
    if isinstance(program, Path) or (isinstance(program, str) and "\n" not in program and (
            program.endswith(".proto") or Path(program).is_file())):
        p = Path(program)
        prog = loader.load(p, path=path)
        return prog, str(p), p.read_text(encoding="utf-8")
    return loader.parse(program, filename="<program>", path=path), "<program>", program


def _place(setup: Setup) -> np.ndarray:
    from ..space.placement import place

    sc = setup.scenario
    opts = {k: v for k, v in sc.placement.items() if k != "kind"}
    try:
        return place(sc.placement.get("kind", "uniform"), setup.manifold, setup.count,
                     setup.rngs["placement"], **opts)
    except ScenarioError as e:
        if e.span.line > 0 and e.span.file != sc.file:
            # a line of the positions file: that is where the mistake is
            raise ScenarioError(e.message, span=e.span, hint=e.hint,
                                key="placement.path") from None
        raise _relocate(sc, e, "placement") from None


def _medium(positions, setup: Setup):
    from ..semantics.medium import Medium

    return Medium.from_points(positions, setup.radius, manifold=setup.manifold,
                              period=setup.period)


def _motion(setup: Setup):
    """The reference's matter moves as the platform's bodies may (speed cap)."""
    if not setup.scenario.motion:
        return None
    from ..semantics.motion import Motion

    return Motion(setup.manifold, max_speed=float(setup.platform.body.max_speed))


def run_swarm(program, setup: Setup, positions, env):
    """The discrete path: compiler, VM and kernel on the scenario's platform."""
    from ..kernel import engine

    platform = setup.platform
    if not setup.scenario.motion:
        # motion off: bodies stay where they are even if the program drives mov
        platform = platform.with_(body={"max_speed": 0.0})
    return engine.run(program, _medium(positions, setup), rounds=setup.rounds,
                      environment=env, rng=setup.rngs["swarm"], platform=platform,
                      faults=_faults(setup.scenario, setup, positions), progress=setup.feed)


def _faults(sc: S.Scenario, setup: Setup, positions):
    """Device perturbations (displace, add, remove, drive) as kernel fault
    events, applied just before the perturbed round's first execution."""
    device = [p for p in sc.perturbations if p.kind in ("displace", "add", "remove", "drive")]
    if not device:
        return []
    from ..kernel import faults as K

    rng = setup.rngs["faults"]
    events = []
    for p in device:
        t = p.round * setup.period - 1e-9
        if p.kind == "displace":
            events.append(K.Displace(t, vector=tuple(p.by), region=p.region))
        elif p.kind == "remove":
            events.append(_kill(K, t, p, positions, rng))
        elif p.kind == "drive":
            events.append(K.Drive(t, devices=tuple(p.devices), path=np.asarray(p.path, float),
                                  speed=float(p.speed), relative=p.relative))
        else:
            events.append(K.Add(t, positions=_new_positions(setup, p, rng)))
    return events


def _kill(K, t, p, positions, rng):
    if p.count is None:
        return K.Kill(t, region=p.region)
    inside = np.flatnonzero(p.region.contains(positions)) if p.region is not None \
        else np.arange(len(positions))
    chosen = rng.choice(inside, size=min(p.count, inside.size), replace=False)
    return K.Kill(t, devices=tuple(int(i) for i in np.sort(chosen)))


def _new_positions(setup: Setup, p, rng) -> np.ndarray:
    """``count`` points of the manifold inside the perturbation's region."""
    out = np.empty((0, setup.manifold.dim))
    for _ in range(1000):
        cand = setup.manifold.sample(max(64, 4 * p.count), rng)
        if p.region is not None:
            cand = cand[p.region.contains(cand)]
        out = np.vstack([out, cand])
        if out.shape[0] >= p.count:
            return out[: p.count]
    raise setup.scenario.error("cannot place the added devices: the region and the "
                               "manifold barely overlap", (*p.key, "region"))


def run_reference(program, mesh, setup: Setup, env, rng, rounds=None):
    from ..semantics import reference

    return reference.run(program, mesh, rounds=rounds or setup.rounds, environment=env,
                         rng=rng, motion=_motion(setup),
                         on_round=_counting(_matter_events(setup), setup.feed,
                                            rounds or setup.rounds))


def _counting(on_round, feed, total: int):
    """``on_round`` that also feeds the progress bar (rounds done / total)."""
    if feed is None:
        return on_round

    def hook(k: int, t: float, medium):
        feed(k, total)
        return on_round(k, t, medium) if on_round is not None else None

    return hook


def _stage(progress, setup: Setup, what: str, total: int) -> None:
    """Start a progress stage; with a round counter when the bar has one."""
    rounds = getattr(progress, "rounds", None)
    if rounds is not None:
        setup.feed = rounds(what, total)
    else:
        setup.feed = None
        progress.step(what)


def _matter_events(setup: Setup):
    """The reference's side of ``displace`` when matter moves (motion on):
    before the perturbed round the mesh points inside the region jump by
    the same vector as the swarm's devices, in the same order.

    With motion off the reference is the manifold's fixed continuum and
    stays put (the report then measures how the swarm returns to the same
    answer). ``add``/``remove`` change how many devices sample the
    continuum, not the continuum, and ``drive`` carries identified devices
    the continuum has no counterpart of: neither touches the reference.
    """
    sc = setup.scenario
    shifts = [p for p in sc.perturbations if p.kind == "displace"]
    if not sc.motion or not shifts:
        return None

    def on_round(k: int, t: float, medium):
        due = [p for p in shifts if p.round == k]
        if not due:
            return None
        pos = np.array(medium.positions, dtype=float)
        for p in due:
            inside = np.asarray(p.region.contains(pos), bool)
            v = np.zeros(pos.shape[1])   # as the kernel's displace: padded or cut
            by = np.asarray(p.by, float)[: pos.shape[1]]
            v[: by.size] = by
            pos[inside] += v
        return pos

    return on_round


def _region_anchors(sc) -> tuple:
    """Mesh anchors on the edges of the sensor regions where they start, so
    the reference resolves a source's edge (see ``mesh.region_boundary``)."""
    from ..semantics.mesh import region_boundary

    out = []
    for spec in sc.sensors.values():
        region = spec.region_at(0.0) if hasattr(spec, "region_at") else spec.region
        geom = region.geometry() if hasattr(region, "geometry") else None
        if geom is not None:
            out.append(region_boundary(region, geom))
    return tuple(out)


def mesh_estimate(setup: Setup) -> tuple[int, int | None, float]:
    """(mesh points, refined mesh points or None, bytes both take at once),
    estimated before anything is allocated."""
    from dataclasses import replace

    from ..semantics import mesh as M

    sc = setup.scenario
    spec = M.MeshSpec(setup.manifold, setup.radius,
                      points_per_neighbourhood=float(sc.points_per_neighbourhood),
                      period=setup.period)
    need = M.estimate_bytes(spec)
    refined = None
    if sc.refine:
        finer = replace(spec, points_per_neighbourhood=spec.points_per_neighbourhood * 2)
        refined = finer.count
        need += M.estimate_bytes(finer)
    return spec.count, refined, need


def _size(b: float) -> str:
    for unit, f in (("GiB", 2 ** 30), ("MiB", 2 ** 20)):
        if b >= f:
            return f"{b / f:.1f} {unit}"
    return f"{b / 2 ** 10:.0f} KiB"


def check_mesh_memory(setup: Setup) -> None:
    """The two reference meshes (default and refined) fit ``[reference]
    memory_limit``, or a ScenarioError naming the three levers."""
    n, n2, need = mesh_estimate(setup)
    sc = setup.scenario
    if need <= sc.memory_limit:
        return
    what = f"{n:,} points" + (f" and the refined mesh's {n2:,}" if n2 else "")
    raise ScenarioError(
        f"reference mesh: {what} at {sc.points_per_neighbourhood:g} per neighbourhood "
        f"need about {need / 2 ** 30:.1f} GiB, over the {sc.memory_limit / 2 ** 30:.1f} GiB "
        "memory limit", span=sc.span(("reference",)), key="reference.memory_limit",
        hint=MEMORY_HINT)


MEMORY_HINT = ("lower [reference] points_per_neighbourhood (--points-per-neighbourhood K), "
               "skip the refined mesh (--no-refine), or raise [reference] memory_limit "
               "(bytes, or e.g. \"16 GiB\")")


def make_meshes(setup: Setup):
    from ..semantics import mesh as M

    sc = setup.scenario
    check_mesh_memory(setup)
    try:
        coarse = M.fine_mesh(setup.manifold, setup.radius,
                             points_per_neighbourhood=sc.points_per_neighbourhood,
                             rng=setup.rngs["mesh"], period=setup.period,
                             anchors=_region_anchors(sc), memory_limit=sc.memory_limit)
        refined = M.refine(coarse, rng=setup.rngs["refined_mesh"]) if sc.refine else None
    except ScenarioError as e:
        # a mesh too large for memory, or none inside the manifold: the
        # [reference] settings (or the range they follow) are the user's lever
        key = "reference." + (e.key or "points_per_neighbourhood").split(".")[-1]
        raise ScenarioError(f"reference mesh: {e.message}", span=sc.span(("reference",)),
                            hint=MEMORY_HINT if "GiB" in e.message else e.hint,
                            key=key) from None
    return coarse, refined


# ---------------------------------------------------------------------------
# The whole comparison

class _NoProgress:
    def step(self, what: str) -> None:
        pass

    def done(self, what: str) -> None:
        pass


def load_setup(program, scenario, path, sets, overrides):
    """(Program, file, text, Scenario, warnings): the scenario completed for
    the program (see ``derive.py``) and the flags over it."""
    from .derive import warnings as scenario_warnings

    prog, prog_file, prog_text = load_program(program, path)
    sc = S.apply_overrides(S.load_scenario(scenario, program=prog, sets=sets), **overrides)
    return prog, prog_file, prog_text, sc, scenario_warnings(prog, sc)


def compare(program, scenario=None, *, progress=None, path=(), sets=(), jobs=None,
            **overrides) -> Report:
    """Run the swarm and the reference on one scenario and compare them.

    Args:
        program: a path to a ``.proto`` file, Proto text, or a core Program.
        scenario: a path to a TOML scenario, a TOML text, a dict, or None
            for the embedded default.
        progress: an object with ``step(what)`` / ``done(what)`` (the CLI's
            progress bar); None for silence.
        path: extra library search directories for the program.
        sets: ``"key=value"`` overrides of single scenario keys (``--set``).
        jobs: processes to use: 1 runs everything here; 2 or more (the
            default: ``PROTO_REF_JOBS``, else one per core) runs the refined
            reference in a forked child beside the swarm when it is large
            enough to gain (``beside.py``). The same bits either way.
        **overrides: ``count``, ``neighbours``, ``range``, ``platform``,
            ``rounds``, ``duration``, ``seed``, ``motion``,
            ``points_per_neighbourhood``, ``refine`` — over the file's values.

    Returns:
        A ``Report``.
    """
    t0 = time.perf_counter()
    progress = progress or _NoProgress()
    prog, prog_file, prog_text, sc, warnings = load_setup(program, scenario, path, sets,
                                                          overrides)
    setup = resolve(sc)
    check_mesh_memory(setup)      # before placing a device or running a round
    check_actuators(prog, sc)
    env = build_environment(sc, setup.period)
    timing = {}

    progress.step("placing devices")
    positions = _place(setup)
    # meshes first: a mesh too large for memory should fail before any run
    n, n2, need = mesh_estimate(setup)
    progress.step(f"building the reference meshes ({n:,}" + (f" + {n2:,}" if n2 else "")
                  + f" points, about {_size(need)})")
    t = time.perf_counter()
    mesh, refined = make_meshes(setup)
    timing["mesh_s"] = time.perf_counter() - t
    # the refined reference, on the second core while the swarm runs here
    beside = _start_refined(prog, refined, setup, sc, jobs)
    try:
        _stage(progress, setup, f"swarm ({setup.count} devices)", setup.rounds)
        t = time.perf_counter()
        swarm = run_swarm(prog, setup, positions, env)
        timing["swarm_s"] = time.perf_counter() - t
        _stage(progress, setup, f"reference ({mesh.n} mesh points)", setup.rounds)
        t = time.perf_counter()
        # each run its own environment: a carried sensor remembers its points
        ref = run_reference(prog, mesh, setup, build_environment(sc, setup.period),
                            setup.rngs["reference"])
        timing["reference_s"] = time.perf_counter() - t

        plan = output_plan(prog, sc, swarm, ref)
        settled = _settled_references(prog, sc, setup, mesh, plan, progress, timing)
        ref2 = _finish_refined(beside, refined, setup, progress, timing)
    except BaseException:
        if beside is not None:
            beside.cancel()
        raise

    setup.feed = None
    progress.step("computing the approximation error")
    t = time.perf_counter()
    outputs, series, arrays = compare_outputs(
        plan, setup=setup, swarm=swarm, swarm_positions=positions, ref=ref, mesh=mesh,
        ref2=ref2, refined=refined, settled=settled, program=prog)
    timing["metrics_s"] = time.perf_counter() - t
    timing["total_s"] = time.perf_counter() - t0
    progress.done("done")

    lo, hi = setup.manifold.bounds()
    violations = sorted({v for o in outputs for v in o["abstraction_violations"]})
    data = {
        "schema": SCHEMA,
        "program": {"file": prog_file, "text": prog_text,
                    "abstraction_violations": violations,
                    "abstraction_note": ("each of these primitives " + VIOLATION_SENTENCE)
                    if violations else None},
        "scenario": sc.to_dict(),
        "reference": {"mesh_points": int(mesh.n),
                      "points_per_neighbourhood": sc.points_per_neighbourhood,
                      "refined_mesh_points": int(refined.n) if refined is not None else None,
                      "refined_beside": bool(beside is not None and beside.forked),
                      "engine": ref.engine},
        "swarm": {"engine": swarm.engine, "devices": int(setup.count),
                  "info": {k: v for k, v in swarm.info.items()
                           if isinstance(v, (int, float, str, bool))}},
        "outputs": outputs,
        "warnings": warnings,
        "timing": timing,
        "series": series,
        "manifold_bounds": [np.asarray(lo).tolist(), np.asarray(hi).tolist()],
    }
    from .frames import Runs

    # the traces stay on the report for round-by-round views (the player,
    # per-device tables); they are never written into the JSON
    return Report(data=data, arrays=arrays,
                  runs=Runs(setup=setup, plan=plan, swarm=swarm, reference=ref, mesh=mesh,
                            initial_positions=positions))


def _start_refined(prog, refined, setup: Setup, sc, jobs):
    """The refined reference's run, started beside this process when it
    gains (``beside.Beside``), else left to run here at its turn. Its
    generator is drawn now, as a serial run draws it: the reference's
    stream spawns it and nothing else does."""
    if refined is None:
        return None
    from ..semantics import reference  # noqa: F401 - imported before any fork
    from .beside import Beside

    rng = np.random.default_rng(setup.rngs["reference"].bit_generator.seed_seq.spawn(1)[0])
    return Beside(_refined_run, prog, refined, setup, sc, rng, jobs=jobs,
                  work=int(refined.n) * int(setup.rounds))


def _refined_run(prog, refined, setup: Setup, sc, rng):
    """(trace, seconds) of the reference on the refined mesh. In a child the
    progress feed is dropped (the child never draws), and so is the medium
    the trace ends on (a moved mesh holds closures that do not pickle; the
    parent has the mesh and the trace's last positions, ``_ended_on``)."""
    from . import beside

    if beside.IN_CHILD:
        setup.feed = None
    t = time.perf_counter()
    trace = run_reference(prog, refined, setup, build_environment(sc, setup.period), rng)
    secs = time.perf_counter() - t
    if beside.IN_CHILD:
        trace.info["medium"] = trace.info.get("medium") is not refined   # moved?
    return trace, secs


def _ended_on(trace, refined):
    """The medium a child's refined trace ended on: the mesh itself, or the
    mesh moved to the positions of its last round."""
    moved = trace.info.get("medium")
    if isinstance(moved, bool):
        trace.info["medium"] = refined.moved(trace.rounds[-1].positions) if moved else refined


def _finish_refined(beside, refined, setup: Setup, progress, timing):
    if beside is None:
        return None
    label = f"refined reference ({refined.n} mesh points)"
    if beside.forked:
        progress.step(f"finishing the {label}, run beside the swarm")
    # run here (no child, or it failed): this process's stage and counter
    trace, secs = beside.result(here=lambda: _stage(progress, setup, label, setup.rounds))
    _ended_on(trace, refined)
    timing["refined_reference_s"] = secs
    return trace


def _settled_references(prog, sc, setup, mesh, plan, progress, timing):
    """For each epoch that a source move starts: the reference's settled
    state with the sources where they end, run from scratch (so the target
    of 'settled' is what the continuum converges to, not the reference's
    own transient)."""
    if sc.motion or not any(o.kind in ("scalar", "boolean") and o.truth == "reference"
                            for o in plan):
        return {}
    from .metrics import epochs

    out = {}
    moves = {p.round for p in sc.perturbations if p.kind == "move-source"}
    t = time.perf_counter()
    for start, stop in epochs(setup.rounds, sc.perturbation_rounds()):
        if start not in moves:
            continue
        _stage(progress, setup, f"settled reference, source moved at round {start}",
               setup.rounds)
        env = build_environment(sc, setup.period, frozen_at=stop - 1)
        out[start] = run_reference(prog, mesh, setup, env,
                                   np.random.default_rng(sc.seed + 7919 * (start + 1)))
    if out:
        timing["settled_reference_s"] = time.perf_counter() - t
    return out


def swarm_only(program, scenario=None, *, progress=None, path=(), sets=(), **overrides):
    """Run only the discrete swarm of a scenario: (Trace, Setup); the
    scenario's warnings are ``setup.warnings``."""
    progress = progress or _NoProgress()
    prog, _, _, sc, warnings = load_setup(program, scenario, path, sets, overrides)
    setup = resolve(sc)
    setup.warnings = warnings
    env = build_environment(sc, setup.period)
    positions = _place(setup)
    _stage(progress, setup, f"swarm ({setup.count} devices)", setup.rounds)
    return run_swarm(prog, setup, positions, env), setup
