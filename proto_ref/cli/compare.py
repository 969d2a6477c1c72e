"""``proto-ref compare``: run a program as a swarm and as the reference,
and report the approximation error between them."""

from __future__ import annotations

import sys
from pathlib import Path

from ..vm.backends import BACKENDS

HELP = "compare the discrete swarm with the continuous reference on a scenario"


def add_scenario_arguments(p) -> None:
    """The flags ``compare`` and ``run`` share (they override the file)."""
    p.add_argument("program", help="a .proto file")
    p.add_argument("--scenario", metavar="FILE.toml",
                   help="scenario TOML, complete or partial (default: the default "
                        "scenario completed for the program; `proto-ref scenario "
                        "--default` prints it)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="sets",
                   help="override one scenario key, e.g. --set rounds=20 --set "
                        "sensors.sense1.region.radius=5 (repeatable)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("-n", type=int, metavar="N", dest="count", help="number of devices")
    g.add_argument("--neighbours", type=float, metavar="K",
                   help="expected neighbourhood size (sets the count or the range)")
    p.add_argument("--platform", metavar="P", help=platform_help())
    p.add_argument("--rounds", type=int, metavar="R", help="number of rounds")
    p.add_argument("--seed", type=int, metavar="S", help="random seed")
    p.add_argument("--points-per-neighbourhood", type=int, metavar="K",
                   help="reference mesh density: mesh points per neighbourhood "
                        "([reference] points_per_neighbourhood)")
    p.add_argument("--no-refine", action="store_true",
                   help="skip the refined (x2) reference mesh: half the memory, but no "
                        "reference uncertainty")
    p.add_argument("-o", "--out", metavar="DIR", default="proto-ref-out",
                   help="output directory; each run writes its own folder "
                        "DIR/<program>-<scenario>/ (default DIR: proto-ref-out)")
    p.add_argument("--force", action="store_true",
                   help="overwrite the run's folder if an earlier run wrote it")
    p.add_argument("--path", metavar="DIR", action="append", default=[],
                   help="extra library directory for the program (repeatable)")
    p.add_argument("--backend", choices=list(BACKENDS), default=None,
                   help="VM backend of the compiled path: auto (default), interp (the "
                        "interpreting VM) or fused (the script translated into one "
                        "function per round); all give the same values")


def _jobs(text: str) -> int:
    import argparse

    if not text.strip().isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of processes of at "
                                         f"least 1, got {text!r}")
    return int(text)


def add_arguments(p) -> None:
    add_scenario_arguments(p)
    p.add_argument("--json", metavar="FILE", help="where to write the JSON report "
                   "(default: DIR/<program>-<scenario>/<program>.json)")
    p.add_argument("--no-plots", action="store_true", help="write no PNG figures")
    p.add_argument("--jobs", type=_jobs, metavar="N", default=None,
                   help="processes to use: 1 runs everything in this one; 2 or more "
                        "(default: PROTO_REF_JOBS, else one per core) runs the refined "
                        "reference beside the swarm when that gains, and draws the figures "
                        "in a process of their own; the same values")
    p.add_argument("--html", action="store_true",
                   help="also write one self-contained HTML page with the run player")
    add_player_arguments(p)
    p.add_argument("--budget", action="store_true", help="also the error budget (see "
                   "proto-ref budget): JSON key 'budget', a waterfall figure")
    from .budget import add_budget_arguments

    add_budget_arguments(p.add_argument_group("error budget (with --budget)"))


def player_rounds(text: str) -> int:
    """``--player-rounds``: an integer of at least 2 (a usage error otherwise)."""
    import argparse

    try:
        k = int(text)
    except ValueError:
        k = 0
    if k < 2:
        raise argparse.ArgumentTypeError(f"expected a whole number of rounds >= 2, got '{text}'")
    return k


def add_player_arguments(p) -> None:
    p.add_argument("--player-rounds", type=player_rounds, default=200, metavar="K",
                   help="rounds the HTML player holds at most; longer runs are sampled "
                        "evenly, perturbations kept (default 200; the page grows about "
                        "2 bytes per device, round and layer)")


def platform_help(default: str | None = None) -> str:
    from ..platforms import BUNDLED

    tail = f" (default {default})" if default else ""
    return f"platform: one of {', '.join(BUNDLED)}, or a platform TOML file{tail}"


def print_warnings(lines) -> None:
    from ..io.text import printable

    for line in lines:
        print(printable(line), file=sys.stderr)


def sibling_note(args) -> str | None:
    """A program run without --scenario beside a scenario of its own name
    (examples/dilate.proto, examples/dilate.toml): one line saying so."""
    if getattr(args, "scenario", None) or not str(args.program).endswith(".proto"):
        return None
    own = Path(args.program).with_suffix(".toml")
    if own.is_file():
        return (f"note: {own} is this program's scenario (its geometry and sensors); "
                f"the default scenario is used unless you pass --scenario {own}")
    return None


def program_from_scenario(args) -> None:
    """``compare SCENARIO.toml``: a scenario that names its program
    (``program = "x.proto"``) is enough; the file becomes ``--scenario``."""
    prog = getattr(args, "program", None)
    if getattr(args, "verb", None) not in ("compare", "run", "budget"):
        return
    if (not isinstance(prog, str) or not hasattr(args, "scenario") or args.scenario
            is not None or Path(prog).suffix.lower() != ".toml"):
        return
    from ..compare.scenario import scenario_program
    from ..language.errors import Span, UsageError

    if not Path(prog).is_file():
        return            # the program check says what it is
    named = scenario_program(prog)
    if named is None:
        raise UsageError("a scenario (TOML) that names no program; expected a .proto file",
                         span=Span(prog),
                         hint=f"give the program and --scenario {prog}, or name it in the "
                              "scenario: program = \"file.proto\"")
    args.scenario, args.program = prog, named


def run_name(program: str, scenario: str | None) -> str:
    """``<program>-<scenario>``, as ``Report.run_name`` names it."""
    prog = Path(program).stem if Path(program).suffix == ".proto" else "program"
    scen = Path(scenario).stem if scenario and "\n" not in scenario else "default"
    return f"{prog or 'program'}-{scen or 'default'}"


def run_folder(args) -> Path:
    """DIR/<program>-<scenario>/, refused before the run if an earlier run
    wrote it and ``--force`` is not given."""
    from ..language.errors import UsageError

    folder = Path(args.out) / run_name(args.program, args.scenario)
    if folder.is_dir() and any(folder.iterdir()) and not args.force:
        raise UsageError(f"{folder} holds an earlier run", key="--out",
                         hint="pass --force to overwrite it, or -o another directory")
    return folder


def overrides(args) -> dict:
    return {"count": args.count, "neighbours": args.neighbours, "platform": args.platform,
            "rounds": args.rounds, "seed": args.seed,
            "points_per_neighbourhood": getattr(args, "points_per_neighbourhood", None),
            "refine": False if getattr(args, "no_refine", False) else None}


class Progress:
    """A rich progress display on stderr: the phase of the run, and for each
    phase that runs rounds a counter (rounds done / total, rounds per
    second, time left)."""

    def __init__(self, total: int = 8):
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress as RichProgress,
                                   SpinnerColumn, TextColumn, TimeElapsedColumn,
                                   TimeRemainingColumn)

        self._p = RichProgress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                               MofNCompleteColumn(), _RateColumn(), TimeElapsedColumn(),
                               TextColumn("eta"), TimeRemainingColumn(),
                               console=Console(stderr=True), transient=True)
        self._task = self._p.add_task("starting", total=total)
        self._rounds = None

    def __enter__(self):
        self._p.start()
        return self

    def __exit__(self, *exc):
        self._p.stop()

    def step(self, what: str) -> None:
        from ..io.text import markup
        self._close_rounds()
        self._p.update(self._task, description=markup(what), advance=1)

    def rounds(self, what: str, total: int):
        """Start a phase of ``total`` rounds; returns ``feed(done, total)``."""
        self.step(f"running the {what}")
        self._rounds = self._p.add_task(f"  {what}: rounds", total=total)
        task = self._rounds

        def feed(done: int, total_: int) -> None:
            self._p.update(task, completed=done, total=total_)

        return feed

    def _close_rounds(self) -> None:
        if self._rounds is not None:
            self._p.remove_task(self._rounds)
            self._rounds = None

    def done(self, what: str) -> None:
        from ..io.text import markup
        self._close_rounds()
        self._p.update(self._task, description=markup(what),
                       completed=self._p.tasks[0].total)


def _RateColumn():
    from rich.progress import ProgressColumn
    from rich.text import Text

    class RateColumn(ProgressColumn):
        """Rounds per second of a round counter (blank for the phase bar)."""

        def render(self, task):
            if not task.description.endswith("rounds") or not task.speed:
                return Text("")
            return Text(f"{task.speed:.1f}/s")

    return RateColumn()


def run(args) -> int:
    from ..compare import compare
    from ..io import preflight

    folder = run_folder(args)
    preflight(files=[args.json], dirs=[folder])   # before the run, not after it
    print_warnings([n for n in (sibling_note(args),) if n])
    drawer = figure_worker(args)
    try:
        with Progress() as progress:
            report = compare(args.program, args.scenario, progress=progress,
                             path=tuple(args.path), sets=tuple(args.sets), jobs=args.jobs,
                             **overrides(args))
        report.draw_in(drawer)      # drawn while the table, JSON and CSV are made
        return _report(args, report, folder)
    finally:
        if drawer is not None:
            drawer.close()


def figure_worker(args):
    """For figures of the report's own only (``--budget`` adds one drawn
    here): a process that imports matplotlib while this one sets up the run
    and draws the figures after it (``viz.worker``); else None (and with one
    process: ``--jobs 1``, ``PROTO_REF_JOBS=1``, one core). Forked once
    the compare modules are imported, so the child has them."""
    from ..compare.beside import jobs_wanted

    if (args.no_plots and not args.html) or args.budget or jobs_wanted(args.jobs) < 2:
        return None             # --jobs 1 (PROTO_REF_JOBS=1, one core): one process
    from ..viz import worker

    sys.stdout.flush()      # nothing buffered before the fork is written twice
    sys.stderr.flush()
    return worker.start()


def _report(args, report, folder) -> int:
    """Print the summary and write the report's files."""
    from rich.console import Console

    from ..io.text import printable

    report.player_rounds = args.player_rounds
    print_warnings(report.data.get("warnings", ()))
    console = Console()
    if args.budget:
        from . import budget as B

        # compare's --force is about the run's folder, not the budget's cells
        b = B.compute(args, cells_dir=Path(args.out) / f"{Path(args.program).stem}-budget-cells",
                      force=False)
        report.data["budget"] = b.to_json()
        report.figures["budget_waterfall"] = b.waterfall().figure
    console.print(report.summary_table())
    if args.budget:
        console.print(B.table(b))
    for line in report.settle_lines():
        console.print(line, style="dim", markup=False)
    for line in report.violation_lines():
        console.print(printable(line), style="yellow", markup=False)
    written = report.write(folder, json_path=args.json, plots=not args.no_plots,
                           html_page=args.html)
    print("wrote:", file=sys.stderr)
    for p in written:
        print(f"  {printable(p)}", file=sys.stderr)
    return 0
