"""The sweep engine on tiny scenarios: the grid, the table, resuming,
failing cells, and the same table from every executor."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from proto_ref.language.errors import ScenarioError
from proto_ref.sweep import load_sweep, run_sweep
from proto_ref.sweep.cells import grid, tasks
from proto_ref.sweep.store import read_csv

ROOT = Path(__file__).resolve().parents[2]
PROGRAM = str(ROOT / "examples" / "distance-to.proto")

SCENARIO = ROOT / "tests" / "sweep" / "tiny.toml"
TINY = f"""\
program = "{PROGRAM}"
scenario = "{SCENARIO}"
[axes]
"devices.neighbours" = [6, 12]
seed = [0, 1]
"""


def _csv(d):
    return (Path(d) / "results.csv").read_text()


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return run_sweep(TINY, out, executor="serial"), out


def test_axes_cross_by_default_and_zip_on_request():
    spec = load_sweep(TINY)
    assert grid(spec) == [{"devices.neighbours": 6, "seed": 0}, {"devices.neighbours": 6, "seed": 1},
                          {"devices.neighbours": 12, "seed": 0},
                          {"devices.neighbours": 12, "seed": 1}]
    zipped = load_sweep(TINY + "\n", zip_groups=[["devices.neighbours", "seed"]])
    assert grid(zipped) == [{"devices.neighbours": 6, "seed": 0},
                            {"devices.neighbours": 12, "seed": 1}]
    assert len(load_sweep(TINY.replace("[axes]", "zip = true\n[axes]")).zip_groups) == 1


def test_cells_set_the_scenario_keys_and_ids_follow_the_content():
    ts = tasks(load_sweep(TINY))
    assert ts[0].scenario["devices"] == {"count": 40, "neighbours": 6}
    assert ts[0].scenario["name"] == "tiny" and "is-light" not in ts[0].scenario["sensors"]
    assert [t.scenario["seed"] for t in ts] == [0, 1, 0, 1]
    assert len({t.id for t in ts}) == 4
    again = tasks(load_sweep(TINY))
    assert [t.id for t in ts] == [t.id for t in again]
    changed = tasks(load_sweep(TINY.replace(f'scenario = "{SCENARIO}"',
                                            f'[scenario]\nfile = "{SCENARIO}"\nrounds = 9')))
    assert [t.scenario["rounds"] for t in changed] == [9] * 4
    assert not {t.id for t in ts} & {t.id for t in changed}


def test_setting_a_devices_key_drops_the_one_that_follows():
    from proto_ref.sweep.spec import merge

    base = {"devices": {"count": 40, "neighbours": 6}}
    assert merge(base, {"devices": {"range": 2.0}}) == {"devices": {"neighbours": 6, "range": 2.0}}
    assert merge({"rounds": 3}, {"duration": 2.0}) == {"duration": 2.0}


@pytest.mark.parametrize("text, line, words", [
    (TINY.replace('seed = [0, 1]', 'seed = [0, "one"]'), 5, "expected"),
    (TINY.replace('"devices.neighbours"', '"devices.neighbors"'), 4, "unknown key"),
    (TINY.replace("[axes]", '[scenario]\nfile = "x.toml"\nzipp = true\n[axes]'), 0, "TOML"),
    (TINY.replace("[axes]", 'zip = 3\n[axes]'), 3, "expected true"),
    (TINY.replace("[axes]", 'zip = [["seed", "devices.neighbours"]]\n[axes]').replace(
        "[6, 12]", "[6, 12, 20]"), 3, "same number"),
    (TINY.replace("program", "programme"), 1, "unknown sweep key"),
], ids=["bad-value", "bad-key", "two-scenarios", "zip-type", "zip-lengths", "bad-top-key"])
def test_static_errors_name_the_sweep_file_line(tmp_path, text, line, words):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as e:
        run_sweep(str(f), tmp_path / "out", executor="serial")
    assert e.value.span.file == str(f)
    if line:
        assert e.value.span.line == line
    assert words in e.value.message
    assert not (tmp_path / "out" / "results.csv").exists()


def test_the_table_has_axis_columns_in_grid_order(serial):
    result, out = serial
    rows = read_csv(out / "results.csv")
    assert [(r["devices.neighbours"], r["seed"], r["cell"]) for r in rows] == [
        ("6", "0", "0"), ("6", "1", "1"), ("12", "0", "2"), ("12", "1", "3")]
    assert all(r["status"] == "ok" and r["output"] == "value" for r in rows)
    # the range follows the density at a fixed count
    assert float(rows[2]["range"]) > float(rows[0]["range"])
    assert result.computed == 4 and not result.failed
    assert len(list((out / "cells").glob("*.json"))) == 4


def test_a_finished_sweep_is_read_back_not_recomputed(serial, tmp_path):
    result, out = serial
    again = run_sweep(TINY, out, executor="serial")
    assert (again.computed, again.cached) == (0, 4)
    assert again.rows == result.rows


def test_an_interrupted_sweep_resumes_where_it_stopped(serial, tmp_path):
    class Stop:
        seen = 0

        def start(self, total, cached, where):
            pass

        def advance(self, record):
            Stop.seen += 1
            if Stop.seen == 2:
                raise KeyboardInterrupt

        def close(self):
            pass

    with pytest.raises(KeyboardInterrupt):
        run_sweep(TINY, tmp_path, executor="serial", progress=Stop())
    assert len(read_csv(tmp_path / "results.csv")) == 2     # the table of what was done
    resumed = run_sweep(TINY, tmp_path, executor="serial")
    assert (resumed.computed, resumed.cached) == (2, 2)
    assert _csv(tmp_path) == _csv(serial[1])


def test_a_failing_cell_is_recorded_and_the_sweep_goes_on(tmp_path):
    # a reference mesh over its memory limit fails when the cell runs
    text = TINY.replace('seed = [0, 1]', '"reference.memory_limit" = ["4 GiB", "1 kB"]')
    result = run_sweep(text, tmp_path, executor="serial")
    rows = read_csv(tmp_path / "results.csv")
    assert [r["status"] for r in rows] == ["ok", "error", "ok", "error"]
    assert "memory" in rows[1]["error"] and "reference.memory_limit" in rows[1]["error"]
    assert rows[1]["rms"] == "" and rows[0]["rms"] != ""
    assert len(result.failed) == 2
    # failed cells stay failed unless asked; --redo runs only them again
    again = run_sweep(text, tmp_path, executor="serial")
    assert again.computed == 0
    redo = run_sweep(text, tmp_path, executor="serial", redo=True)
    assert redo.computed == 2 and redo.cached == 2
    force = run_sweep(text, tmp_path, executor="serial", force=True)
    assert force.computed == 4


def test_the_process_pool_gives_the_serial_table(serial, tmp_path):
    run_sweep(TINY, tmp_path, executor="pool", workers=2)
    assert _csv(tmp_path) == _csv(serial[1])


def test_the_cli_writes_the_table_and_a_plot(serial, tmp_path):
    from proto_ref.cli import main

    f = tmp_path / "s.toml"
    f.write_text(TINY)
    out = tmp_path / "out"
    # the cells are the serial fixture's: copy them, so the CLI only reads back
    (out / "cells").mkdir(parents=True)
    for p in (serial[1] / "cells").iterdir():
        (out / "cells" / p.name).write_bytes(p.read_bytes())
    rc = main(["sweep", str(f), "-o", str(out), "--plot", "mean_relative_error:devices.neighbours"])
    assert rc == 0
    assert _csv(out) == _csv(serial[1])
    assert (out / "plot-mean_relative_error-vs-devices.neighbours.png").stat().st_size > 1000
    assert main(["sweep", str(f), "-o", str(out), "--plot", "nope:seed"]) == 65


def _start(args, env):
    return subprocess.Popen([sys.executable, "-m", *args], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def test_a_dask_scheduler_over_tcp_gives_the_serial_table(serial, tmp_path):
    """The Dask executor against a scheduler at a tcp:// address (an
    in-process cluster, one worker thread: cheap; the test below runs
    separate processes)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        result = run_sweep(TINY, tmp_path, scheduler=address)
    assert result.computed == 4 and not result.failed
    assert _csv(tmp_path) == _csv(serial[1])


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("PROTO_REF_SLOW"), reason="set PROTO_REF_SLOW=1 (~40 s)")
def test_a_dask_cluster_of_two_worker_processes_gives_the_serial_table(serial, tmp_path):
    pytest.importorskip("distributed")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get(
        "PYTHONPATH", "")])}
    sched_file = tmp_path / "scheduler.json"
    procs = [_start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                     "--no-dashboard", "--scheduler-file", str(sched_file)], env)]
    try:
        for _ in range(300):
            if sched_file.exists() and sched_file.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            procs.append(_start(["distributed.cli.dask_worker", address, "--nthreads", "1",
                                 "--nworkers", "1", "--no-nanny", "--no-dashboard",
                                 "--host", "127.0.0.1"], env))
        import distributed

        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
            assert len(client.scheduler_info()["workers"]) == 2
        result = run_sweep(TINY, tmp_path / "out", scheduler=address)
        assert result.computed == 4 and not result.failed
        assert _csv(tmp_path / "out") == _csv(serial[1])
        local = run_sweep(TINY, tmp_path / "local", dask_local=2)     # --dask-local 2
        assert _csv(tmp_path / "local") == _csv(serial[1]) and local.computed == 4
    finally:
        # the workers first: a worker whose scheduler is gone first retries
        # its goodbye for many seconds
        for group in (procs[1:], procs[:1]):
            for p in group:
                p.terminate()
            for p in group:
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:     # still closing: stop it
                    p.kill()
                    p.wait(timeout=20)


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(x) for x in text.split()]


def _gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ", 1)[1][0] in "ZX"
    except (OSError, IndexError):
        return True


def test_a_killed_sweep_stops_its_workers_and_resumes_without_recomputing(serial, tmp_path):
    """A real interruption: the CLI sweep on a pool is killed (SIGKILL, no
    chance to clean up) once its first cell is filed; its workers stop by
    themselves, and a rerun reads back every filed cell and completes the
    same table."""
    import signal

    f = tmp_path / "s.toml"
    f.write_text(TINY)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get(
        "PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-m", "proto_ref", "sweep", str(f), "-o", str(out),
                             "-j", "2", "--quiet"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not list((out / "cells").glob("*.json")) and time.monotonic() < deadline:
            time.sleep(0.02)
        workers = _children(proc.pid)
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=20) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
    deadline = time.monotonic() + 10           # the workers watch their parent each second
    while not all(_gone(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert all(_gone(w) for w in workers), "a killed sweep's pool workers kept running"
    filed = {p.name: p.stat().st_mtime_ns for p in (out / "cells").glob("*.json")}
    assert 1 <= len(filed) < 4
    resumed = run_sweep(f, out, executor="serial")
    assert (resumed.cached, resumed.computed) == (len(filed), 4 - len(filed))
    assert all((out / "cells" / n).stat().st_mtime_ns == t for n, t in filed.items())
    assert _csv(out) == _csv(serial[1])


def test_a_run_sweep_tabulates_the_swarm_alone(tmp_path):
    text = TINY.replace("[axes]", 'kind = "run"\n[axes]').replace("seed = [0, 1]", "seed = [3]")
    result = run_sweep(text, None, executor="serial")
    assert [r["kind"] for r in result.rows] == ["run", "run"]
    r = result.rows[0]
    assert r["devices"] == 40 and r["rounds"] == 8 and r["alive"] == 40
    assert 0 < r["finite_fraction"] <= 1 and r["value_min"] == 0.0   # sources read 0
    assert "rms" not in r


def test_parquet_beside_the_csv_when_pyarrow_is_there(serial, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    from proto_ref.sweep.store import write_table

    write_table(tmp_path, serial[0].rows, serial[0].axes)
    table = pq.read_table(tmp_path / "results.parquet").to_pylist()
    assert [r["seed"] for r in table] == [0, 1, 0, 1]


@pytest.mark.parametrize("kwargs, flag", [
    ({"workers": 0}, "--workers"), ({"workers": -1}, "--workers"),
    ({"dask_local": 0}, "--dask-local"), ({"dask_local": -2}, "--dask-local"),
    ({"dask_local": 2, "scheduler": "tcp://127.0.0.1:8786"}, "--dask-local"),
    ({"executor": "dask"}, "--executor"), ({"executor": "gpu"}, "--executor"),
])
def test_executor_flags_are_checked_before_anything_runs(tmp_path, kwargs, flag):
    from proto_ref.sweep.executors import ExecutorError

    with pytest.raises(ExecutorError) as e:
        run_sweep(TINY, tmp_path, **kwargs)
    assert e.value.span.file == flag
    assert not list(tmp_path.glob("cells/*.json"))


def test_the_progress_line_says_where_the_cells_run():
    from proto_ref.sweep.executors import Executor

    def said(*args, **kwargs):
        return Executor.make(*args, **kwargs).describe()

    assert said(workers=1) == "on a process pool of 1 worker"
    assert said(workers=3) == "on a process pool of 3 workers"
    assert said(dask_local=1) == "on a Dask LocalCluster of 1 worker"
    assert said(scheduler="tcp://127.0.0.1:8786") == "on the Dask cluster at tcp://127.0.0.1:8786"
    assert said("serial") == "serially, in this process"


def test_a_platform_that_does_not_load_is_the_sweep_files_error(tmp_path):
    text = TINY.replace('seed = [0, 1]', 'platform = ["sim", "no-such-platform"]')
    with pytest.raises(ScenarioError, match="unknown platform 'no-such-platform'") as e:
        run_sweep(text, tmp_path, executor="serial")
    assert e.value.key == "axes.platform" and e.value.span.line == TINY.splitlines().index(
        "seed = [0, 1]") + 1
    assert not list(tmp_path.glob("cells/*.json"))
