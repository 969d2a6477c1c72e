"""``proto-ref sweep``: run one comparison per cell of a grid of scenario
settings and gather them in DIR/results.csv (resumable)."""

from __future__ import annotations

import sys
from contextlib import contextmanager
from pathlib import Path

HELP = "run a grid of comparisons (a sweep file) into one table, resumably"


def add_executor_arguments(p) -> None:
    """The flags ``sweep`` and ``budget`` share: where the cells run."""
    g = p.add_argument_group("executor (default: a local process pool, one worker per core)")
    g.add_argument("--executor", choices=("serial", "pool", "dask"),
                   help="serial, pool, or dask (implied by --scheduler / --dask-local)")
    g.add_argument("-j", "--workers", type=int, metavar="N", help="process pool size")
    g.add_argument("--scheduler", metavar="ADDR",
                   help="run the cells on a Dask cluster (tcp://host:8786); "
                        "needs pip install 'proto-ref[dask]'")
    g.add_argument("--dask-local", type=int, metavar="N",
                   help="start a Dask LocalCluster of N worker processes")
    if "--force" not in p._option_string_actions:     # compare's flags may have it
        p.add_argument("--force", action="store_true", help="recompute every cell")
    p.add_argument("--redo", action="store_true", help="recompute the cells that failed")


def add_arguments(p) -> None:
    p.add_argument("sweep", help="a sweep TOML file (program, scenario, [axes])")
    p.add_argument("-o", "--out", metavar="DIR", default="proto-ref-sweep",
                   help="directory for the cells and results.csv (default: proto-ref-sweep)")
    add_executor_arguments(p)
    p.add_argument("--plot", metavar="METRIC:AXIS", action="append", default=[],
                   help="draw METRIC against AXIS with its spread over seeds (repeatable)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


@contextmanager
def term_as_interrupt():
    """``kill PID`` stops a sweep as Ctrl-C does: the finished cells are
    filed, the table of what is done is written, the workers are shut down."""
    import signal

    def stop(signum, frame):
        raise KeyboardInterrupt

    try:
        old = signal.signal(signal.SIGTERM, stop)
    except ValueError:              # not the main thread (a sweep called from one)
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def executor_kwargs(args) -> dict:
    return {k: getattr(args, k, None) for k in ("executor", "workers", "scheduler", "dask_local")}


class CellProgress:
    """Cells done of the total, the rate, the time left, failures as they come."""

    def __init__(self, what: str = "cells", quiet: bool = False):
        from rich.console import Console

        self.console = Console(stderr=True)
        self.what, self.quiet = what, quiet
        self._p = None

    def start(self, total: int, cached: int, where: str) -> None:
        if cached:
            self.console.print(f"{cached} {self.what} already done (read back)")
        if not total:
            return
        self.console.print(f"running {total} {self.what} {where}")
        if self.quiet:
            return
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, ProgressColumn,
                                   TextColumn, TimeElapsedColumn, TimeRemainingColumn)
        from rich.text import Text

        class Rate(ProgressColumn):
            def render(self, task):
                speed = task.finished_speed or task.speed
                return Text(f"{speed * 60:.1f}/min" if speed else "–/min")

        self._p = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                           Rate(), TimeElapsedColumn(), TextColumn("ETA"),
                           TimeRemainingColumn(), console=self.console, transient=True)
        self._task = self._p.add_task(self.what, total=total)
        self._p.start()

    def advance(self, record: dict) -> None:
        if record["status"] != "ok":
            first = (record.get("error") or "").splitlines()[0]
            self.console.print(f"[yellow]cell {record['index']} failed:[/] {first}",
                               markup=True, highlight=False)
        if self._p is not None:
            self._p.advance(self._task)

    def close(self) -> None:
        if self._p is not None:
            self._p.stop()
            self._p = None


def check_plots(plots, columns) -> list[tuple[str, str]]:
    from ..language.errors import ProtoError, Span
    from ..sweep.plot import parse_plot

    out = []
    for text in plots:
        try:
            metric, axis = parse_plot(text)
        except ValueError as e:
            raise ProtoError(str(e), span=Span("--plot")) from None
        for name, what in ((metric, "metric"), (axis, "axis")):
            if columns and name not in columns:
                raise ProtoError(f"{text}: no {what} column '{name}'", span=Span("--plot"),
                                 hint="columns: " + ", ".join(columns))
        out.append((metric, axis))
    return out


def run(args) -> int:
    from ..sweep import load_sweep, run_sweep
    from ..sweep.plot import write_plot
    from ..sweep.store import columns

    spec = load_sweep(args.sweep)
    check_plots(args.plot, [])                 # the syntax now, the columns once run
    try:
        with term_as_interrupt():
            result = run_sweep(spec, args.out, force=args.force, redo=args.redo,
                               progress=CellProgress(quiet=args.quiet),
                               **executor_kwargs(args))
    except KeyboardInterrupt:
        print(f"interrupted: the finished cells are kept in {args.out}; the same command "
              "resumes", file=sys.stderr)
        raise
    written = list(result.written)
    plots = check_plots(args.plot, columns(result.rows, result.axes))
    for metric, axis in plots:
        written.append(write_plot(Path(args.out), result.rows, metric, axis, result.axes))
    n = len({t.id for t in result.tasks})
    print(f"{n} cells: {result.computed} computed, {result.cached} read back, "
          f"{len(result.failed)} failed", file=sys.stderr)
    for rec in result.failed:
        print(f"  cell {rec['index']} {rec['values']}: "
              f"{(rec.get('error') or '').splitlines()[0]}", file=sys.stderr)
    print("wrote:", file=sys.stderr)
    for p in written:
        print(f"  {p}", file=sys.stderr)
    return 65 if result.failed else 0
