"""Scenarios: the manifold, devices, sensors and perturbations of a comparison.

A scenario is a TOML file (read with ``tomllib``) — see ``docs/guide.md``
and ``examples/*.toml``. Every key is validated here; an error names the
file, the line and the key (``ScenarioError``), found by ``KeyLocator``
since ``tomllib`` keeps no positions. ``load_scenario`` returns a
``Scenario`` whose device count and range may still be open ("15 expected
neighbours"); ``resolve`` (in ``runner.py``) closes them against the
manifold and the platform.

Top-level keys::

    extends                    a scenario file this one changes (extends.py)
    name, description          free text
    seed                       int >= 0
    platform                   platform name or file (sim, swarmbot, ...)
    exports                    round timing: broadcast, live or triple (default: the
                               platform's [timing] exports; kernel/timing.py)
    rounds | duration          rounds (int > 0) or seconds (float > 0)
    round_period               seconds per round (default: the platform's)
    motion                     bool: robots move (mov) and the reference's matter too
    [manifold]                 passed to space.manifold.Manifold.from_spec
    [devices]                  count, neighbours (expected), range
    [placement]                kind (+ options for space.placement.place)
    [sensors.<name>]           region, value, outside, path (moving source), carried
    [[perturbations]]          round|time, kind, sensor, to, by, region, count,
                               device, path, speed, relative (drive)
    [reference]                points_per_neighbourhood, refine, k_interpolate
    [[outputs]]                name, actuator, kind, covariate, sensor, bins,
                               bin_width, tolerance, truth, threshold
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..language.errors import ScenarioError, Span, remember_source
from . import regions as R
from .checks import COORD_MAX, Checker as _Checker, PathPoint as _PathPoint, tname as _tname
from .extends import KEY as EXTENDS, resolve as resolve_extends
from .locate import KeyLocator, split_key
from .tomlout import dump_toml as _dump_toml

SENSOR_NAMES = ("sense1", "sense2", "sense3", "is-light", "button")
PERTURBATION_KINDS = ("move-source", "displace", "remove", "add", "drive")
# what a drive's ``device = "leader"`` names: elect-leader (id) elects the
# least identifier, and device ids are the placement's row indices
LEADER_ID = 0
OUTPUT_KINDS = ("auto", "scalar", "boolean", "vector", "motion")
COVARIATES = ("source", "leader", "zero", "reference", "none")
TRUTHS = ("reference", "covariate")

DEFAULT_TOML = """\
# The default scenario: `proto-ref compare prog.proto` with no --scenario.
name = "default"
description = "2D box 100 m x 100 m, about 15 expected neighbours, sim platform"
seed = 0
platform = "sim"
rounds = 45
motion = false

[manifold]
kind = "box"
lo = [0.0, 0.0]
hi = [100.0, 100.0]

[devices]
count = 400
neighbours = 15

[placement]
kind = "uniform"

# sense 1 (is-orange): a source disk near the lower-left corner
[sensors.sense1]
region = { shape = "disk", center = [15.0, 15.0], radius = 8.0 }

[sensors.is-light]
region = { shape = "disk", center = [70.0, 70.0], radius = 10.0 }

[reference]
points_per_neighbourhood = 100
refine = true
"""

# Documented ranges (docs/guide.md): lengths (range, bin widths) from a
# micrometre, round periods from a microsecond; coordinates, lengths and
# speeds at most checks.COORD_MAX; a seed fits numpy's 64 bits. Device and
# round counts are resource limits (proto_ref.limits), raised by their knob.
MIN_LENGTH = 1e-6
MIN_PERIOD = 1e-6
MIN_NEIGHBOURS = 1e-3
MAX_SEED = 2**64 - 1
MAX_BINS = 10_000

# the keys of a [manifold] table per kind; any kind may carry obstacles
MANIFOLD_KEYS = {"interval": ("a", "b", "lo", "hi"), "box": ("lo", "hi"),
                 "disk": ("center", "r", "radius"), "ball": ("center", "r", "radius"),
                 "polygon": ("shell", "holes"), "union": ("parts",)}

_TOP_KEYS = ("name", "description", "program", "seed", "platform", "exports", "rounds",
             "duration",
             "round_period", "motion", "manifold", "devices", "placement", "sensors",
             "perturbations", "reference", "outputs")


# ---------------------------------------------------------------------------
# The resolved records

@dataclass
class SensorSpec:
    """A region-valued sensor: ``value`` inside ``region``, ``outside`` elsewhere.

    ``path`` is a moving source: ((round, centre), ...) piecewise linear in
    rounds, held constant before the first and after the last point.
    ``jumps`` are ``move-source`` perturbations: ((round, centre), ...).
    """

    name: str
    region: R.Region
    value: float = 1.0
    outside: float = 0.0
    path: tuple = ()
    jumps: tuple = ()
    key: tuple = ()
    # carried: the devices (and the reference's matter) inside the region
    # when first read keep the sensor wherever they go -- a property of
    # those robots (the paper's movers and rescuers), not of a place
    carried: bool = False

    def center_at(self, round_: float) -> np.ndarray:
        c = np.asarray(self.region.center, float)
        if self.path:
            rs = np.array([p[0] for p in self.path], float)
            cs = np.array([p[1] for p in self.path], float)
            c = np.array([np.interp(round_, rs, cs[:, j]) for j in range(cs.shape[1])])
        for r, to in self.jumps:
            if round_ >= r:
                c = np.asarray(to, float)
        return c

    def region_at(self, round_: float) -> R.Region:
        if not self.path and not self.jumps:
            return self.region
        return self.region.moved_to(self.center_at(round_))

    def moves(self) -> bool:
        return bool(self.path or self.jumps)

    def field(self, positions, round_: float) -> np.ndarray:
        inside = self.region_at(round_).contains(positions)
        return np.where(inside, self.value, self.outside).astype(float)


@dataclass
class Perturbation:
    kind: str
    round: int
    sensor: str | None = None
    to: tuple | None = None
    by: tuple | None = None
    region: R.Region | None = None
    count: int | None = None
    devices: tuple | None = None     # drive: device ids
    path: tuple | None = None        # drive: polyline vertices
    speed: float | None = None       # drive: along the path, units per second
    relative: bool = False           # drive: the devices keep their offsets
    key: tuple = ()

    def to_dict(self) -> dict:
        d = {"kind": self.kind, "round": self.round}
        for k in ("sensor", "to", "by", "count", "devices", "speed"):
            v = getattr(self, k)
            if v is not None:
                d[k] = list(v) if isinstance(v, tuple) else v
        if self.path is not None:
            d["path"] = [list(c) for c in self.path]
            d["relative"] = self.relative
        if self.region is not None:
            d["region"] = self.region.to_dict()
        return d


@dataclass
class OutputSpec:
    """What to compare: the program's value, or one actuator."""

    name: str = "value"
    actuator: str | None = None
    kind: str = "auto"
    covariate: str = "source"
    sensor: str | None = None
    bins: int = 10
    bin_width: float | None = None
    tolerance: float = 0.05
    truth: str = "reference"
    threshold: float | None = None

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass
class Scenario:
    file: str
    text: str
    name: str = ""
    description: str = ""
    seed: int = 0
    platform: str = "sim"
    exports: str | None = None      # overrides the platform's [timing] exports
    rounds: int | None = None
    duration: float | None = None
    round_period: float | None = None
    motion: bool = False
    manifold: dict = field(default_factory=dict)
    count: int | None = None
    neighbours: float | None = None
    range: float | None = None
    placement: dict = field(default_factory=lambda: {"kind": "uniform"})
    sensors: dict = field(default_factory=dict)
    perturbations: list = field(default_factory=list)
    points_per_neighbourhood: int = 200
    refine: bool = True
    k_interpolate: int = 4
    memory_limit: float = 4 * 2 ** 30     # bytes both reference meshes may take
    outputs: list = field(default_factory=list)
    _times: list = field(default_factory=list, repr=False)   # (obj, attr, seconds, key)
    overridden: dict = field(default_factory=dict)   # setting -> command-line flag
    # the file's keys with its extends chain folded in (before the default
    # completes it and --set applies), and the chain's files, this one first
    data: dict = field(default_factory=dict, repr=False)
    layers: list = field(default_factory=list, repr=False)
    set_keys: list = field(default_factory=list, repr=False)   # --set key paths, in order

    def span(self, key) -> Span:
        if isinstance(key, str):
            key = split_key(key)
        key = tuple(key)
        for path in reversed(self.set_keys):   # a value --set gave is the flag's
            n = min(len(path), len(key))
            if path[:n] == key[:n]:
                return Span("--set " + ".".join(str(p) for p in path))
        file, text = self.file, self.text
        for layer in self.layers:       # an inherited key is in the file it came from
            if layer.owns(tuple(key)):
                file, text = layer.file, layer.text
                break
        line, col = KeyLocator(text).find(key) if text else (0, 0)
        return Span(file, line, col)

    def error(self, message: str, key, hint: str | None = None) -> ScenarioError:
        dotted = ".".join(str(k) for k in key)
        span = self.span(key)
        if span.file.startswith("--set "):
            # the value came from the command line: name the flag, not a file line
            given = span.file[len("--set "):]
            extra = "" if given == dotted else f" (from --set {given})"
            return ScenarioError(message + extra, span=Span("--set"), hint=hint, key=dotted)
        return ScenarioError(f"{message} (key '{dotted}')", span=span, hint=hint, key=dotted)

    def source_sensor(self, name: str | None = None) -> SensorSpec | None:
        """The sensor whose region is the default source (sense1 first)."""
        if name is not None:
            return self.sensors.get(name)
        for n in SENSOR_NAMES:
            if n in self.sensors:
                return self.sensors[n]
        return next(iter(self.sensors.values()), None)

    def perturbation_rounds(self) -> list[int]:
        return sorted({p.round for p in self.perturbations})

    def to_dict(self) -> dict:
        """The resolved settings, as the report's ``scenario`` key."""
        return {
            "file": self.file, "name": self.name, "description": self.description,
            "seed": self.seed, "platform": self.platform, "exports": self.exports,
            "rounds": self.rounds,
            "round_period": self.round_period, "motion": self.motion,
            "manifold": copy.deepcopy(self.manifold),
            "devices": {"count": self.count, "neighbours": self.neighbours,
                        "range": self.range},
            "placement": copy.deepcopy(self.placement),
            "sensors": {n: {"region": s.region.to_dict(), "value": s.value,
                            "outside": s.outside, "carried": s.carried,
                            "path": [{"round": r, "center": list(c)} for r, c in s.path]}
                        for n, s in self.sensors.items()},
            "perturbations": [p.to_dict() for p in self.perturbations],
            "reference": {"points_per_neighbourhood": self.points_per_neighbourhood,
                          "refine": self.refine, "k_interpolate": self.k_interpolate,
                          "memory_limit": self.memory_limit},
            "outputs": [o.to_dict() for o in self.outputs],
        }


# ---------------------------------------------------------------------------
# Sections

def _devices(ch: _Checker, sc: Scenario, v) -> None:
    v = ch.table(v, ("devices",), ("count", "neighbours", "range"))
    if "count" in v:
        sc.count = ch.integer(v["count"], ("devices", "count"), positive=True,
                              limit="devices")
    if "neighbours" in v:
        sc.neighbours = ch.number(v["neighbours"], ("devices", "neighbours"), positive=True,
                                  at_least=MIN_NEIGHBOURS)
    if "range" in v:
        sc.range = ch.number(v["range"], ("devices", "range"), positive=True,
                             at_least=MIN_LENGTH)
    if len(v) == 3:
        ch.fail("give at most two of count, neighbours and range (the third follows)",
                ("devices", "range"))


def _placement(ch: _Checker, sc: Scenario, v) -> None:
    if isinstance(v, str):
        sc.placement = {"kind": v}
        return
    v = ch.table(v, ("placement",), tuple(v.keys()) if isinstance(v, dict) else ())
    ch.string(v.get("kind", "uniform"), ("placement", "kind"))
    sc.placement = {"kind": "uniform", **copy.deepcopy(v)}
    if sc.placement["kind"] == "file" and isinstance(v.get("path"), str):
        sc.placement["path"] = _relative_to_owner(sc, ("placement", "path"), v["path"])


def _relative_to_owner(sc: Scenario, key: tuple, value: str) -> str:
    """A path a scenario file gives, taken from that file's directory (as
    ``extends`` and ``program`` are), so a scenario runs from any directory;
    a path from --set, or in a scenario given as text, stays as given."""
    owner = sc.span(key).file
    if owner.startswith("--set") or not Path(owner).is_file():
        return str(Path(value).expanduser())
    return from_owner(value, owner)


def from_owner(value: str, owner: str) -> str:
    """``value``, a path the file ``owner`` gives, from that file's directory."""
    p = Path(value).expanduser()
    return str(p if p.is_absolute() else Path(owner).parent / p)


def _sensors(ch: _Checker, sc: Scenario, v) -> None:
    v = ch.table(v, ("sensors",), SENSOR_NAMES)
    for name, spec in v.items():
        key = ("sensors", name)
        spec = ch.table(spec, key, ("region", "value", "outside", "path", "carried"))
        if "region" not in spec:
            ch.fail("a sensor needs a 'region'", key)
        s = SensorSpec(name=name, region=ch.region(spec["region"], (*key, "region")), key=key)
        if "value" in spec:
            s.value = _sensor_value(ch, spec["value"], (*key, "value"))
        if "outside" in spec:
            s.outside = _sensor_value(ch, spec["outside"], (*key, "outside"))
        if "path" in spec:
            s.path = _path(ch, sc, s, spec["path"], (*key, "path"))
        if "carried" in spec:
            s.carried = ch.boolean(spec["carried"], (*key, "carried"))
            if s.carried and s.path:
                ch.fail("a carried sensor moves with its devices: it cannot also have a "
                        "'path'", (*key, "carried"))
        sc.sensors[name] = s


def _sensor_value(ch, v, key) -> float:
    if isinstance(v, bool):
        return 1.0 if v else 0.0
    return ch.number(v, key, finite=False)     # a sensor may read inf


def _path(ch, sc, sensor, v, key) -> tuple:
    if not isinstance(v, list) or len(v) < 2:
        ch.fail("a path needs a list of at least two {round|time, center} points", key)
    points = []
    for i, p in enumerate(v):
        pk = (*key, i)
        p = ch.table(p, pk, ("round", "time", "center"))
        if "center" not in p:
            ch.fail("a path point needs a 'center'", pk)
        holder = _PathPoint()
        ch.when(p, pk, holder, "round")
        centre = ch.vector(p["center"], (*pk, "center"), dim=sensor.region.dim)
        points.append((holder, centre, pk))
    sensor._path_points = points
    return tuple((h, c) for h, c, _ in points)


def _perturbations(ch: _Checker, sc: Scenario, v) -> None:
    if not isinstance(v, list):
        ch.fail(f"expected an array of tables [[perturbations]], got {_tname(v)}",
                ("perturbations",))
    for i, p in enumerate(v):
        key = ("perturbations", i)
        p = ch.table(p, key, ("round", "time", "kind", "sensor", "to", "by", "region",
                              "count", "device", "path", "speed", "relative"))
        if "kind" not in p:
            ch.fail("a perturbation needs a 'kind'", key,
                    hint="one of: " + ", ".join(PERTURBATION_KINDS))
        pt = Perturbation(kind=ch.string(p["kind"], (*key, "kind"), PERTURBATION_KINDS),
                          round=0, key=key)
        ch.when(p, key, pt, "round")
        allowed = {"move-source": ("sensor", "to"), "displace": ("region", "by", "to"),
                   "remove": ("region", "count"), "add": ("region", "count"),
                   "drive": ("device", "path", "speed", "relative")}[pt.kind]
        for k in p:
            if k not in ("round", "time", "kind") and k not in allowed:
                ch.fail(f"key '{k}' does not apply to a {pt.kind} perturbation", (*key, k),
                        hint=f"a {pt.kind} perturbation takes: " + ", ".join(allowed))
        if "sensor" in p:
            pt.sensor = ch.string(p["sensor"], (*key, "sensor"))
        if "region" in p:
            pt.region = ch.region(p["region"], (*key, "region"))
        if "count" in p:
            pt.count = ch.integer(p["count"], (*key, "count"), nonneg=True, limit="devices")
        for k in ("to", "by"):
            if k in p:
                setattr(pt, k, ch.vector(p[k], (*key, k)))
        if pt.kind == "drive":
            _drive(ch, pt, p, key)
        _check_perturbation(ch, sc, pt, key)
        sc.perturbations.append(pt)


def _drive(ch, pt, p, key) -> None:
    """``device`` ("leader", an id or a list of ids), ``path`` (at least two
    points), ``speed`` (> 0), ``relative``."""
    for k in ("path", "speed"):
        if k not in p:
            ch.fail(f"a drive perturbation needs '{k}'", key,
                    hint="e.g. path = [[0.2, 1.2], [2.2, 1.2]], speed = 0.08 (per second)")
    dev = p.get("device", "leader")
    if isinstance(dev, str):
        ch.string(dev, (*key, "device"), ("leader",))
        pt.devices = (LEADER_ID,)
    elif isinstance(dev, list):
        if not dev:
            ch.fail("expected at least one device id", (*key, "device"))
        pt.devices = tuple(ch.integer(d, (*key, "device", i), nonneg=True, limit="devices")
                           for i, d in enumerate(dev))
    else:
        pt.devices = (ch.integer(dev, (*key, "device"), nonneg=True, limit="devices"),)
    path = p["path"]
    if not isinstance(path, list) or len(path) < 2:
        ch.fail(f"a drive path needs a list of at least two points, got {_tname(path)}"
                if not isinstance(path, list) else "a drive path needs at least two points",
                (*key, "path"))
    first = ch.vector(path[0], (*key, "path", 0))
    pt.path = (first, *(ch.vector(c, (*key, "path", i), dim=len(first))
                        for i, c in enumerate(path[1:], 1)))
    pt.speed = ch.number(p["speed"], (*key, "speed"), positive=True)
    if "relative" in p:
        pt.relative = ch.boolean(p["relative"], (*key, "relative"))


def _check_perturbation(ch, sc, pt, key) -> None:
    if pt.kind == "move-source":
        if pt.to is None:
            ch.fail("a move-source perturbation needs 'to' (the new centre)", key)
        name = pt.sensor or (sc.source_sensor().name if sc.source_sensor() else None)
        if name is None or name not in sc.sensors:
            ch.fail(f"no sensor '{name}' to move (define it under [sensors])",
                    (*key, "sensor") if pt.sensor else key)
        pt.sensor = name
        if sc.sensors[name].carried:
            ch.fail(f"sensor '{name}' is carried by its devices; move them with "
                    "'displace' or 'drive' instead", key)
        if len(pt.to) != sc.sensors[name].region.dim:
            ch.fail(f"expected {sc.sensors[name].region.dim} coordinates", (*key, "to"))
        sc.sensors[name].jumps += ((pt, pt.to),)
    elif pt.kind == "displace":
        if pt.region is None:
            ch.fail("a displace perturbation needs a 'region'", key)
        if (pt.by is None) == (pt.to is None):
            ch.fail("a displace perturbation needs exactly one of 'by' or 'to'", key)
        if pt.to is not None:
            pt.by = tuple(np.asarray(pt.to) - np.asarray(pt.region.center))
    elif pt.kind == "remove":
        if pt.region is None and pt.count is None:
            ch.fail("a remove perturbation needs a 'region' or a 'count'", key)
    elif pt.kind == "add":
        if not pt.count:
            ch.fail("an add perturbation needs a positive 'count'", (*key, "count") if
                    pt.count is not None else key)


def _reference(ch: _Checker, sc: Scenario, v) -> None:
    v = ch.table(v, ("reference",), ("points_per_neighbourhood", "refine", "k_interpolate",
                                     "memory_limit"))
    if "memory_limit" in v:
        sc.memory_limit = _bytes(ch, v["memory_limit"], ("reference", "memory_limit"))
    if "points_per_neighbourhood" in v:
        sc.points_per_neighbourhood = ch.integer(
            v["points_per_neighbourhood"], ("reference", "points_per_neighbourhood"),
            positive=True, limit="devices")
    if "refine" in v:
        sc.refine = ch.boolean(v["refine"], ("reference", "refine"))
    if "k_interpolate" in v:
        sc.k_interpolate = ch.integer(v["k_interpolate"], ("reference", "k_interpolate"),
                                      positive=True, at_most=1000)


_UNITS = {"b": 1, "kb": 1e3, "mb": 1e6, "gb": 1e9, "tb": 1e12, "kib": 2 ** 10,
          "mib": 2 ** 20, "gib": 2 ** 30, "tib": 2 ** 40}


def _bytes(ch: _Checker, v, key) -> float:
    """A size: a number of bytes, or text such as "8 GiB" or "500 MB"."""
    import re

    if isinstance(v, str):
        m = re.fullmatch(r"\s*([0-9.]+(?:e[0-9]+)?)\s*([a-zA-Z]*)\s*", v)
        unit = m.group(2).lower() if m else None
        if not m or unit not in (*_UNITS, ""):
            ch.fail(f"expected a size such as 8e9 or \"8 GiB\", got {v!r}", key)
        return float(m.group(1)) * _UNITS.get(unit or "b", 1)
    return float(ch.number(v, key, positive=True))


def _outputs(ch: _Checker, sc: Scenario, v) -> None:
    if not isinstance(v, list):
        ch.fail(f"expected an array of tables [[outputs]], got {_tname(v)}", ("outputs",))
    names = set()
    for i, o in enumerate(v):
        key = ("outputs", i)
        o = ch.table(o, key, tuple(OutputSpec.__dataclass_fields__))
        out = OutputSpec()
        if "actuator" in o:
            out.actuator = ch.string(o["actuator"], (*key, "actuator"))
            out.name = out.actuator
        if "name" in o:
            out.name = ch.string(o["name"], (*key, "name"))
        if out.name in names:
            ch.fail(f"two outputs are named '{out.name}'", (*key, "name"))
        names.add(out.name)
        if "kind" in o:
            out.kind = ch.string(o["kind"], (*key, "kind"), OUTPUT_KINDS)
        if "covariate" in o:
            out.covariate = ch.string(o["covariate"], (*key, "covariate"), COVARIATES)
        if "sensor" in o:
            out.sensor = ch.string(o["sensor"], (*key, "sensor"), tuple(sc.sensors))
        if "bins" in o:
            out.bins = ch.integer(o["bins"], (*key, "bins"), positive=True, at_most=MAX_BINS)
        if "bin_width" in o:
            out.bin_width = ch.number(o["bin_width"], (*key, "bin_width"), positive=True,
                                      at_least=MIN_LENGTH)
        if "tolerance" in o:
            out.tolerance = ch.number(o["tolerance"], (*key, "tolerance"), positive=True)
        if "truth" in o:
            out.truth = ch.string(o["truth"], (*key, "truth"), TRUTHS)
        if "threshold" in o:
            out.threshold = ch.number(o["threshold"], (*key, "threshold"))
        if out.truth == "covariate" and out.covariate in ("reference", "none"):
            ch.fail("truth = 'covariate' needs a geometric covariate ('source', 'leader' "
                    "or 'zero')",
                    (*key, "truth"))
        sc.outputs.append(out)


def _top(ch: _Checker, sc: Scenario, data: dict) -> None:
    ch.table(data, (), _TOP_KEYS)
    for k in ("name", "description", "platform"):
        if k in data:
            setattr(sc, k, ch.string(data[k], (k,)))
    if "program" in data:       # read by the CLI (cli/scenario_program.py), checked here
        ch.string(data["program"], ("program",))
    if "exports" in data:
        from ..platforms.platform import EXPORTS

        sc.exports = ch.string(data["exports"], ("exports",), EXPORTS)
    if "seed" in data:
        sc.seed = ch.integer(data["seed"], ("seed",), nonneg=True, at_most=MAX_SEED)
    if "rounds" in data and "duration" in data:
        ch.fail("give 'rounds' or 'duration', not both", ("duration",))
    if "rounds" in data:
        sc.rounds = ch.integer(data["rounds"], ("rounds",), positive=True, limit="rounds")
    if "duration" in data:
        sc.duration = ch.number(data["duration"], ("duration",), positive=True)
    if "round_period" in data:
        sc.round_period = ch.number(data["round_period"], ("round_period",), positive=True,
                                    at_least=MIN_PERIOD)
    if "motion" in data:
        sc.motion = ch.boolean(data["motion"], ("motion",))
    if "manifold" in data:
        _manifold_keys(ch, data["manifold"], ("manifold",))
        sc.manifold = copy.deepcopy(data["manifold"])


def _manifold_keys(ch: _Checker, v, key) -> None:
    """Unknown keys anywhere in a manifold (its obstacles and union parts too)
    are errors: ``obstacle = [...]`` must not run without the obstacle."""
    if not isinstance(v, dict):
        ch.fail(f"expected a table, got {_tname(v)}", key)
    kind = v.get("kind")
    if not isinstance(kind, str) or kind not in MANIFOLD_KEYS:
        return              # Manifold.from_spec names the kinds (and a kind not a string)
    ch.table(v, key, ("kind", *MANIFOLD_KEYS[kind], "obstacles"))
    for sub in ("obstacles", "parts"):
        if isinstance(v.get(sub), list):
            for i, o in enumerate(v[sub]):
                if isinstance(o, dict):
                    _manifold_keys(ch, o, (*key, sub, i))


def check_resources(sc: "Scenario", count: float, rounds: float) -> None:
    """Refuse a run whose device count or rounds are over the limits, before
    anything is allocated (a derived count may come from tiny ranges)."""
    from .. import limits

    for name, value, what, key in (("devices", count, "the device count", ("devices",)),
                                   ("rounds", rounds, "the number of rounds", ("rounds",)),
                                   ("device_rounds", count * rounds,
                                    "devices x rounds", ("rounds",))):
        bad = limits.exceeded(name, value, what)
        if bad:
            flag = sc.overridden.get("count" if name == "devices" else "rounds")
            hint = limits.hint(name)
            if flag:
                raise ScenarioError(f"{flag}: {bad}", key=flag, hint=hint)
            if "duration" in sc.overridden or sc.duration is not None:
                key = ("duration",) if name != "devices" else key
            raise sc.error(bad, key, hint=hint)


# ---------------------------------------------------------------------------
# Entry points

def parse_scenario(text: str, filename: str = "<scenario>", *, base: dict | None = None,
                   sets=()) -> Scenario:
    """Validate a scenario text. Times given in seconds stay open until
    ``finish_times`` knows the round period. ``base`` is the default a
    partial scenario (no [manifold]) completes; ``sets`` are ``key=value``
    overrides (see ``derive.py``)."""
    if text.startswith("\ufeff"):        # a byte-order mark is not TOML, but harmless
        text = text[1:]
    remember_source(filename, text)
    sc = Scenario(file=filename, text=text)
    data, sc.layers = _data(text, filename)
    sc.data = copy.deepcopy(data)
    if base is not None or sets:
        from .derive import apply_sets, complete, set_paths

        sc.set_keys = set_paths(sets)
        data = apply_sets(complete(data, base), sets)
    if EXTENDS in data:
        raise ScenarioError("--set extends: the base file is read before --set applies; "
                            "name it in the scenario file", key="--set")
    if sets and any(path[:1] == ("program",) for path in _set_paths(sets)):
        raise ScenarioError("--set program: the program is chosen before --set applies; "
                            "give it as the first argument", key="--set")
    ch = _Checker(sc)
    _top(ch, sc, data)
    if "devices" in data:
        _devices(ch, sc, data["devices"])
    if "placement" in data:
        _placement(ch, sc, data["placement"])
    if "sensors" in data:
        _sensors(ch, sc, data["sensors"])
    if "perturbations" in data:
        _perturbations(ch, sc, data["perturbations"])
    if "reference" in data:
        _reference(ch, sc, data["reference"])
    if "outputs" in data:
        _outputs(ch, sc, data["outputs"])
    return sc


def _set_paths(sets) -> list:
    from .derive import set_paths

    return set_paths(sets)


def _data(text: str, filename: str) -> tuple[dict, list]:
    """A scenario text's TOML data with its extends chain folded in, and the
    chain's layers (none when it extends nothing)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        line, col = _toml_position(str(e))
        raise ScenarioError(f"not valid TOML: {e}", span=Span(filename, line, col)) from None
    if EXTENDS in data:
        return resolve_extends(data, text, filename)
    return data, []


def scenario_program(path) -> str | None:
    """The program a scenario file names (``program = "x.proto"``, a path
    relative to the file that wrote it, which may be a base it extends), or
    None when it names none."""
    text = _read_scenario_file(Path(path))
    remember_source(str(path), text)
    data, layers = _data(text, str(path))
    if isinstance(data.get("axes"), dict):
        from ..language.errors import UsageError

        raise UsageError("a sweep file (it has [axes]), not a scenario", span=Span(str(path)),
                         hint=f"run it with: proto-ref sweep {path} -o DIR")
    value = data.get("program")
    if value is None:
        return None
    owner = next((layer.file for layer in layers if layer.owns(("program",))), str(path))
    if not isinstance(value, str) or not value.strip():
        line, col = KeyLocator(text if owner == str(path) else
                               next(la.text for la in layers if la.file == owner)
                               ).find(("program",))
        raise ScenarioError(f"expected the path of a .proto file, got {value!r} "
                            "(key 'program')", span=Span(owner, line, col), key="program")
    return from_owner(value, owner)


def scenario_data(path) -> dict:
    """A scenario file's TOML data, its extends chain folded in (not yet
    validated, nor completed by the default): what a sweep cell carries."""
    text = _read_scenario_file(Path(path))
    remember_source(str(path), text)
    data, layers = _data(text, str(path))
    placement = data.get("placement")
    if (isinstance(placement, dict) and placement.get("kind") == "file"
            and isinstance(placement.get("path"), str)):
        # the cell is parsed from data, not the file: fix the path here, where
        # the file that wrote it is known
        owner = next((la.file for la in layers if la.owns(("placement", "path"))), str(path))
        placement["path"] = from_owner(placement["path"], owner)
    return data


def _toml_position(msg: str) -> tuple[int, int]:
    import re

    m = re.search(r"line (\d+), column (\d+)", msg)
    return (int(m.group(1)), int(m.group(2))) if m else (0, 0)


def default_scenario() -> Scenario:
    return parse_scenario(DEFAULT_TOML, "<default scenario>")


def load_scenario(scenario=None, *, program=None, sets=()) -> Scenario:
    """A scenario from a path, a TOML text, a dict, or None (the default).

    ``program`` completes the default (its sensors, motion when it moves),
    which a partial scenario (no [manifold]) is read over; ``sets`` are
    ``key=value`` overrides. See ``derive.py``.
    """
    from .derive import default_toml

    base_text = default_toml(program)
    if scenario is None:
        return parse_scenario(base_text, "<default scenario>", sets=sets)
    if isinstance(scenario, Scenario):
        return scenario
    base = tomllib.loads(base_text)
    if isinstance(scenario, dict):
        return parse_scenario(_dump_toml(scenario), "<scenario dict>", base=base, sets=sets)
    from ..filekind import check_scenario

    check_scenario(scenario)
    if isinstance(scenario, Path) or (isinstance(scenario, str) and "\n" not in scenario
                                      and scenario.endswith(".toml")):
        return parse_scenario(_read_scenario_file(Path(scenario)), str(scenario),
                              base=base, sets=sets)
    if isinstance(scenario, str):
        return parse_scenario(scenario, "<scenario>", base=base, sets=sets)
    raise ScenarioError(f"a scenario is a path, TOML text or dict, not {type(scenario).__name__}")


def _read_scenario_file(p: Path) -> str:
    from ..io.read import NotRegular, TooLarge, read_bytes

    try:
        data = read_bytes(p, "scenario")
    except OSError as e:
        raise ScenarioError(f"cannot read scenario file: {e.strerror}",
                            span=Span(str(p))) from None
    except (NotRegular, TooLarge) as e:
        raise ScenarioError(f"cannot read scenario file: {e}", span=Span(str(p)),
                            hint=getattr(e, "hint", None)) from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ScenarioError("scenario file is not UTF-8 text", span=Span(str(p))) from None


_OVERRIDES = {"count": "-n", "n": "-n", "neighbours": "--neighbours", "platform": "--platform",
              "rounds": "--rounds", "seed": "--seed", "motion": "--motion",
              "points_per_neighbourhood": "--points-per-neighbourhood",
              "refine": "--no-refine", "range": "--range", "duration": "--duration"}


def apply_overrides(sc: Scenario, **overrides) -> Scenario:
    """Command-line flags (or API keywords) over the file's settings."""
    sc = copy.copy(sc)
    sc.overridden = dict(sc.overridden)
    for k, v in overrides.items():
        if v is None:
            continue
        flag = _OVERRIDES.get(k)
        if flag is None:
            raise ScenarioError(f"unknown scenario override '{k}'", key=k,
                                hint="expected one of: " + ", ".join(sorted(_OVERRIDES)))
        _override(sc, k, v, flag)
        sc.overridden["count" if k == "n" else k] = flag
    return sc


def _override(sc, k, v, flag) -> None:
    def bad(expected):
        raise ScenarioError(f"{flag}: expected {expected}, got {v!r}", key=flag)

    if isinstance(v, np.integer):           # numpy integers are integers
        v = int(v)
    elif isinstance(v, np.floating):
        v = float(v)
    if isinstance(v, float) and not math.isfinite(v):
        bad("a finite number")
    if k in ("neighbours", "duration") and isinstance(v, (int, float)) and v > COORD_MAX:
        bad(f"a number of at most {COORD_MAX:g}")
    if k == "neighbours" and isinstance(v, (int, float)) and 0 < v < MIN_NEIGHBOURS:
        bad(f"at least {MIN_NEIGHBOURS:g} expected neighbours")
    if k == "range" and isinstance(v, (int, float)) and not MIN_LENGTH <= v <= COORD_MAX:
        bad(f"a length between {MIN_LENGTH:g} and {COORD_MAX:g}")
    if k == "seed" and isinstance(v, int) and v > MAX_SEED:
        bad("a seed below 2**64")

    if k in ("count", "n"):
        if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
            bad("a positive integer")
        sc.count = int(v)
        if sc.neighbours is not None:
            sc.range = None
    elif k == "neighbours":
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            bad("a positive number")
        sc.neighbours = float(v)
        if sc.count is not None and sc.range is not None:
            sc.range = None
    elif k == "range":
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            bad("a positive number")
        sc.range = float(v)
        if sc.count is not None and sc.neighbours is not None:
            sc.count = None
    elif k in ("rounds", "seed", "points_per_neighbourhood"):
        if isinstance(v, bool) or not isinstance(v, int) or v < (0 if k == "seed" else 1):
            bad("a non-negative integer" if k == "seed" else "a positive integer")
        setattr(sc, k, int(v))
        if k == "rounds":
            sc.duration = None
    elif k == "duration":
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            bad("a positive number")
        sc.duration, sc.rounds = float(v), None
    elif k in ("motion", "refine"):
        if not isinstance(v, bool):
            bad("true or false")
        setattr(sc, k, v)
    elif k == "platform":
        if not isinstance(v, str) or not v:
            bad("a platform name or file")
        sc.platform = v


def finish_times(sc: Scenario, period: float) -> None:
    """Turn every time in seconds into a round, given the round period."""
    sc.round_period = period
    for target, attr, secs, _key in sc._times:
        setattr(target, attr, int(round(secs / period)))
    sc._times = []
    for s in sc.sensors.values():
        if s.path:
            s.path = tuple((h.round if isinstance(h, _PathPoint) else h, c) for h, c in s.path)
            rounds = [r for r, _ in s.path]
            if any(b <= a for a, b in zip(rounds, rounds[1:])):
                raise sc.error("path points must be in increasing order of round/time",
                               (*s.key, "path"))
        s.jumps = tuple(sorted(((p.round if isinstance(p, Perturbation) else p), c)
                               for p, c in s.jumps))
    if sc.duration is not None and sc.rounds is None:
        sc.rounds = max(1, int(math.ceil(sc.duration / period)))
    for p in sc.perturbations:
        if sc.rounds is not None and p.round >= sc.rounds:
            raise sc.error(f"perturbation at round {p.round} is after the last round "
                           f"({sc.rounds - 1})", p.key)
