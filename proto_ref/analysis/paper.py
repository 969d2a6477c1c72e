"""The seed paper's experiments (docs: PAPER-EXPERIMENTS.md), ours beside theirs.

``paper_table()`` runs every experiment of the paper (Figs. 10-20, 22-24)
on the scenarios under ``examples/paper/`` and the theory rows beside
them, and returns one or more rows per figure: ``figure`` ("Fig. N"),
``quantity``, ``paper``, ``ours`` (measured), ``reference`` (the continuous
reference's own figure where there is one), ``setting``, ``wall_s`` and
``note`` (why ours differs, from a measurement). ``small=True`` shrinks
counts, rounds and trials so a test runs it in seconds; the ``setting``
column says what ran.

    python -m proto_ref.analysis.paper [--small] [--json out.json] [--only "Fig. 24"]
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from .experiments import EXPERIMENTS, Experiment
from .fits import format_table

PAPER_COLUMNS = ("figure", "quantity", "paper", "ours", "reference", "setting", "wall_s",
                 "note")


def paper_runs(small: bool = False, only=None) -> dict:
    """``{"Fig. N": Experiment}`` for every experiment (or those in ``only``),
    the theory rows folded into the figures they anchor."""
    from .theory import theory_rows

    names = list(EXPERIMENTS) if only is None else [n for n in EXPERIMENTS if n in only]
    runs = {name: EXPERIMENTS[name](small) for name in names}
    if only is None or "theory" in only:
        for row in theory_rows(small):
            runs.setdefault(row["figure"], Experiment()).rows.append(row)
    return runs


def rows_of(runs: dict) -> list[dict]:
    return [row for ex in runs.values() for row in ex.rows]


def paper_table(small: bool = False, only=None) -> list[dict]:
    """The rows of every experiment (see the module docstring)."""
    return rows_of(paper_runs(small, only))


def _plain(v):
    """JSON-safe: NaN and infinities become None, numpy scalars floats."""
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if hasattr(v, "item"):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m proto_ref.analysis.paper",
        description="Run the seed paper's experiments and print ours beside the paper's "
                    "numbers (full size takes several minutes).")
    ap.add_argument("--small", action="store_true",
                    help="fewer robots, rounds and trials (seconds, not minutes)")
    ap.add_argument("--json", metavar="FILE", help="also write the rows as JSON to FILE")
    ap.add_argument("--only", action="append", metavar="FIG",
                    help='run only this figure ("Fig. 24"; repeatable; "theory" for the '
                         "theory rows)")
    args = ap.parse_args(argv)
    if args.only:
        unknown = [o for o in args.only if o not in EXPERIMENTS and o != "theory"]
        if unknown:
            ap.error(f"unknown figure {unknown[0]!r}; expected one of "
                     f"{', '.join(EXPERIMENTS)}, theory")
    rows = paper_table(small=args.small, only=args.only)
    print(format_table(rows, PAPER_COLUMNS))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump([{k: _plain(r.get(k)) for k in PAPER_COLUMNS} for r in rows], f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
