"""The ``Platform`` record: one hardware error model, read from TOML.

A platform is what the discrete kernel knows about the hardware under the
VM (seed paper Sect. 3.3.2): resources, communication, localisation,
clocks, the neighbour table, the body and the sensors/actuators present.
Every figure lives in a TOML file (``platforms/<name>.toml`` for the
bundled ones, any path for a user's own), and every key is validated: an
unknown key, a wrong type or a value out of range is a ``PlatformError``
naming the key, the file and the line.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from ..language.errors import PlatformError, Span, remember_source

HERE = Path(__file__).resolve().parent
BUNDLED = ("ideal", "sim", "mica2", "topobo", "swarmbot", "icreate", "mit2010")

COMM_MODELS = ("unit-disk", "line-of-sight", "wired", "probabilistic")
COORDINATES = ("relative", "global", "connectivity")
MEASURE_AT = ("fire", "receive")
WEIGHTS = ("medium", "count")
WALLS = ("hard", "slide", "repel", "none")
DISCOVERY = ("blackboard", "table")
# round timing policies (kernel/timing.py, docs/semantics.md "Relation to MIT Proto")
EXPORTS = ("broadcast", "live", "triple")
FIRST_DT = ("zero", "period")
NBR_LAG = ("age", "period")
INF = math.inf


def _spec(kind, lo=None, hi=None, choices=None, doc=""):
    """Field metadata: the TOML type and the allowed values of one key."""
    return {"kind": kind, "lo": lo, "hi": hi, "choices": choices, "doc": doc}


def _f(default, kind, lo=None, hi=None, choices=None, doc=""):
    return field(default=default, metadata=_spec(kind, lo, hi, choices, doc))


@dataclass(frozen=True)
class Resources:
    processor: str = _f("unbounded", "str", doc="processor description")
    ram_bytes: float = _f(INF, "number", 0, doc="RAM (bytes)")
    flash_bytes: float = _f(INF, "number", 0, doc="flash (bytes)")


@dataclass(frozen=True)
class Comm:
    model: str = _f("unit-disk", "str", choices=COMM_MODELS, doc="communication model")
    range: float = _f(1.0, "number", 1e-9, doc="communication range (m), used when the medium gives none")
    links: int = _f(4, "int", 1, 64, doc="wired: links per device (nearest first)")
    falloff: float = _f(0.7, "number", 0, 1, doc="probabilistic: fraction of range received surely")
    packet_bytes: float = _f(INF, "number", 1, doc="payload bytes per packet")
    bit_rate: float = _f(INF, "number", 1, doc="bits per second per device")
    tx_loss: float = _f(0.0, "number", 0, 1, doc="probability a packet is not sent")
    rx_loss: float = _f(0.0, "number", 0, 1, doc="probability a neighbour misses a packet")
    backoff: bool = _f(False, "bool", doc="exponential backoff when exports do not change")
    backoff_cap: int = _f(11, "int", 0, 30, doc="largest backoff exponent b (R = ceil(1.6^b))")


@dataclass(frozen=True)
class Localisation:
    coordinates: str = _f("relative", "str", choices=COORDINATES, doc="relative, global (GPS) or connectivity")
    measure_at: str = _f("fire", "str", choices=MEASURE_AT, doc="when nbr-vec is measured")
    range_error: float = _f(0.0, "number", 0, doc="ranging error s.d. (m) at error_at_range")
    bearing_error_deg: float = _f(0.0, "number", 0, 180, doc="bearing error s.d. (degrees)")
    error_at_range: float = _f(0.5, "number", 1e-9, doc="distance at which range_error holds (m)")
    gps_error: float = _f(0.0, "number", 0, doc="global coordinates: s.d. per axis (m)")
    weights: str = _f("medium", "str", choices=WEIGHTS, doc="measure weights: exact medium or count estimate")


@dataclass(frozen=True)
class Clock:
    period: float = _f(1.0, "number", 1e-6, doc="nominal round period (s)")
    period_variance: float = _f(0.0, "number", 0, doc="per-device period drawn in period +- this (s)")
    rate_variance: float = _f(0.0, "number", 0, 0.99, doc="per-device clock rate drawn in 1 +- this")
    synchronous: bool = _f(False, "bool", doc="all devices fire together at t = k * period")
    tick: float = _f(0.0, "number", 0, doc="scheduler resolution (s); 0 = exact event times")


@dataclass(frozen=True)
class Neighbours:
    discovery: str = _f("table", "str", choices=DISCOVERY,
                        doc="table: neighbours heard within the timeout; blackboard: the actual "
                            "neighbourhood, as the simulator keeps it (needs lossless comm)")
    capacity: float = _f(INF, "number", 1, doc="neighbour table slots per device")
    timeout: float = _f(3.0, "number", 0, doc="an entry not heard for this long is dropped (s)")
    prune_out_of_range: bool = _f(True, "bool", doc="drop neighbours that move out of range at once")


@dataclass(frozen=True)
class Body:
    radius: float = _f(0.0, "number", 0, doc="body radius (m)")
    max_speed: float = _f(INF, "number", 0, doc="maximum speed (m/s)")
    walls: str = _f("hard", "str", choices=WALLS, doc="walls stop (hard), stop the step into them and let bodies slide along (slide) or push back (repel)")
    actuation_error: float = _f(0.0, "number", 0, 1, doc="relative s.d. of the velocity achieved")
    bump: bool = _f(False, "bool", doc="bump skirt: bodies slide, never overlap")
    floor: bool = _f(False, "bool", doc="3D: bodies cannot go below z = 0")


@dataclass(frozen=True)
class Devices:
    sensors: tuple = _f(("*",), "strlist", doc="sensors present (* = all); others read defaults")
    actuators: tuple = _f(("*",), "strlist", doc="actuators present (* = all); others are ignored")


@dataclass(frozen=True)
class Timing:
    exports: str = _f("broadcast", "str", choices=EXPORTS,
                      doc="what a neighbour reads: broadcast (the exports of the sender's last "
                          "execution, sent at fire + period/2), live (the sender's latest "
                          "exports at the moment of reading: MIT Proto 2010 simulator; needs a "
                          "blackboard) or triple (the VM runs three times a round, the extra "
                          "two with dt = 0, so the export is the updated value: MIT Proto HEAD)")
    first_dt: str = _f("zero", "str", choices=FIRST_DT,
                       doc="dt at a device's first execution: zero, or its period (MIT Proto 2010)")
    nbr_lag: str = _f("age", "str", choices=NBR_LAG,
                      doc="nbr-lag: age (time since the value was computed; 0 on the self edge) or "
                          "period (the receiver's own dt on every edge, as MIT Proto 2010)")


SECTIONS = {"resources": Resources, "comm": Comm, "localisation": Localisation,
            "clock": Clock, "neighbours": Neighbours, "body": Body, "devices": Devices,
            "timing": Timing}


@dataclass(frozen=True)
class Platform:
    """One platform's error model (see the module doc; figures in TOML)."""

    name: str = "custom"
    description: str = ""
    resources: Resources = field(default_factory=Resources)
    comm: Comm = field(default_factory=Comm)
    localisation: Localisation = field(default_factory=Localisation)
    clock: Clock = field(default_factory=Clock)
    neighbours: Neighbours = field(default_factory=Neighbours)
    body: Body = field(default_factory=Body)
    devices: Devices = field(default_factory=Devices)
    timing: Timing = field(default_factory=Timing)
    source: str = "<defaults>"

    @property
    def exact(self) -> bool:
        """Lossless, noiseless and synchronous: the reference's assumptions."""
        c, l = self.comm, self.localisation
        return (self.clock.synchronous and c.tx_loss == 0 and c.rx_loss == 0
                and c.model == "unit-disk" and l.coordinates == "relative"
                and l.range_error == 0 and l.bearing_error_deg == 0
                and math.isinf(self.neighbours.capacity) and not c.backoff
                and math.isinf(c.packet_bytes) and self.timing == Timing())

    def has_sensor(self, name: str) -> bool:
        return "*" in self.devices.sensors or name in self.devices.sensors

    def has_actuator(self, name: str) -> bool:
        return "*" in self.devices.actuators or name in self.devices.actuators

    def with_(self, **sections) -> "Platform":
        """A copy with some figures changed: ``p.with_(comm={"backoff": True})``."""
        changes = {}
        for sec, values in sections.items():
            if sec in SECTIONS:
                changes[sec] = replace(getattr(self, sec), **values)
            else:
                changes[sec] = values
        return replace(self, **changes)


# ----------------------------------------------------------------- loading

def _key_line(text: str, section: str | None, key: str) -> int:
    """The line of ``key`` (in ``[section]``, or top level) in TOML text; 0 if absent.

    tomllib keeps no positions, so the text is scanned: headers switch the
    current section, and the first ``key =`` inside it is the answer. A
    top-level key that names a table is found at its ``[key]`` header.
    """
    current = None
    assign = re.compile(r"^\s*(\"?)" + re.escape(key) + r"\1\s*=")
    for n, line in enumerate(text.splitlines(), 1):
        head = re.match(r"^\s*\[\s*([^\]\s]+)\s*\]", line)
        if head:
            current = head.group(1)
            if section is None and current == key:
                return n
        elif current == section and assign.match(line):
            return n
    return 0


class _Reader:
    def __init__(self, text: str, file: str):
        self.text, self.file = text, file

    def error(self, section, key, message, hint=None):
        line = _key_line(self.text, section, key)
        if line == 0 and section is not None:
            line = _header_line(self.text, section)
        full = f"{section}.{key}" if section else key
        return PlatformError(f"platform key '{full}': {message}", Span(self.file, line, 1),
                             hint=hint, key=full)

    def value(self, section, key, raw, spec):
        kind = spec["kind"]
        if kind == "str":
            if not isinstance(raw, str):
                raise self.error(section, key, f"expected a string, got {_tname(raw)}")
            if spec["choices"] and raw not in spec["choices"]:
                raise self.error(section, key, f"expected one of {', '.join(spec['choices'])}; "
                                 f"got '{raw}'")
            return raw
        if kind == "bool":
            if not isinstance(raw, bool):
                raise self.error(section, key, f"expected true or false, got {_tname(raw)}")
            return raw
        if kind == "strlist":
            if not isinstance(raw, list) or not all(isinstance(x, str) for x in raw):
                raise self.error(section, key, "expected a list of strings")
            return tuple(raw)
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise self.error(section, key, f"expected a number, got {_tname(raw)}")
        if kind == "int" and not (isinstance(raw, int) or float(raw).is_integer()):
            raise self.error(section, key, f"expected a whole number, got {raw}")
        v = float(raw)
        if math.isnan(v):
            raise self.error(section, key, "expected a number, got nan")
        lo, hi = spec["lo"], spec["hi"]
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            rng = f"[{lo}, {hi if hi is not None else 'inf'}]"
            raise self.error(section, key, f"{raw} is out of range: expected a value in {rng}")
        return int(v) if kind == "int" else v


def _header_line(text, section):
    for n, line in enumerate(text.splitlines(), 1):
        if re.match(r"^\s*\[\s*" + re.escape(section) + r"\s*\]", line):
            return n
    return 0


def _tname(x) -> str:
    return {bool: "a boolean", int: "a number", float: "a number", str: "a string",
            list: "a list", dict: "a table"}.get(type(x), type(x).__name__)


def parse_platform(text: str, file: str = "<platform>") -> Platform:
    """Validate TOML text and build its ``Platform`` (errors name key and line)."""
    remember_source(file, text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"line (\d+), column (\d+)", str(e))
        span = Span(file, int(m.group(1)), int(m.group(2))) if m else Span(file)
        raise PlatformError(f"not valid TOML: {e}", span) from None
    r = _Reader(text, file)
    top = {}
    for key, raw in data.items():
        if key in ("name", "description"):
            if not isinstance(raw, str):
                raise r.error(None, key, f"expected a string, got {_tname(raw)}")
            top[key] = raw
        elif key in SECTIONS:
            if not isinstance(raw, dict):
                raise r.error(None, key, "expected a table [" + key + "]")
            top[key] = _section(r, key, raw)
        else:
            raise r.error(None, key, "unknown key", hint="known: name, description, "
                          + ", ".join(f"[{s}]" for s in SECTIONS))
    p = Platform(source=file, **top)
    _check_consistent(r, p)
    return p


def _check_consistent(r: "_Reader", p: Platform) -> None:
    """Cross-key rules: a blackboard is exact, so its links cannot be lossy;
    live exports are read off the blackboard."""
    if p.neighbours.discovery != "blackboard":
        if p.timing.exports == "live":
            raise r.error("timing", "exports", "\"live\" needs neighbours.discovery = "
                          "\"blackboard\" (a receiver reads the sender's export array itself)",
                          hint="use exports = \"broadcast\" or \"triple\" with a table")
        return
    c = p.comm
    for sec, key, bad in (("comm", "tx_loss", c.tx_loss > 0), ("comm", "rx_loss", c.rx_loss > 0),
                          ("comm", "model", c.model == "probabilistic"),
                          ("neighbours", "capacity", not math.isinf(p.neighbours.capacity)),
                          ("comm", "backoff", c.backoff)):
        if bad:
            raise r.error(sec, key, "not allowed with neighbours.discovery = \"blackboard\" "
                          "(the blackboard is lossless, unlimited and sends every round)",
                          hint="use discovery = \"table\" for lossy or limited platforms")


def _section(r: _Reader, name: str, raw: dict):
    cls = SECTIONS[name]
    specs = {f.name: f.metadata for f in fields(cls)}
    values = {}
    for key, v in raw.items():
        if key not in specs:
            raise r.error(name, key, "unknown key", hint=f"keys of [{name}]: " + ", ".join(specs))
        values[key] = r.value(name, key, v, specs[key])
    return cls(**values)


def load_platform(name_or_path) -> Platform:
    """A bundled platform by name, a user's TOML file by path, or a Platform as is."""
    if isinstance(name_or_path, Platform):
        return name_or_path
    s = str(name_or_path)
    if s in BUNDLED:
        path = HERE / f"{s}.toml"
    else:
        path = Path(s)
        if path.suffix != ".toml" and not path.exists():
            raise PlatformError(f"unknown platform '{s}'", Span(s),
                                hint="bundled: " + ", ".join(BUNDLED) + "; or give a .toml file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise PlatformError(f"cannot read platform file: {e}", Span(str(path))) from None
    return parse_platform(text, str(path) if s not in BUNDLED else f"{s}.toml")


def describe_keys():
    """(section, key, kind, default, doc) for every key: the file format's reference."""
    for sec, cls in SECTIONS.items():
        for f in fields(cls):
            yield sec, f.name, f.metadata["kind"], f.default, f.metadata["doc"]
