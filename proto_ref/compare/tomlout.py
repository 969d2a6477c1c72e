"""dict → TOML text, so a scenario given as a dict is validated (and its
errors located) exactly like a file."""

from __future__ import annotations

import math
import re

from ..language.errors import ScenarioError


def dump_toml(d: dict) -> str:
    lines: list[str] = []
    _dump_table(d, (), lines)
    return "\n".join(lines) + "\n"


def _is_table(v) -> bool:
    return isinstance(v, dict)


def _is_table_array(v) -> bool:
    return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)


def _dump_table(d: dict, prefix: tuple, lines: list) -> None:
    for k, v in d.items():
        if not _is_table(v) and not _is_table_array(v):
            lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in d.items():
        if _is_table(v):
            lines.append(f"[{'.'.join(_key(x) for x in (*prefix, k))}]")
            _dump_table(v, (*prefix, k), lines)
        elif _is_table_array(v):
            for item in v:
                lines.append(f"[[{'.'.join(_key(x) for x in (*prefix, k))}]]")
                _dump_table(item, (*prefix, k), lines)


def _key(k) -> str:
    k = str(k)
    return k if re.fullmatch(r"[A-Za-z0-9_\-]+", k) else '"' + k.replace('"', '\\"') + '"'


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and (math.isinf(v) or math.isnan(v)):
            return ("-inf" if v < 0 else "inf") if math.isinf(v) else "nan"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise ScenarioError(f"cannot use a {type(v).__name__} in a scenario")
