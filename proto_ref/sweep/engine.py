"""Running a sweep: check it, skip what is done, run the rest, tabulate.

``run_sweep(spec, out)`` validates every cell's scenario in this process
first (a typo in an axis is one located error, not a grid of failed
cells), reads back the cells ``out`` already holds, runs the others on the
executor, files each record the moment it arrives, and rebuilds the
table. The table is in grid order and holds no timings, so it is the same
whichever executor ran it and in whatever order the cells finished.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from ..language.errors import ScenarioError
from .cells import Task, tasks as make_tasks
from .executors import Executor
from .spec import SweepSpec, load_sweep, split
from .store import Store, table_rows, write_table

TABLE_EVERY_S = 2.0     # rewrite results.csv at most this often while cells arrive


@dataclass
class SweepResult:
    """What a sweep produced: ``rows`` is the tidy table (list of dicts)."""

    spec: SweepSpec | None
    tasks: list
    rows: list
    computed: int = 0             # cells run this time
    cached: int = 0               # cells read back from the directory
    failed: list = field(default_factory=list)   # records with status "error"
    written: list = field(default_factory=list)  # table files
    out: Path | None = None
    store: Store | None = None                   # every cell's record, by id

    def rows_with_wall(self) -> list:
        """The table with each cell's seconds (``wall_s``), which results.csv
        leaves out so that it does not depend on the machine."""
        return table_rows(self.tasks, self.store, wall=True)

    @property
    def axes(self) -> list:
        return list(self.spec.axes) if self.spec else []


class _Quiet:
    def start(self, total: int, cached: int, where: str) -> None:
        pass

    def advance(self, record: dict) -> None:
        pass

    def close(self) -> None:
        pass


def check_cells(spec: SweepSpec, tasks: list[Task]) -> None:
    """Parse every distinct cell scenario; a static error names the sweep
    file's line of the axis or override that caused it."""
    from ..compare.scenario import load_scenario

    seen, platforms = set(), {}
    for t in tasks:
        key = repr(sorted((k, repr(v)) for k, v in t.values.items()))
        if key in seen:
            continue
        seen.add(key)
        try:
            sc = load_scenario(t.scenario)
            if t.platform is None:
                _check_platform(sc.platform, platforms)
        except ScenarioError as e:
            raise _locate(spec, t, e) from None


def _check_platform(name, seen: dict) -> None:
    """A platform name or file that does not load is the sweep file's
    mistake (an axis or the base), not a column of failed cells."""
    from ..language.errors import ProtoError
    from ..platforms import load_platform

    if not isinstance(name, str) or name in seen:
        return
    seen[name] = True
    try:
        load_platform(name)
    except ProtoError as e:
        raise ScenarioError(e.message, hint=e.hint, key="platform") from None


def _locate(spec: SweepSpec, task: Task, err: ScenarioError) -> ScenarioError:
    key = err.key or ""
    where = f" in cell {task.index} (" + ", ".join(
        f"{k} = {v!r}" for k, v in task.values.items()) + ")" if task.values else ""
    for name in task.values:
        if key == name or key.startswith(name + ".") or name.startswith(key + "."):
            return spec.error(f"{_bare(err.message)}{where}", ("axes", name), hint=err.hint)
    parts = split(key) if key else ()
    for n in range(len(parts), 0, -1):
        if spec.text and spec.span(("scenario", *parts[:n])).line:
            return spec.error(_bare(err.message), ("scenario", *parts[:n]), hint=err.hint)
    if spec.base_file:
        from ..compare.scenario import load_scenario

        load_scenario(spec.base_file)          # the base file's own located error
    return ScenarioError(f"{_bare(err.message)}{where}", span=spec.span(("scenario",)),
                         hint=err.hint, key=key or None)


def _bare(message: str) -> str:
    """A scenario message without its trailing (key '...'): the sweep names it."""
    i = message.rfind(" (key '")
    return message[:i] if i > 0 and message.endswith("')") else message


def run_tasks(tasks: list[Task], store: Store, executor: Executor, *, force=False,
              redo=False, progress=None) -> tuple[int, int, list]:
    """Run the tasks ``store`` lacks (all with ``force``, failed ones again
    with ``redo``); a task shared by several cells runs once.

    Returns (computed, cached, failed records)."""
    progress = progress or _Quiet()
    unique = {}
    for t in tasks:
        unique.setdefault(t.id, t)

    def needed(t):
        rec = store.get(t.id)
        return force or rec is None or (redo and rec["status"] != "ok")

    pending = [t for t in unique.values() if needed(t)]
    cached = len(unique) - len(pending)
    stream = executor.run(pending)        # workers start before the progress thread
    progress.start(len(pending), cached, executor.describe())
    computed = 0
    last = time.monotonic()
    try:
        for rec in stream:
            store.put(rec)
            computed += 1
            progress.advance(rec)
            if store.on_put and time.monotonic() - last > TABLE_EVERY_S:
                store.on_put()
                last = time.monotonic()
    finally:
        progress.close()
        close = getattr(stream, "close", None)
        if close is not None:
            close()                         # the pool's or the cluster's shutdown
    failed = [store.get(i) for i in unique if store.get(i) and store.get(i)["status"] != "ok"]
    return computed, cached, failed


def run_scenarios(program, cells, out=None, *, path=(), kind="compare", executor=None,
                  workers=None, scheduler=None, dask_local=None, force=False, redo=False,
                  progress=None) -> SweepResult:
    """A sweep over whole scenarios rather than axes: ``cells`` is a list of
    (values, scenario dict); ``values`` become the table's first columns.
    For studies whose settings move together in ways no single key says
    (a box whose size sets its count, rounds and source positions)."""
    from .cells import program_text

    text, file = program_text(str(program))
    tasks = [Task(i, dict(values), text, file, sc, kind, (), tuple(path))
             for i, (values, sc) in enumerate(cells)]
    ex = Executor.make(executor, workers=workers, scheduler=scheduler, dask_local=dask_local)
    store = Store(out)
    result = SweepResult(None, tasks, [], out=Path(out) if out is not None else None,
                         store=store)
    axes = list(tasks[0].values) if tasks else []
    try:
        result.computed, result.cached, result.failed = run_tasks(
            tasks, store, ex, force=force, redo=redo, progress=progress)
    finally:
        result.rows = table_rows(tasks, store)
        if store.out is not None:
            result.written = write_table(store.out, result.rows, axes)
    return result


def run_sweep(spec, out=None, *, executor=None, workers=None, scheduler=None,
              dask_local=None, force=False, redo=False, progress=None) -> SweepResult:
    """Run a sweep (see ``proto_ref.sweep``); ``out`` None keeps it in memory."""
    spec = load_sweep(spec)
    ex = Executor.make(executor, workers=workers, scheduler=scheduler, dask_local=dask_local)
    tasks = make_tasks(spec)
    check_cells(spec, tasks)
    store = Store(out)
    result = SweepResult(spec, tasks, [], out=Path(out) if out is not None else None,
                         store=store)

    def tabulate():
        result.rows = table_rows(tasks, store)
        if store.out is not None:
            result.written = write_table(store.out, result.rows, spec.axes)

    store.on_put = tabulate if store.out is not None else None
    try:
        result.computed, result.cached, result.failed = run_tasks(
            tasks, store, ex, force=force, redo=redo, progress=progress)
    finally:
        tabulate()             # also after an interruption: the table of what is done
    return result
