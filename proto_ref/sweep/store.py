"""A sweep's directory: one file per finished cell, and the tidy table.

``DIR/cells/<id>.json`` is written atomically the moment a cell finishes,
so an interrupted sweep loses at most the cells still running, and a
rerun reads them back instead of recomputing. ``DIR/results.csv`` (and
``DIR/results.parquet`` when pyarrow is installed) is rebuilt from the
cells in grid order, whatever order they finished in: one row per cell
and output, the axis values as columns.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from ..language.errors import ScenarioError, Span


def write_file(path: Path, data: str | bytes) -> Path:
    """Every file of a sweep goes through here: whole or not at all (the
    project's safe writer where it exists, else the report's atomic one)."""
    try:
        from ..io import write_file as safe_write
    except ImportError:
        from ..compare.report import atomic_write as safe_write
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return safe_write(path, data)


class Store:
    """The cells already computed under ``out`` (None: keep them in memory)."""

    def __init__(self, out=None):
        self.out = Path(out) if out is not None else None
        self.memory: dict[str, dict] = {}
        self.on_put = None          # called now and then as cells arrive (the table)
        if self.out is not None:
            if self.out.exists() and not self.out.is_dir():
                raise ScenarioError(f"the sweep output '{self.out}' exists and is not a "
                                    "directory", span=Span(str(self.out)))
            (self.out / "cells").mkdir(parents=True, exist_ok=True)

    def _cell_path(self, cell_id: str) -> Path:
        return self.out / "cells" / f"{cell_id}.json"

    def get(self, cell_id: str) -> dict | None:
        if cell_id in self.memory:
            return self.memory[cell_id]
        if self.out is None:
            return None
        p = self._cell_path(cell_id)
        try:
            rec = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None       # absent, or torn by something other than us: recompute
        if rec.get("id") != cell_id:
            return None
        self.memory[cell_id] = rec
        return rec

    def put(self, record: dict) -> None:
        self.memory[record["id"]] = record
        if self.out is not None:
            write_file(self._cell_path(record["id"]), json.dumps(record, indent=1))


# ---------------------------------------------------------------------------
# The table

FIRST = ("cell", "status", "output", "kind")


def table_rows(tasks, store: Store, *, wall: bool = False) -> list[dict]:
    """The tidy table: per task in grid order, one row per output.

    A failed cell has one row with ``status = "error"`` and the first line
    of its error; a cell not computed yet has none. ``wall`` adds each
    cell's seconds (left out of results.csv so that it is the same on any
    executor).
    """
    rows = []
    for t in tasks:
        rec = store.get(t.id)
        if rec is None:
            continue
        base = {**t.values, "cell": t.index, "status": rec["status"]}
        if wall:
            base["wall_s"] = rec.get("wall_s")
        if rec["status"] != "ok":
            rows.append({**base, "error": (rec.get("error") or "").splitlines()[0]})
            continue
        for r in rec["rows"]:
            rows.append({**base, **{k: v for k, v in r.items() if k not in base}})
    return rows


def columns(rows: list[dict], axes) -> list[str]:
    cols = list(axes)
    for c in FIRST:
        if any(c in r for r in rows) and c not in cols:
            cols.append(c)
    for r in rows:
        for k in r:
            if k not in cols and k != "error":
                cols.append(k)
    if any("error" in r for r in rows):
        cols.append("error")
    return cols


def _cell_text(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else
                                                  ("inf" if v > 0 else "-inf"))
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v)
    return str(v)


def csv_text(rows: list[dict], cols: list[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_cell_text(r.get(c)) for c in cols])
    return buf.getvalue()


def write_table(out: Path, rows: list[dict], axes) -> list[Path]:
    """DIR/results.csv, and DIR/results.parquet if pyarrow is importable."""
    cols = columns(rows, axes)
    written = [write_file(out / "results.csv", csv_text(rows, cols))]
    pq = _parquet_bytes(rows, cols)
    if pq is not None:
        written.append(write_file(out / "results.parquet", pq))
    return written


def _parquet_bytes(rows, cols) -> bytes | None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    data = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        kinds = {type(v) for v in vals if v is not None}
        if kinds - {int, float, bool, str} or len(kinds - {int, float}) > 1 or \
                (str in kinds and len(kinds) > 1):
            vals = [None if v is None else _cell_text(v) for v in vals]   # mixed: as text
        elif kinds == {int, float}:
            vals = [None if v is None else float(v) for v in vals]
        data[c] = vals
    buf = pa.BufferOutputStream()
    pq.write_table(pa.table(data), buf)
    return buf.getvalue().to_pybytes()


def read_csv(path) -> list[dict]:
    """results.csv back as dicts of text (for tests and notebooks)."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))
