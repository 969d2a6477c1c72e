"""Cells: one point of a sweep's grid, as a self-contained task.

A ``Task`` carries everything a worker needs (the program's text, the
whole scenario as a dict, an optional platform object), so any process,
or any machine of a Dask cluster, computes the same cell the same way:
the seed is the scenario's ``seed`` key, a value of the cell itself,
never the worker's. Its ``id`` is a hash of that content, so a finished
cell is found again after an interruption, and a cell whose scenario
changed is not mistaken for an old one.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from .spec import SweepSpec, set_key, split

FORMAT = 2     # bump when a cell's record changes meaning


@dataclass
class Task:
    index: int
    values: dict                 # axis name -> this cell's value, in axis order
    program: str                 # Proto source text
    program_file: str            # where it came from (a worker re-reads it if present)
    scenario: dict               # the whole scenario, as a TOML dict
    kind: str = "compare"
    outputs: tuple = ()
    path: tuple = ()
    platform: object = None      # a Platform replacing the scenario's (the budget's stages)
    id: str = field(default="", init=False)

    def __post_init__(self):
        self.id = cell_id(self)


def _canonical(x):
    """JSON-able, with floats exact and inf/nan spelled out."""
    if isinstance(x, dict):
        return {str(k): _canonical(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_canonical(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return repr(x)
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return _canonical(dataclasses.asdict(x))
    return x


def cell_id(task: Task) -> str:
    from .. import __version__

    platform = task.platform
    if platform is not None:
        # the error model only: two stages with the same figures are one cell
        platform = {k: v for k, v in dataclasses.asdict(platform).items()
                    if k not in ("name", "description", "source")}
    doc = {"format": FORMAT, "version": __version__, "program": task.program,
           "scenario": task.scenario, "kind": task.kind, "outputs": list(task.outputs),
           "platform": platform}
    text = json.dumps(_canonical(doc), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def grid(spec: SweepSpec) -> list[dict]:
    """Every cell's axis values: zip groups move together, the rest cross
    (the last axis varies fastest)."""
    grouped = {name: g for g in spec.zip_groups for name in g}
    factors, done = [], set()
    for name in spec.axes:
        if name in done:
            continue
        names = grouped.get(name, [name])
        done.update(names)
        factors.append([dict(zip(names, combo))
                        for combo in zip(*(spec.axes[n] for n in names))])
    cells = []
    for combo in itertools.product(*factors):
        values = {}
        for part in combo:
            values.update(part)
        cells.append({name: values[name] for name in spec.axes})
    return cells


def program_text(program: str) -> tuple[str, str]:
    """(text, file) of a program given as a path or as Proto text."""
    if "\n" not in program and "(" not in program and Path(program).is_file():
        return Path(program).read_text(encoding="utf-8"), program
    return program, "<program>"


def tasks(spec: SweepSpec) -> list[Task]:
    text, file = program_text(spec.program)
    out = []
    for i, values in enumerate(grid(spec)):
        sc = copy.deepcopy(spec.base)
        for name, v in values.items():
            try:
                set_key(sc, split(name), v)
            except (IndexError, TypeError, ValueError, AttributeError):
                raise spec.error(f"the base scenario has no place for '{name}' (an index "
                                 "past the end of an array, or a value where a table "
                                 "is needed)", ("axes", name)) from None
        out.append(Task(i, values, text, file, sc, spec.kind, spec.outputs, spec.path))
    return out
