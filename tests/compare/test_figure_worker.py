"""The figures drawn in a forked worker (``viz.worker``) are the figures drawn
in the process itself, byte for byte; without a worker, or when it fails,
the report draws them itself."""

import os
import signal
import sys
import warnings

import pytest

from proto_ref.compare import compare
from proto_ref.compare.report import Report
from proto_ref.viz import worker

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux") or len(os.sched_getaffinity(0)) < 2,
    reason="the worker forks on Linux with two cores or more only")


@pytest.fixture(autouse=True)
def _switched_on(monkeypatch):
    monkeypatch.delenv(worker.ENV, raising=False)
    monkeypatch.delenv("PROTO_REF_JOBS", raising=False)


@pytest.fixture
def synthetic(fake_paths):
    return compare("(sense 1)", fake_paths)


def _fresh(rep):
    return Report(data=rep.data, arrays=rep.arrays, runs=rep.runs)


def _gone(pid):
    try:
        os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        return True
    return False


def test_the_worker_draws_the_same_bytes(synthetic):
    with worker.start() as w:
        synthetic.draw_in(w)
        drawn = synthetic._drawn_elsewhere()
    assert drawn is not None and set(drawn) >= {"error_over_time", "value_side_by_side"}
    assert drawn == _fresh(synthetic).png_figures()


def test_write_with_a_worker_writes_the_same_files(tmp_path, synthetic):
    here = _fresh(synthetic)
    here.write(tmp_path / "here", html_page=True, devices=False)
    w = worker.start()
    try:
        synthetic.draw_in(w)
        synthetic.write(tmp_path / "there", html_page=True, devices=False)
        assert w._heard                  # the worker's PNGs were the ones written
    finally:
        w.close()
    names = sorted(p.name for p in (tmp_path / "here").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "there").iterdir())
    assert any(n.endswith(".png") for n in names)
    for n in names:
        assert (tmp_path / "here" / n).read_bytes() == (tmp_path / "there" / n).read_bytes()


def test_a_dead_worker_leaves_the_drawing_to_the_report(tmp_path, synthetic):
    w = worker.start()
    os.kill(w.pid, signal.SIGKILL)
    os.waitpid(w.pid, 0)
    w.pid = None
    try:
        synthetic.draw_in(w)
        written = synthetic.write(tmp_path / "out", devices=False)
    finally:
        w.close()
    pngs = sorted(p.name for p in written if p.suffix == ".png")
    assert pngs and all((tmp_path / "out" / n).stat().st_size > 0 for n in pngs)


def test_an_unused_worker_is_ended_and_reaped():
    w = worker.start()
    pid = w.pid
    w.close()
    assert _gone(pid)


def test_a_figure_added_here_after_the_hand_over_is_drawn_here(tmp_path, synthetic):
    w = worker.start()
    try:
        synthetic.draw_in(w)
        figs = synthetic.figures                      # made here now
        written = synthetic.write(tmp_path / "out", devices=False)
    finally:
        w.close()
    assert {p.name for p in written if p.suffix == ".png"} == \
        {f"program-{n}.png" for n in figs}


def test_the_workers_warnings_reach_the_parent(synthetic, monkeypatch):
    from proto_ref.viz import figures as F

    real = F.error_over_time

    def warns(*a, **k):
        warnings.warn("drawn in the child", UserWarning)
        return real(*a, **k)

    monkeypatch.setattr(F, "error_over_time", warns)      # before the fork: the child has it
    w = worker.start()
    try:
        synthetic.draw_in(w)
        with pytest.warns(UserWarning, match="drawn in the child"):
            assert synthetic._drawn_elsewhere() is not None
    finally:
        w.close()


def test_switched_off_by_the_environment(monkeypatch):
    assert worker.wanted()
    monkeypatch.setenv(worker.ENV, "0")
    assert worker.start() is None
    monkeypatch.setenv(worker.ENV, "1")
    monkeypatch.setenv("PROTO_REF_JOBS", "1")
    assert worker.start() is None


def test_the_cli_draws_in_a_worker_and_writes_what_it_draws_without(tmp_path, fake_paths,
                                                                     monkeypatch, capsys):
    import json

    from proto_ref.cli import main

    sc = tmp_path / "s.toml"
    sc.write_text(fake_paths)
    prog = tmp_path / "p.proto"
    prog.write_text("(sense 1)\n")
    started = []
    real_start = worker.start

    def spy():
        w = real_start()
        started.append(w)
        return w

    monkeypatch.setattr(worker, "start", spy)
    runs = {}
    for on in ("1", "0"):
        monkeypatch.setenv(worker.ENV, on)
        out = tmp_path / f"out{on}"
        assert main(["compare", str(prog), "--scenario", str(sc), "-o", str(out),
                     "--html"]) == 0
        runs[on] = out / "p-s"
    assert started[0] is not None and started[0]._heard and started[0].pid is None
    assert started[1] is None
    names = sorted(p.name for p in runs["1"].iterdir())
    assert names == sorted(p.name for p in runs["0"].iterdir())
    assert sum(n.endswith(".png") for n in names) >= 2
    for n in names:
        a, b = (runs["1"] / n).read_bytes(), (runs["0"] / n).read_bytes()
        if n.endswith(".json"):
            a, b = (json.loads(x) for x in (a, b))
            a.pop("timing"), b.pop("timing")
        assert a == b, n
    assert "Traceback" not in capsys.readouterr().err


def test_no_worker_for_no_figures_or_a_budget(tmp_path):
    from argparse import Namespace

    from proto_ref.cli.compare import figure_worker

    assert figure_worker(Namespace(no_plots=True, html=False, budget=False, jobs=None)) is None
    assert figure_worker(Namespace(no_plots=False, html=False, budget=True, jobs=None)) is None
    assert figure_worker(Namespace(no_plots=False, html=False, budget=False, jobs=1)) is None
    w = figure_worker(Namespace(no_plots=True, html=True, budget=False, jobs=2))
    assert w is not None
    w.close()


def test_the_worker_dies_with_its_parent(tmp_path):
    import subprocess
    import time

    code = ("import os, sys\n"
            "from proto_ref.viz import worker\n"
            "w = worker.start()\n"
            "print(w.pid, flush=True)\n"
            "os._exit(0)\n")             # killed-like: no close, no reaping
    env = dict(os.environ)
    env.pop(worker.ENV, None)
    env.pop("PROTO_REF_JOBS", None)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=60, check=True).stdout
    pid = int(out.split()[0])
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    raise AssertionError(f"worker {pid} outlived its parent")
