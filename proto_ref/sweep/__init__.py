"""Sweeps: many comparisons over a grid of scenario settings, as one table.

``proto_ref.sweep(SWEEP, out=DIR)`` (``proto-ref sweep SWEEP.toml -o DIR``
on the command line) runs one ``compare`` (or swarm-only ``run``) per cell
of a grid of scenario keys and gathers their headline figures in a tidy
table, ``DIR/results.csv``. Cells run serially, on a local process pool
(the default) or on a Dask cluster; each is written as it finishes, so a
rerun resumes. ``budget`` splits a scenario's error into its sources the
same way (``proto_ref.sweep.error_budget``).

* ``spec`` — the sweep file (program, base scenario, axes, zip);
* ``cells`` — the grid as self-contained tasks with content ids;
* ``work`` — what a worker does with one task;
* ``executors`` — serial, process pool, Dask;
* ``store`` — the cell files and the table;
* ``engine`` — checking, resuming, running, tabulating;
* ``plot`` — a metric against an axis with its spread over seeds.
"""

import sys as _sys
import types as _types

from .engine import SweepResult, run_sweep
from .spec import SweepSpec, load_sweep

__all__ = ["sweep", "run_sweep", "load_sweep", "SweepSpec", "SweepResult", "budget"]


def sweep(spec, out=None, *, executor=None, workers=None, scheduler=None, dask_local=None,
          force=False, redo=False, progress=None, **changes) -> SweepResult:
    """Run a sweep and return its table.

    Args:
        spec: a sweep file path, its TOML text, a dict of the same keys, or a
            ``SweepSpec``.
        out: the directory for the cells and ``results.csv`` (None: in
            memory only, nothing resumes).
        executor: "serial", "pool" (default) or "dask".
        workers: pool size (default one per core).
        scheduler: a Dask scheduler address (``tcp://host:8786``).
        dask_local: start a Dask ``LocalCluster`` of this many workers.
        force: recompute every cell; redo: recompute the failed ones.
        **changes: fields of the spec to replace (``axes=``, ``kind=`` ...).

    Returns:
        A ``SweepResult``: ``rows`` (one dict per cell and output, the axis
        values as keys), ``computed``, ``cached``, ``failed``.
    """
    if changes:
        spec = load_sweep(spec, **changes)
    return run_sweep(spec, out, executor=executor, workers=workers, scheduler=scheduler,
                     dask_local=dask_local, force=force, redo=redo, progress=progress)


def budget(*args, **kwargs):
    """The error budget (see ``proto_ref.sweep.error_budget.budget``)."""
    from .error_budget import budget as _budget

    return _budget(*args, **kwargs)


class _CallableModule(_types.ModuleType):
    """``proto_ref.sweep(...)`` runs a sweep even once this package (which
    shadows the function as an attribute of ``proto_ref``) is imported."""

    def __call__(self, *args, **kwargs):
        return sweep(*args, **kwargs)


_sys.modules[__name__].__class__ = _CallableModule
