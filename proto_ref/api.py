"""The public entry points ``evaluate`` and ``reference``, and the engine
registry.

``evaluate`` is the quick way to ask what a program computes: it places
devices, runs an engine, and returns each device's final value as plain
Python. Engines share one signature::

    run(program, medium, *, rounds, environment, rng, platform) -> Trace

``"reference"`` is the synchronous reference driver on the devices as the
medium (ideal measurements, Voronoi weights). Other engines register
lazily by module path, so this module imports nothing above ``semantics``.
"""

from __future__ import annotations

import importlib
import inspect
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .language.errors import ProtoError, ScenarioError
from .runtime import Trace, to_python

# Default arena of MIT Proto's simulator: 132 x 100 m, range 15, 1 s rounds.
DEFAULT_RANGE = 15.0
DEFAULT_PERIOD = 1.0


def _reference_engine(program, medium, *, rounds, environment, rng, platform=None,
                      watch=()) -> Trace:
    from .semantics import reference as _ref

    static_check(program)
    return _ref.run(program, medium, rounds=rounds, environment=environment, rng=rng,
                    watch=watch, motion=_reference_motion(medium, platform))


def static_check(program) -> None:
    """Reject a statically ill-typed program before the reference runs it.

    The compiled path type-checks every program before it runs, so an
    ill-typed part is an error even where no device ever evaluates it (a
    branch never taken). The reference applies the same check so the two
    engines give the same located error on every input.
    """
    from .compiler.api import type_check

    type_check(program)


def _reference_motion(medium, platform):
    """The reference's points move under ``mov`` as the platform's bodies do
    (the VM's kernel moves them; the semantics moves the matter alike)."""
    from .platforms import load_platform
    from .semantics.motion import Motion

    body = load_platform(platform if platform is not None else "sim").body
    return Motion(getattr(medium, "manifold", None), max_speed=float(body.max_speed))


# name -> a callable, or a list of "module:function" candidates tried in order
ENGINES: dict[str, object] = {
    "reference": _reference_engine,
    "vm": ["proto_ref.kernel.engine:run", "proto_ref.vm.ideal:run"],
}


def _resolve(spec) -> Callable | None:
    if callable(spec):
        return spec
    for candidate in spec:
        mod_name, _, fn_name = candidate.partition(":")
        try:
            mod = importlib.import_module(mod_name)
        except ModuleNotFoundError as e:
            if e.name and mod_name.startswith(e.name):
                continue  # that engine is not built (yet)
            raise
        fn = getattr(mod, fn_name, None)
        if fn is not None:
            return fn
    return None


def available_engines() -> list[str]:
    return [name for name, spec in ENGINES.items() if _resolve(spec) is not None]


def get_engine(name: str) -> Callable:
    """The run function of engine ``name``, or a ProtoError listing the others."""
    spec = ENGINES.get(name)
    fn = _resolve(spec) if spec is not None else None
    if fn is None:
        what = "unknown engine" if spec is None else "engine not available"
        raise ProtoError(f"{what} '{name}'; available engines: "
                         f"{', '.join(available_engines())}", key="engine")
    return fn


# ---------------------------------------------------------------- arguments

class ArgumentValueError(ScenarioError, ValueError):
    """A bad argument value: a ``ValueError`` for API callers, a located
    ``ProtoError`` (key = the argument) for the CLI, which exits 65."""


class ArgumentTypeError(ScenarioError, TypeError):
    """An argument of the wrong type (a ``TypeError`` and a ``ProtoError``)."""


def _int_arg(name: str, v, *, least: int = 0, most: int | None = None,
             limit: str | None = None) -> int:
    """``v`` as an int (numpy integers too), in ``[least, most]`` and the limit."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
        raise ArgumentTypeError(f"{name} must be an integer, got {type(v).__name__} {v!r}",
                                key=name)
    v = int(v)
    if v < least or (most is not None and v > most):
        where = f"at least {least}" if most is None else f"between {least} and {most}"
        raise ArgumentValueError(f"{name} must be {where}, got {v}", key=name)
    if limit is not None:
        from . import limits

        bad = limits.exceeded(limit, v, name)
        if bad:
            raise ArgumentValueError(bad, key=name, hint=limits.hint(limit))
    return v


def _float_arg(name: str, v, *, least: float, most: float) -> float:
    """``v`` as a finite float in ``[least, most]`` (numpy numbers too)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer,
                                                             np.floating)):
        raise ArgumentTypeError(f"{name} must be a number, got {type(v).__name__} {v!r}",
                                key=name)
    f = float(v)
    if not (least <= f <= most):        # also refuses nan and inf
        raise ArgumentValueError(f"{name} must be a finite number between {least:g} and "
                                 f"{most:g}, got {f:g}", key=name)
    return f


def _path_arg(path) -> tuple:
    """Search-path entries: one path (a string is one entry, never its
    characters) or an iterable of paths."""
    if path is None:
        return ()
    if isinstance(path, (str, bytes, os.PathLike)):
        return (os.fsdecode(path),)
    try:
        entries = tuple(path)
    except TypeError:
        raise ArgumentTypeError(f"path must be a directory or a list of directories, got "
                                f"{type(path).__name__}", key="path") from None
    for e in entries:
        if not isinstance(e, (str, bytes, os.PathLike)):
            raise ArgumentTypeError(f"path entries must be directories (str or Path), got "
                                    f"{type(e).__name__} {e!r}", key="path")
    return tuple(os.fsdecode(e) for e in entries)


def _str_arg(name: str, v) -> str:
    if not isinstance(v, str):
        raise ArgumentTypeError(f"{name} must be a string, got {type(v).__name__} {v!r}",
                                key=name)
    return v


# the largest communication range, the smallest (metres); as in scenarios
_RANGE = (1e-6, 1e9)
_MAX_SEED = 2**64 - 1


# ---------------------------------------------------------------- inputs

def load_program(source, *, path=()):
    """A Program from Proto text, a path to a .proto file, or a Program."""
    from .language.core import Program
    from .language import loader

    if isinstance(source, Program):
        return source
    if not isinstance(source, (str, os.PathLike)):
        raise ArgumentTypeError(f"source must be Proto text, a .proto path or a Program, got "
                                f"{type(source).__name__}", key="source")
    path = _path_arg(path)
    from .filekind import check_program

    check_program(source)
    if isinstance(source, os.PathLike) or (
            isinstance(source, str) and source.endswith(".proto") and "(" not in source
            and "\n" not in source):
        p = Path(source)
        if not p.is_file():
            raise ProtoError(f"no such program file '{p}'", key="source")
        return loader.load(p, path=tuple(path))
    return loader.parse(source, path=tuple(path))


def read_positions(positions) -> np.ndarray:
    """An (N, d) float array from an array or a CSV file (columns x,y[,z])."""
    if isinstance(positions, (str, os.PathLike)):
        from .io.read import NotRegular, TooLarge, read_bytes

        p = Path(positions)
        try:
            text = read_bytes(p, "positions").decode("utf-8-sig")   # a BOM is harmless
        except OSError as e:
            raise ScenarioError(f"cannot read positions file '{p}': {e.strerror}",
                                key="positions") from None
        except (NotRegular, TooLarge) as e:
            raise ScenarioError(f"cannot read positions file '{p}': {e}", key="positions",
                                hint=getattr(e, "hint", None)) from None
        except UnicodeDecodeError:
            raise ScenarioError(f"positions file '{p}' is not UTF-8 text",
                                key="positions") from None
        lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
        if lines and not _numeric(lines[0]):
            lines = lines[1:]      # a header such as "x,y"
        try:
            arr = np.array([[float(c) for c in ln.split(",")] for ln in lines], dtype=float)
        except ValueError:
            raise ScenarioError(f"{p}: positions must be numbers in columns x,y[,z]",
                                key="positions") from None
    else:
        try:
            arr = np.asarray(positions, dtype=float)
        except (TypeError, ValueError):
            raise ArgumentTypeError("positions must be an N x d array of numbers or a CSV "
                                    "file", key="positions") from None
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] == 0 or not 1 <= arr.shape[1] <= 3:
        raise ScenarioError(f"positions must be an N x d array with N >= 1 and d in 1..3, "
                            f"got shape {arr.shape}", key="positions")
    if not np.isfinite(arr).all():
        raise ScenarioError("positions must be finite", key="positions")
    return arr


def _numeric(line: str) -> bool:
    try:
        [float(c) for c in line.split(",")]
        return True
    except ValueError:
        return False


def place_devices(devices: int, rng: np.random.Generator) -> np.ndarray:
    """MIT Proto's default placement: uniform in the 132 x 100 arena."""
    if devices < 1:
        raise ScenarioError(f"devices must be at least 1, got {devices}", key="devices")
    if devices == 1:
        return np.zeros((1, 2))
    from .space.placement import default_arena, uniform

    return uniform(default_arena(), devices, rng)


# ---------------------------------------------------------------- public

def evaluate(source, *, backend: str | None = None, **kwargs) -> list:
    from .vm.backends import check, using

    if backend is not None:
        check(_str_arg("backend", backend))
    with using(backend):
        return _evaluate(source, **kwargs)


def _evaluate(source, *, devices: int = 1, rounds: int = 1, engine: str = "reference",
              seed: int = 0, path=(), platform: str = "sim", positions=None,
              radius: float | None = None, trace=None, trace_out=None, watch=(),
              _run: bool = False, scenario=None, sets=()) -> list:
    """Run a program and return each device's final-round value.

    Args:
        source: Proto text, or a path to a ``.proto`` file (or a Program).
        devices: number of devices, placed uniformly at random in MIT
            Proto's default arena (132 x 100 m); one device sits at the origin.
        rounds: number of rounds (one per second).
        engine: ``"reference"`` or another registered engine (``ENGINES``).
        seed: seeds the placement and every random choice of the run.
        path: extra library search directories.
        platform: platform model for engines that use one.
        positions: an N x d array or a CSV file; fixes placement and devices.
        radius: communication range (default 15).
        trace: device ids whose execution the VM prints (disassembly with
            the top of the stack, instruction by instruction); only engines
            that take a ``trace`` argument (``"vm"``) can trace.
        trace_out: the stream for the trace (default stderr).
        watch: device ids whose rounds are kept (see ``evaluate_run``,
            which returns them).
        scenario: None (no sensor defined: each reads its default), ``"default"``
            (the sensor regions of the default scenario completed for the
            program, on the arena above), or a scenario (TOML path or text,
            dict): its manifold, devices, placement, range, sensors and
            platform, with ``devices``/``rounds``/``platform``/``radius``
            given here over it (``None`` to keep the scenario's).
        sets: ``"key=value"`` overrides of single scenario keys.
        backend: the VM backend of engine ``"vm"`` (``vm.backends.BACKENDS``;
            None: the default, ``"auto"``); every backend gives the same values.

    Returns:
        One entry per device in device order: a float, or nested lists for tuples.
    """
    from .semantics.medium import Medium
    from .space.sensors import Environment

    engine = _str_arg("engine", engine)
    if platform is not None:                  # None: the scenario's
        platform = _str_arg("platform", platform)
    if devices is not None:
        devices = _int_arg("devices", devices, least=1, limit="devices")
    if rounds is not None:
        rounds = _int_arg("rounds", rounds, least=1, limit="rounds")
    seed = _int_arg("seed", seed, least=0, most=_MAX_SEED)
    path = _path_arg(path)
    if radius is not None:
        radius = _float_arg("radius", radius, least=_RANGE[0], most=_RANGE[1])
    run = get_engine(engine)
    extra = {}
    if trace is not None:
        if "trace" not in inspect.signature(run).parameters:
            raise ProtoError(f"engine '{engine}' cannot trace execution; tracing needs "
                             "--engine vm", key="trace")
        if isinstance(trace, (str, bytes)) or not hasattr(trace, "__iter__"):
            raise ArgumentTypeError(f"trace must be a list of device ids, got {trace!r}",
                                    key="trace")
        extra = {"trace": list(trace), "trace_out": trace_out}
    program = load_program(source, path=path)
    if scenario is not None and scenario != "default":
        return _evaluate_on_scenario(program, run, extra, scenario, sets, devices=devices,
                                     rounds=rounds, seed=seed, platform=platform,
                                     positions=positions, radius=radius, watch=watch,
                                     engine=engine, keep_run=_run)
    devices = 1 if devices is None else devices
    rounds = 1 if rounds is None else rounds
    platform = "sim" if platform is None else platform
    if rounds < 1:
        raise ScenarioError(f"rounds must be at least 1, got {rounds}", key="rounds")
    rng = np.random.default_rng(seed)
    pts = read_positions(positions) if positions is not None else place_devices(devices, rng)
    r = DEFAULT_RANGE if radius is None else float(radius)
    if not r > 0:
        raise ScenarioError(f"radius must be > 0, got {radius}", key="radius")
    from . import limits

    bad = limits.exceeded("device_rounds", pts.shape[0] * rounds,
                          "devices x rounds (every round is kept)")
    if bad:
        raise ArgumentValueError(bad, key="rounds", hint=limits.hint("device_rounds"))
    if trace is not None:
        _check_trace(extra["trace"], pts.shape[0])
    _watch(run, engine, watch, pts.shape[0], extra)
    medium = Medium.from_points(pts, r, period=DEFAULT_PERIOD)
    env = Environment()
    if scenario == "default":
        from .compare import runner as _runner
        from .compare import scenario as _scenario

        sc = _scenario.load_scenario(None, program=program, sets=sets)
        env = _runner.build_environment(sc, DEFAULT_PERIOD)
    result = run(program, medium, rounds=rounds, environment=env, rng=rng,
                 platform=platform, **extra)
    if _run:
        return result, pts.shape[0]
    value = result.final.value
    return [to_python(value, i) for i in range(pts.shape[0])]


def _watch(run, engine, watch, n: int, extra: dict) -> None:
    if isinstance(watch, (str, bytes)) or not hasattr(watch, "__iter__"):
        raise ArgumentTypeError(f"watch must be a list of device ids, got {watch!r}",
                                key="watch")
    if watch:
        if "watch" not in inspect.signature(run).parameters:
            raise ProtoError(f"engine '{engine}' cannot watch devices", key="watch")
        _check_trace(list(watch), n, what="watch")
        extra["watch"] = [int(i) for i in watch]


def _evaluate_on_scenario(program, run, extra, scenario, sets, *, devices, rounds, seed,
                          platform, positions, radius, watch, engine, keep_run):
    """``evaluate`` on a scenario's manifold, devices, sensors and platform."""
    from .compare import runner as _runner
    from .compare import scenario as _scenario
    from .semantics.medium import Medium

    sc = _scenario.apply_overrides(
        _scenario.load_scenario(scenario, program=program, sets=sets),
        count=devices, rounds=rounds, platform=platform, seed=seed, range=radius)
    _drop_perturbations(sc)
    setup = _runner.resolve(sc)
    pts = read_positions(positions) if positions is not None else _runner._place(setup)
    if "trace" in extra:
        _check_trace(extra["trace"], pts.shape[0])
    _watch(run, engine, watch, pts.shape[0], extra)
    medium = Medium.from_points(pts, setup.radius, manifold=setup.manifold,
                                period=setup.period)
    env = _runner.build_environment(sc, setup.period)
    result = run(program, medium, rounds=setup.rounds, environment=env,
                 rng=setup.rngs["swarm"], platform=setup.platform, **extra)
    if keep_run:
        return result, pts.shape[0]
    return [to_python(result.final.value, i) for i in range(pts.shape[0])]


def _drop_perturbations(sc) -> None:
    """``evaluate`` runs the scenario's setting, not its experiment: no
    perturbation (a source's ``move-source`` jumps among them)."""
    import copy

    sc.perturbations = []
    sensors = {}
    for name, spec in sc.sensors.items():
        spec = copy.copy(spec)
        spec.jumps = ()
        sensors[name] = spec
    sc.sensors = sensors


@dataclass
class Evaluation:
    """A whole ``evaluate`` run: final values, probes and watched devices.

    ``values[i]``: device i's final value; ``probes[i]``: ``{channel:
    value}`` device i wrote in the last round; ``watch[i]``: one snapshot
    per execution of a watched device (value, probes, neighbours, and the
    exports received from each neighbour; ``proto_ref.watch``).
    """

    values: list
    probes: list
    watch: dict
    trace: Trace


evaluate.__doc__ = _evaluate.__doc__


def evaluate_run(source, *, watch=(), **kwargs) -> Evaluation:
    """``evaluate`` keeping what a debugger wants (same arguments, plus
    ``watch``: device ids to follow round by round)."""
    from .watch import probes_of

    result, n = evaluate(source, watch=watch, _run=True, **kwargs)
    final = result.final
    return Evaluation(values=[to_python(final.value, i) for i in range(n)],
                      probes=[probes_of(final, i) for i in range(n)],
                      watch=dict(result.info.get("watch", {})), trace=result)


def _check_trace(ids, n: int, what: str = "trace") -> None:
    """Trace (or watch) ids must name devices ``0..n-1`` (before the engine runs)."""
    for d in ids:
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)):
            raise ScenarioError(f"{what} devices must be integer device ids, got {d!r}",
                                key=what)
        if not 0 <= int(d) < n:
            raise ScenarioError(f"{what} device {d} does not exist: there "
                                f"{'is 1 device (0)' if n == 1 else f'are {n} devices (0..{n - 1})'}",
                                key=what)


def reference(program, scenario_or_medium, rounds: int | None = None, *, seed: int = 0,
              environment=None, motion=None) -> Trace:
    """The reference trace of ``program`` on a medium or a scenario.

    Args:
        program: a Program, Proto text or a .proto path.
        scenario_or_medium: a ``Medium`` (a fine mesh or a device set), or a
            scenario (a ``compare`` Scenario, a TOML path or text, a dict):
            then the run is on the scenario's fine mesh, with its sensors
            and (if it moves) its motion.
        rounds: number of rounds (default: the scenario's).
        seed: seeds every random choice of the run (a scenario's mesh is
            drawn from the scenario's own seed).
        environment: sensor environment (default: the scenario's, or defaults).
        motion: a ``semantics.motion.Motion`` (default: the scenario's, or none).
    """
    from .semantics import reference as _ref

    prog = load_program(program)
    seed = _int_arg("seed", seed, least=0, most=_MAX_SEED)
    if rounds is not None:
        rounds = _int_arg("rounds", rounds, least=1, limit="rounds")
    rng = np.random.default_rng(seed)
    medium = scenario_or_medium
    if not hasattr(medium, "neighbourhood"):
        from .compare import runner as _runner
        from .compare import scenario as _scenario

        setup = _runner.resolve(_scenario.load_scenario(scenario_or_medium))
        medium, _ = _runner.make_meshes(_replace_refine(setup))
        if environment is None:
            environment = _runner.build_environment(setup.scenario, setup.period)
        if motion is None:
            motion = _runner._motion(setup)
        rounds = setup.rounds if rounds is None else rounds
    if rounds is None:
        raise ScenarioError("rounds is needed when running on a medium", key="rounds")
    return _ref.run(prog, medium, rounds=rounds, environment=environment, rng=rng,
                    motion=motion)


def _replace_refine(setup):
    """The setup without the refined mesh (one reference run needs one mesh)."""
    import copy

    sc = copy.copy(setup.scenario)
    sc.refine = False
    return copy.copy(setup).__class__(**{**setup.__dict__, "scenario": sc})
