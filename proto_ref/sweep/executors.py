"""Where cells run: in this process, on a local process pool, or on Dask.

Each executor takes tasks and yields their records as they finish, in
whatever order; the caller files them by cell id, so the table does not
depend on the order. The pool is the default (one worker per core);
Dask (``--scheduler tcp://host:port`` for a running cluster, or
``--dask-local N`` for a ``LocalCluster`` of N worker processes) is the
optional extra ``proto-ref[dask]``.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass

from ..io.process import process_alive
from ..language.errors import ProtoError, Span
from .work import run_task

EXECUTORS = ("serial", "pool", "dask")


class ExecutorError(ProtoError):
    """An executor that cannot start (no dask, no scheduler at the address);
    located at the command-line flag that asked for it."""

    def __init__(self, message, flag="--executor", hint=None):
        super().__init__(message, span=Span(flag), hint=hint)


@dataclass
class Executor:
    """How to run cells: ``kind`` is serial, pool or dask."""

    kind: str = "pool"
    workers: int | None = None        # pool size (default: one per core)
    scheduler: str | None = None      # dask: a running scheduler's address
    dask_local: int | None = None     # dask: start a LocalCluster of this many workers

    @classmethod
    def make(cls, executor=None, *, workers=None, scheduler=None, dask_local=None):
        if isinstance(executor, Executor):
            return executor
        for value, flag in ((workers, "--workers"), (dask_local, "--dask-local")):
            if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                      or value < 1):
                raise ExecutorError("expected a whole number of workers of at least "
                                    f"1, got {value!r}", flag)
        if scheduler is not None and dask_local is not None:
            raise ExecutorError("give --scheduler (a running cluster) or --dask-local (start "
                                "one), not both", "--dask-local")
        kind = executor or ("dask" if scheduler or dask_local else "pool")
        if kind not in EXECUTORS:
            raise ExecutorError(f"unknown executor '{kind}'", "--executor",
                                hint="one of: " + ", ".join(EXECUTORS))
        if kind == "dask" and not (scheduler or dask_local):
            raise ExecutorError("the dask executor needs a scheduler address or a local "
                                "cluster size", hint="--scheduler tcp://host:8786 or "
                                "--dask-local 4")
        return cls(kind, workers, scheduler, dask_local)

    def describe(self) -> str:
        """Where the cells run, as the end of "running 20 cells ..."."""
        if self.kind == "pool":
            n = self.workers or _cores()
            return f"on a process pool of {n} worker{'s' if n != 1 else ''}"
        if self.kind == "dask":
            n = self.dask_local
            return f"on the Dask cluster at {self.scheduler}" if self.scheduler else \
                f"on a Dask LocalCluster of {n} worker{'s' if n != 1 else ''}"
        return "serially, in this process"

    def run(self, tasks):
        """Yield each task's record as it finishes."""
        if not tasks:
            return iter(())
        if self.kind == "serial" or (self.kind == "pool" and len(tasks) == 1):
            return (run_task(t) for t in tasks)
        if self.kind == "pool":
            return _pool(tasks, self.workers or _cores())
        return _dask(tasks, self.scheduler, self.dask_local)


def _cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def _failed(task, err: BaseException) -> dict:
    """A cell whose worker failed (died, or could not unpickle the task)."""
    return {"id": task.id, "index": task.index, "values": task.values, "status": "error",
            "rows": [], "error": f"worker failed: {type(err).__name__}: {err}", "wall_s": 0.0}


def _pool(tasks, workers: int):
    """Start the pool and submit every task now (before any progress thread
    runs), then yield records as they finish."""
    import multiprocessing as mp
    import threading
    from concurrent.futures import ProcessPoolExecutor

    # fork is cheap (the workers inherit the imported modules) but unsafe
    # once other threads run; then forkserver starts workers from a clean one
    method = "fork" if threading.active_count() == 1 and \
        "fork" in mp.get_all_start_methods() else "forkserver"
    pool = ProcessPoolExecutor(max_workers=min(workers, len(tasks)),
                               mp_context=mp.get_context(method),
                               initializer=watch_parent, initargs=(os.getpid(),))
    futures = {pool.submit(run_task, t): t for t in tasks}
    return _drain(pool, futures)


PARENT_CHECK_S = 1.0


def watch_parent(sweep: int) -> None:
    """In a pool worker: exit once the sweep's process (pid ``sweep``) is
    gone. A killed sweep (SIGKILL, a lost terminal) would otherwise leave
    its workers computing cells nobody files (a rerun resumes without
    them). Under fork the worker is reparented; under forkserver its parent
    is the server, which outlives the sweep, so the sweep itself is watched."""
    import signal
    import threading
    import time

    # a forked worker inherits the sweep's SIGTERM handler: a worker stopped
    # by the pool simply ends
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    parent = os.getppid()

    def watch():
        while os.getppid() == parent and process_alive(sweep):
            time.sleep(PARENT_CHECK_S)
        os._exit(1)

    threading.Thread(target=watch, name="proto-ref-parent-watch", daemon=True).start()


def _drain(pool, futures):
    from concurrent.futures import as_completed

    try:
        for fut in as_completed(futures):
            try:
                yield fut.result()
            except Exception as e:       # noqa: BLE001 — a broken worker is the cell's error
                yield _failed(futures[fut], e)
    except BaseException:
        # stopped before the end (Ctrl-C, kill): the running cells' work is
        # lost anyway, so stop their workers now rather than wait for them
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise ExecutorError("the Dask executor needs dask[distributed], which is not "
                            "installed", "--scheduler", hint="pip install 'proto-ref[dask]'") from None
    return distributed


def _dask(tasks, scheduler, dask_local):
    """Connect (or start a LocalCluster) and submit now; yield as they finish."""
    distributed = _import_distributed()
    cluster = None
    try:
        if scheduler:
            try:
                client = distributed.Client(scheduler, timeout=10)
            except (OSError, TimeoutError) as e:
                raise ExecutorError(f"cannot reach the Dask scheduler at {scheduler}: {e}",
                                    "--scheduler", hint="start one with: dask scheduler; dask worker "
                                    "<address>") from None
        else:
            cluster = _local_cluster(distributed, int(dask_local))
            client = distributed.Client(cluster)
    except ValueError as e:
        raise ExecutorError(f"bad Dask scheduler address '{scheduler}': {e}",
                            "--scheduler") from None
    # keys name the cell (its content hash): the dashboard shows which cell runs
    futures = {client.submit(run_task, t, key=f"proto-ref-cell-{t.id}-{t.index}",
                             pure=False): t for t in tasks}
    return _dask_drain(distributed, client, cluster, futures)


def _local_cluster(distributed, n: int):
    try:
        return distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                        host="127.0.0.1", dashboard_address=None,
                                        silence_logs=logging.ERROR)
    except (RuntimeError, OSError) as e:
        raise ExecutorError(f"cannot start a Dask LocalCluster of {n} workers: {e}",
                            "--dask-local", hint="from a Python script, run the sweep under "
                            "if __name__ == '__main__': (Dask's workers re-import the "
                            "script)") from None


def _dask_drain(distributed, client, cluster, futures):
    try:
        for fut in distributed.as_completed(list(futures)):
            try:
                yield fut.result()
            except Exception as e:       # noqa: BLE001
                yield _failed(futures[fut], e)
    finally:
        for fut in futures:
            fut.cancel()
        client.close()
        if cluster is not None:
            cluster.close()
