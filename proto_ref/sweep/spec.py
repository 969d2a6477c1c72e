"""The sweep file: a program, a base scenario, and axes over scenario keys.

A sweep file is TOML::

    program = "examples/distance-to.proto"
    kind = "compare"                 # or "run" (the swarm only)
    scenario = "examples/distance-to.toml"   # optional base file
    zip = false                      # true: zip every axis; or [["a", "b"]] groups
    outputs = ["value"]              # optional: only these outputs' rows

    [scenario]                       # optional partial overrides of the base
    rounds = 40                      # (file = "..." here also names the base)

    [axes]
    "devices.neighbours" = [6, 10, 15, 30]
    platform = ["sim", "swarmbot"]
    seed = [0, 1, 2, 3, 4]

TOML forbids ``scenario`` as both a string and a table, so a file with
overrides names its base as ``file`` inside ``[scenario]``. An axis key is
any dotted scenario key (``sensors.sense1.region.radius``,
``perturbations.0.round``). Every error names the sweep file's line.
"""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..compare.locate import KeyLocator
from ..compare.scenario import DEFAULT_TOML
from ..language.errors import ScenarioError, Span, remember_source

KINDS = ("compare", "run")
_TOP = ("program", "kind", "scenario", "zip", "outputs", "axes", "path", "name")


@dataclass
class SweepSpec:
    """A parsed sweep: everything a cell needs, nothing run yet."""

    program: str                       # a path or Proto text
    base: dict                         # the base scenario as a TOML dict
    axes: dict                         # dotted key -> list of values (file order)
    kind: str = "compare"
    zip_groups: list = field(default_factory=list)   # lists of axis names zipped together
    outputs: tuple = ()                # only these outputs (empty: all)
    path: tuple = ()                   # extra library directories
    name: str = "sweep"
    file: str = "<sweep>"
    text: str = ""
    base_file: str | None = None       # where the base came from (for located errors)

    def span(self, key: tuple) -> Span:
        line, col = KeyLocator(self.text).find(key) if self.text else (0, 0)
        return Span(self.file, line, col)

    def error(self, message: str, key: tuple, hint: str | None = None) -> ScenarioError:
        dotted = ".".join(str(k) for k in key)
        return ScenarioError(f"{message} (key '{dotted}')", span=self.span(key), hint=hint,
                             key=dotted)


def load_sweep(source, **changes) -> SweepSpec:
    """A ``SweepSpec`` from a sweep file path, TOML text, a dict, or a spec.

    ``changes`` replace fields of the result (``axes=``, ``kind=`` ...).
    """
    if isinstance(source, SweepSpec):
        spec = copy.copy(source)
    elif isinstance(source, dict):
        spec = _from_dict(copy.deepcopy(source), "<sweep dict>", "", Path.cwd())
    else:
        text, file, where = _read(source)
        spec = parse_sweep(text, file, where)
    for k, v in changes.items():
        setattr(spec, k, v)
    return spec


def _read(source) -> tuple[str, str, Path]:
    if isinstance(source, Path) or (isinstance(source, str) and "\n" not in source
                                    and source.endswith(".toml")):
        p = Path(source)
        try:
            return p.read_text(encoding="utf-8"), str(p), p.parent
        except OSError as e:
            raise ScenarioError(f"cannot read sweep file: {e.strerror}",
                                span=Span(str(p))) from None
        except UnicodeDecodeError:
            raise ScenarioError("sweep file is not UTF-8 text", span=Span(str(p))) from None
    if isinstance(source, str):
        return source, "<sweep>", Path.cwd()
    raise ScenarioError(f"a sweep is a path, TOML text or dict, not {type(source).__name__}")


def parse_sweep(text: str, file: str = "<sweep>", where: Path | None = None) -> SweepSpec:
    """Validate a sweep file's text; relative paths are the current directory's
    (as on the command line), falling back to the sweep file's own directory."""
    remember_source(file, text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        import re

        m = re.search(r"line (\d+), column (\d+)", str(e))
        line, col = (int(m.group(1)), int(m.group(2))) if m else (0, 0)
        hint = ("a sweep with [scenario] overrides names its base file inside the table: "
                "[scenario] file = \"...\"") if "scenario" in str(e) else None
        raise ScenarioError(f"not valid TOML: {e}", span=Span(file, line, col),
                            hint=hint) from None
    return _from_dict(data, file, text, where or Path.cwd())


def _from_dict(data: dict, file: str, text: str, where: Path) -> SweepSpec:
    spec = SweepSpec(program="", base={}, axes={}, file=file, text=text)
    for k in data:
        if k not in _TOP:
            raise spec.error("unknown sweep key", (k,), hint="keys: " + ", ".join(_TOP))
    if "program" not in data:
        raise ScenarioError("a sweep needs 'program' (a .proto file)", span=Span(file, 1, 1),
                            key="program")
    spec.program = _program(spec, data["program"], where)
    spec.name = _string(spec, data.get("name", Path(file).stem if file[0] != "<" else "sweep"),
                        ("name",))
    spec.kind = _string(spec, data.get("kind", "compare"), ("kind",))
    if spec.kind not in KINDS:
        raise spec.error(f"expected one of {', '.join(KINDS)}, got '{spec.kind}'", ("kind",))
    spec.path = tuple(str(_resolve(p, where)) for p in
                      _strings(spec, data.get("path", []), ("path",)))
    spec.base, spec.base_file = _base(spec, data.get("scenario"), where)
    spec.axes = _axes(spec, data.get("axes", {}))
    spec.zip_groups = _zip(spec, data.get("zip", False))
    spec.outputs = tuple(_strings(spec, data.get("outputs", []), ("outputs",)))
    return spec


def _string(spec, v, key) -> str:
    if not isinstance(v, str) or not v:
        raise spec.error(f"expected a non-empty string, got {v!r}", key)
    return v


def _strings(spec, v, key) -> list:
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise spec.error("expected a list of strings", key)
    return v


def _resolve(p: str, where: Path) -> Path:
    """A relative path as the user typed it if it exists, else next to the sweep file."""
    path = Path(p)
    if path.is_absolute() or path.exists() or not (where / path).exists():
        return path
    return where / path


def _program(spec, v, where) -> str:
    v = _string(spec, v, ("program",))
    if "\n" in v or "(" in v:
        return v                         # Proto text inline
    path = _resolve(v, where)
    if not path.is_file():
        raise spec.error(f"no program file '{v}'", ("program",))
    return str(path)


def _base(spec, v, where) -> tuple[dict, str | None]:
    """The base scenario dict: the default, a file, and the inline overrides."""
    file = None
    overrides = {}
    if isinstance(v, str):
        file = v
    elif isinstance(v, dict):
        overrides = copy.deepcopy(v)
        file = overrides.pop("file", None)
        if file is not None and not isinstance(file, str):
            raise spec.error("expected a scenario file name", ("scenario", "file"))
    elif v is not None:
        raise spec.error("expected a scenario file name or a [scenario] table", ("scenario",))
    if "extends" in overrides:
        raise spec.error("the inline [scenario] overrides name their base file as "
                         "[scenario] file = \"...\"", ("scenario", "extends"))
    if file is None:
        return merge(scenario_dict(None, spec.program, spec.path), overrides), None
    path = _resolve(file, where)
    key = ("scenario",) if isinstance(v, str) else ("scenario", "file")
    if not path.is_file():
        raise spec.error(f"cannot read scenario file '{file}': no such file", key)
    from ..compare.scenario import scenario_data

    # its extends chain folded in: a cell carries the whole scenario,
    # whatever directory a worker runs in (check_cells validates it)
    base = scenario_data(path)
    return merge(_complete(base, spec.program, spec.path), overrides), str(path)


def default_dict(program=None, path=()) -> dict:
    """The default scenario as a TOML dict, completed for ``program`` as
    ``compare`` completes it (the sensors it reads, motion if it moves)."""
    try:
        from ..compare.derive import default_toml
    except ImportError:
        return tomllib.loads(DEFAULT_TOML)
    if program is None:
        return tomllib.loads(default_toml(None))
    from ..compare.runner import load_program

    return tomllib.loads(default_toml(load_program(program, path)[0]))


def _complete(data: dict, program=None, path=()) -> dict:
    """A partial scenario (no [manifold]) over the program's default."""
    try:
        from ..compare.derive import complete
    except ImportError:
        return data
    return complete(data, default_dict(program, path)) if "manifold" not in data else data


def scenario_dict(scenario=None, program=None, path=()) -> dict:
    """A scenario as a TOML dict: from a path, TOML text, a dict, or None
    (the default); partial ones are completed over the program's default."""
    if scenario is None:
        return default_dict(program, path)
    if isinstance(scenario, dict):
        return _complete(copy.deepcopy(scenario), program, path)
    from ..compare.scenario import load_scenario

    sc = load_scenario(scenario)           # validated, errors located in the file
    return _complete(copy.deepcopy(sc.data), program, path)   # its extends folded in


def merge(base: dict, overrides: dict) -> dict:
    """``overrides`` over ``base``: tables merge key by key, anything else replaces.

    Setting one of ``devices.count/neighbours/range`` when the other two are
    set drops the one that follows (as ``--neighbours`` does on the command
    line); ``rounds`` and ``duration`` replace each other.
    """
    out = copy.deepcopy(base)
    for k, v in overrides.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and k != "region":
            # a region is one value: a rect over a disk must not keep the radius
            if k == "devices":
                for dk, dv in v.items():
                    set_key(out, ("devices", dk), dv)
            else:
                out[k] = merge(out[k], v)
        else:
            set_key(out, (k,), v)
    return out


# what setting a devices key drops when all three would be set (runner's rule)
_DEVICES_DROP = {"count": "range", "neighbours": "range", "range": "count"}


def set_key(d: dict, key: tuple, value) -> None:
    """Set a dotted scenario key in a TOML dict (creating tables on the way).

    Integer parts index arrays (``perturbations.0.round``).
    """
    cur = d
    for i, part in enumerate(key[:-1]):
        nxt = key[i + 1]
        if isinstance(cur, list):
            cur = cur[int(part)]
            continue
        if part not in cur or not isinstance(cur[part], (dict, list)):
            cur[part] = [] if isinstance(nxt, int) else {}
        cur = cur[part]
    last = key[-1]
    if isinstance(cur, list):
        cur[int(last)] = copy.deepcopy(value)
        return
    cur[last] = copy.deepcopy(value)
    if key[:-1] == ("devices",) and last in _DEVICES_DROP:
        if all(k in cur for k in _DEVICES_DROP):
            cur.pop(_DEVICES_DROP[last])
    if key == ("rounds",):
        d.pop("duration", None)
    elif key == ("duration",):
        d.pop("rounds", None)


def split(dotted: str) -> tuple:
    """``"perturbations.0.round"`` -> ("perturbations", 0, "round")."""
    return tuple(int(p) if p.isdigit() else p for p in dotted.split("."))


def _axes(spec, v) -> dict:
    if not isinstance(v, dict):
        raise spec.error("expected a table [axes] of key = [values]", ("axes",))
    axes = {}
    for name, values in v.items():
        key = ("axes", name)
        if isinstance(values, dict):
            raise spec.error("an axis is a list of values, not a table", key,
                             hint=f'quote a dotted scenario key: "{name}.x" = [...]')
        values = values if isinstance(values, list) else [values]
        if not values:
            raise spec.error("an axis needs at least one value", key)
        if any(p == "" for p in name.split(".")):
            raise spec.error("an empty part in the dotted key", key)
        if len({repr(x) for x in values}) != len(values):
            raise spec.error("an axis repeats a value (a cell would run twice)", key)
        axes[name] = values
    return axes


def _zip(spec, v) -> list:
    if v is False:
        return []
    if v is True:
        return [list(spec.axes)] if spec.axes else []
    if not isinstance(v, list) or not all(isinstance(g, list) for g in v):
        raise spec.error("expected true, false, or a list of lists of axis names", ("zip",))
    seen = set()
    for g in v:
        for name in g:
            if name not in spec.axes:
                raise spec.error(f"no axis '{name}' to zip", ("zip",),
                                 hint="axes: " + ", ".join(spec.axes))
            if name in seen:
                raise spec.error(f"axis '{name}' is in two zip groups", ("zip",))
            seen.add(name)
        lengths = {len(spec.axes[name]) for name in g}
        if len(lengths) > 1:
            raise spec.error("zipped axes need the same number of values: " + ", ".join(
                f"{name} has {len(spec.axes[name])}" for name in g), ("zip",))
    return [list(g) for g in v]
