"""``proto-ref budget``: split a scenario's approximation error into its
sources (discretisation, measure weights, clocks, noise, loss, the
neighbour table, motion), each with its spread over seeds."""

from __future__ import annotations

import sys
from pathlib import Path

from .compare import add_scenario_arguments, overrides
from .sweep import CellProgress, add_executor_arguments, executor_kwargs

HELP = "the error budget: each error source's share of the scenario's error"


def add_budget_arguments(p) -> None:
    """The flags ``budget`` and ``compare --budget`` share."""
    p.add_argument("--seeds", type=int, default=3, metavar="N",
                   help="seeds per stage: the scenario's and the next N-1 (default 3)")
    p.add_argument("--metric", metavar="M", help="the error figure (default: rms for a "
                   "scalar, disagreement, mean_angle_error, wasserstein)")
    p.add_argument("--output", metavar="NAME", help="which output (default: the first)")


def add_arguments(p) -> None:
    add_scenario_arguments(p)
    add_budget_arguments(p)
    p.add_argument("--json", metavar="FILE", help="where to write the budget as JSON "
                   "(default: DIR/<program>-budget.json)")
    p.add_argument("--no-plots", action="store_true", help="write no waterfall PNG")
    p.add_argument("--html", action="store_true", help="also write an HTML page")
    add_executor_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress display")


def compute(args, *, cells_dir=None, force=None):
    """The budget for parsed arguments (``budget`` or ``compare --budget``)."""
    from ..language.errors import ScenarioError, Span
    from ..sweep.error_budget import budget

    if args.seeds < 1:
        raise ScenarioError(f"expected at least 1 seed, got {args.seeds}", span=Span("--seeds"))
    return budget(args.program, args.scenario, seeds=args.seeds, metric=args.metric,
                  output=args.output, path=tuple(args.path), out=cells_dir,
                  sets=tuple(getattr(args, "sets", ())),
                  force=getattr(args, "force", False) if force is None else force,
                  redo=getattr(args, "redo", False),
                  progress=CellProgress("budget cells", quiet=getattr(args, "quiet", False)),
                  **{k: v for k, v in executor_kwargs(args).items()},
                  **overrides(args))


def table(b):
    from rich.table import Table

    from ..compare.report import _fmt

    t = Table(title=f"error budget: {b.metric} of '{b.output}' on {b.platform}, "
                    f"seeds {b.seeds}")
    for col in ("source", "share", "± s.d.", "% of total", "error once on"):
        t.add_column(col, justify="left" if col == "source" else "right")
    for source, share, sd, pct, cum in b.rows():
        style = "bold" if source == "total" else None
        t.add_row(source, _fmt(share), _fmt(sd), f"{pct:.1f} %" if pct == pct else "—",
                  _fmt(cum), style=style)
    return t


def run(args) -> int:
    from rich.console import Console

    from ..sweep.error_budget import write_budget

    stem = Path(args.program).stem or "budget"
    b = compute(args, cells_dir=Path(args.out) / f"{stem}-budget-cells")
    Console().print(table(b))
    written = write_budget(b, args.out, stem=stem, json_path=args.json,
                           plots=not args.no_plots, html_page=args.html)
    print("wrote:", file=sys.stderr)
    for p in written:
        print(f"  {p}", file=sys.stderr)
    return 0
