"""The default scenario derived from the program, partial scenarios, and
``--set key=value``.

With no ``--scenario`` a program runs on the default scenario with what it
needs: every sensor it reads gets a region (the default defines ``sense1``
and ``is-light``; ``sense2``, ``sense3`` and ``button`` get disks in the
other corners) and motion is on when ``mov`` reaches its output.

A scenario file without a ``[manifold]`` table is a partial override of
that default: each top-level key or table it leaves out comes from the
default (a table it gives replaces the default's whole, except
``[reference]``, merged key by key). ``--set key=value`` (dotted keys,
TOML values) then overrides single keys of the result.

``warnings`` names, in one line each, what makes a comparison empty: a
sensor the program reads that the scenario does not define (it reads 0
everywhere) and ``mov`` driven with motion off (the robots stay still).
"""

from __future__ import annotations

import tomllib

from ..language.errors import UsageError
from . import scenario as S
from .cone import moves, sensors_read

# regions for the sensors the default leaves undefined, away from sense1
# (lower left) and is-light (upper middle): a destination, a base, a button
EXTRA_SENSORS = {
    "sense2": ("the destination region (sense 2)", (85.0, 85.0), 8.0),
    "sense3": ("a third region (sense 3)", (15.0, 85.0), 8.0),
    "button": ("devices whose button is pressed", (85.0, 15.0), 8.0),
}
_MERGED_TABLES = ("reference",)
_EXCLUSIVE = (("rounds", "duration"),)


def default_toml(program=None) -> str:
    """The default scenario's TOML text, completed for ``program``."""
    text = S.DEFAULT_TOML
    if program is None:
        return text
    read = sensors_read(program)
    extra = ""
    for name in S.SENSOR_NAMES:
        if name in read and name in EXTRA_SENSORS and f"[sensors.{name}]" not in text:
            what, (x, y), r = EXTRA_SENSORS[name]
            extra += (f"\n# {what}: added because the program reads it\n[sensors.{name}]\n"
                      f"region = {{ shape = \"disk\", center = [{x}, {y}], radius = {r} }}\n")
    if extra:
        text = text.replace("\n[reference]", extra + "\n[reference]", 1)
    if moves(program):
        text = text.replace("motion = false",
                            "motion = true   # the program drives mov", 1)
    return text


def complete(data: dict, base: dict | None) -> dict:
    """A partial scenario (no [manifold]) over the default's data."""
    if base is None or "manifold" in data:
        return data
    return overlay(base, data)


def overlay(base: dict, data: dict) -> dict:
    """``data``'s keys over ``base``: a top-level key or table replaces the
    base's whole, except ``[reference]`` (merged key by key); ``rounds``
    and ``duration`` replace each other. The one rule for a partial
    scenario over the default and for ``extends``."""
    out = {k: v for k, v in base.items()}
    for pair in _EXCLUSIVE:
        if any(k in data for k in pair):
            for k in pair:
                out.pop(k, None)
    for k, v in data.items():
        if k in _MERGED_TABLES and isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = {**out[k], **v}
        else:
            out[k] = v
    return out


def parse_set(item: str) -> tuple[tuple, object]:
    """``"devices.count=200"`` -> (("devices", "count"), 200); a value that
    is not TOML (``platform=swarmbot``) is a string; a part that is a whole
    number indexes an array (``outputs.0.kind``)."""
    key, sep, value = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise UsageError(f"--set {item!r}: expected key=value, e.g. --set rounds=20",
                         key="--set")
    parts = tuple(p.strip() for p in key.split("."))
    if any(p == "" for p in parts):
        raise UsageError(f"--set {item!r}: an empty part in the dotted key", key="--set")
    try:
        v = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        v = value.strip()
    return tuple(int(p) if p.isdigit() else p for p in parts), v


def set_paths(sets) -> list[tuple]:
    """The key path of each ``--set`` item, in order."""
    return [parse_set(item)[0] if isinstance(item, str) else tuple(item[0]) for item in sets]


def apply_sets(data: dict, sets) -> dict:
    """Each ``key=value`` of ``sets`` into a copy of ``data``."""
    import copy

    data = copy.deepcopy(data)
    for item in sets:
        path, v = parse_set(item) if isinstance(item, str) else item
        d = data
        for i, k in enumerate(path[:-1]):
            d = _step(d, k, path, i)
        last = path[-1]
        if isinstance(d, list):
            _index(d, last, path, len(path) - 1)
        d[last] = v
        if path == ("rounds",):
            data.pop("duration", None)
        elif path == ("duration",):
            data.pop("rounds", None)
    return data


def _step(d, k, path, i):
    """One part of a --set key: into a table (made if absent) or an array."""
    if isinstance(d, list):
        _index(d, k, path, i)
        return d[k]
    if not isinstance(d.get(k), (dict, list)):
        d[k] = {}
    return d[k]


def _index(arr: list, k, path, i) -> None:
    dotted = ".".join(str(p) for p in path)
    if not isinstance(k, int) or not 0 <= k < len(arr):
        where = ".".join(str(p) for p in path[:i]) or "the scenario"
        want = (f"an index from 0 to {len(arr) - 1}" if arr else
                "nothing (it is empty, so no index exists)")
        raise UsageError(f"--set {dotted}: {where} is an array of {len(arr)}; expected "
                         f"{want} at part {i + 1}", key="--set") from None


def warnings(program, sc) -> list[str]:
    """One line per reason the comparison would be empty or misleading."""
    out = []
    for name in sorted(sensors_read(program)):
        if name not in sc.sensors:
            out.append(f"warning: the program reads {_sensor_words(name)} but the scenario "
                       f"defines no [sensors.{name}]: it reads 0 everywhere")
    if moves(program) and not sc.motion:
        if _says_motion(sc):
            # a deliberate choice (the paper's Fig. 10 fields are read where
            # the robots stand): say what it means, not that it is wrong
            out.append("note: motion = false: the program drives mov but the robots stay "
                       "still, so its velocity is compared where they stand")
        else:
            out.append("warning: the program drives mov but the scenario leaves motion off: "
                       "the robots stay still (set motion = true to move them)")
    return out


def _says_motion(sc) -> bool:
    """Whether the scenario's own text sets ``motion`` (or --set did)."""
    if "motion" in sc.overridden:
        return True
    if sc.data:
        return "motion" in sc.data     # the file or a file it extends
    try:
        return "motion" in tomllib.loads(sc.text or "")
    except tomllib.TOMLDecodeError:
        return False


def _sensor_words(name: str) -> str:
    return f"(sense {name[-1]})" if name.startswith("sense") else f"({name})"
