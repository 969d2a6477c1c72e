"""What a worker does with one cell: run it, and turn the result into rows.

``run_task`` never raises for a fault of the cell: a ``ProtoError`` (or
any exception in a worker) becomes a record with ``status = "error"`` and
the error's text, so one bad corner of a grid does not stop the sweep.
The record is plain data (it crosses processes and machines).
"""

from __future__ import annotations

import math
import time
import traceback
from pathlib import Path

from .cells import Task

# an output's headline figures that become columns (whichever it has)
METRICS = ("rms", "max_abs_error", "mean_error", "mean_relative_error",
           "mean_relative_signed_error", "p95_relative_error", "infinite_agreement",
           "reference_self_error", "disagreement", "mean_angle_error", "magnitude_ratio",
           "wasserstein", "agreement")


def run_task(task: Task) -> dict:
    """The record of one cell: ``id``, ``index``, ``values``, ``status``
    ("ok" or "error"), ``rows`` (one per output), ``error``, ``wall_s``."""
    t0 = time.perf_counter()
    record = {"id": task.id, "index": task.index, "values": task.values, "status": "ok",
              "rows": [], "error": None, "details": {}}

    try:
        program = _program(task)
        sc = _scenario(task)
        if task.kind == "run":
            record["rows"] = _run_rows(program, sc, task)
        else:
            record["rows"], record["details"] = _compare_rows(program, sc, task)
    except Exception as e:   # noqa: BLE001 — a cell's failure is data, not a crash
        record["status"] = "error"
        record["error"] = _describe(e)
    record["wall_s"] = time.perf_counter() - t0
    return record


def _describe(e: Exception) -> str:
    from ..language.errors import ProtoError

    if isinstance(e, ProtoError) and e.key and e.span.file.startswith("<scenario"):
        # the cell's scenario is a dict dumped to TOML: its lines mean nothing
        # to the user, the key does
        msg = e.message
        cut = msg.rfind(" (key '")
        msg = msg[:cut] if cut > 0 and msg.endswith("')") else msg
        return f"scenario key '{e.key}': {msg}" + (f"\n  hint: {e.hint}" if e.hint else "")
    if isinstance(e, ProtoError):
        return e.format()
    last = traceback.extract_tb(e.__traceback__)[-1:] if e.__traceback__ else []
    where = f" (at {Path(last[0].filename).name}:{last[0].lineno})" if last else ""
    return f"internal error: {type(e).__name__}: {e}{where}"


def _program(task: Task):
    from ..language import loader

    if task.program_file != "<program>" and Path(task.program_file).is_file() \
            and Path(task.program_file).read_text(encoding="utf-8") == task.program:
        return loader.load(Path(task.program_file), path=task.path)
    return loader.parse(task.program, filename=task.program_file, path=task.path)


def _scenario(task: Task):
    from ..compare.scenario import load_scenario

    sc = load_scenario(task.scenario)
    if task.platform is not None:
        sc.platform = task.platform     # resolve() takes a Platform as it is
    return sc


def _compare_rows(program, sc, task: Task) -> tuple[list[dict], dict]:
    """One row per output, and per output what a study needs beyond the
    table's columns (the whole settle record), kept in the cell file."""
    from ..compare.report import json_safe
    from ..compare.runner import compare

    rep = compare(program, sc, path=task.path)
    devices = rep.data["scenario"]["devices"]
    rows, details = [], {}
    for o in rep.outputs:
        if task.outputs and o["name"] not in task.outputs:
            continue
        row = {"output": o["name"], "kind": o["kind"], "devices": devices["count"],
               "range": devices["range"], "neighbours_expected": devices["neighbours"]}
        row.update({k: _num(o[k]) for k in METRICS if k in o})
        settle = [s for s in o.get("settle_rounds") or () if s.get("perturbation")]
        details[o["name"]] = json_safe({"settle_rounds": o.get("settle_rounds")})
        for i, s in enumerate(settle):        # one pair of columns per perturbation
            tail = f"_{i + 1}" if i else ""
            row["settle_rounds" + tail] = s["rounds"]
            row["reference_settle_rounds" + tail] = s.get("reference_rounds")
        rows.append(row)
    return rows, details


def _run_rows(program, sc, task: Task) -> list[dict]:
    import numpy as np

    from ..compare.runner import build_environment, resolve, run_swarm, _place

    setup = resolve(sc)
    swarm = run_swarm(program, setup, _place(setup), build_environment(sc, setup.period))
    final = swarm.rounds[-1]
    alive = final.alive if final.alive is not None else np.ones(len(final.positions), bool)
    row = {"output": "value", "kind": "run", "devices": int(setup.count),
           "range": float(setup.radius), "neighbours_expected": float(setup.neighbours),
           "rounds": int(setup.rounds), "alive": int(np.count_nonzero(alive))}
    value = final.value
    if not isinstance(value, tuple):
        v = np.asarray(value, float)[alive]
        finite = v[np.isfinite(v)]
        row.update({"finite_fraction": float(finite.size / max(v.size, 1)),
                    "value_mean": _num(finite.mean()) if finite.size else None,
                    "value_min": _num(finite.min()) if finite.size else None,
                    "value_max": _num(finite.max()) if finite.size else None})
    for k, v in swarm.info.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool) and k != "rounds":
            row[f"swarm_{k}"] = _num(v)
    return [row]


def _num(v):
    """numpy scalars to Python (a cell's record is plain data)."""
    if v is None or isinstance(v, (bool, str)):
        return v
    f = float(v)
    return int(f) if isinstance(v, int) or (hasattr(v, "dtype") and v.dtype.kind in "iu") \
        else (f if not math.isnan(f) else math.nan)
