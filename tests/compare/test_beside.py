"""The refined reference run beside the swarm (compare/beside.py): the same
report as one process, whatever happens to the child."""

import json
import os
import threading

import pytest

from proto_ref.compare import beside, runner
from proto_ref.compare.beside import Beside
from proto_ref.language.errors import ProtoError, ScenarioError

needs_fork = pytest.mark.skipif(not beside.can_fork(), reason="no fork here (or threads)")

SCENARIO = """\
name = "beside"
seed = 3
rounds = 14
[manifold]
kind = "box"
lo = [0.0, 0.0]
hi = [8.0, 8.0]
[devices]
count = 80
range = 2.0
[sensors.sense1]
region = { shape = "disk", center = [1.0, 1.0], radius = 1.0 }
[[perturbations]]
round = 7
kind = "move-source"
to = [7.0, 7.0]
[reference]
points_per_neighbourhood = 25
"""


def _same_part(rep):
    d = json.loads(json.dumps(rep.data, default=str))
    d.pop("timing")
    beside_flag = d["reference"].pop("refined_beside")
    return d, beside_flag


@needs_fork
def test_forked_refined_reference_gives_the_serial_report():
    here, flag_here = _same_part(runner.compare("(distance-to (sense 1))", SCENARIO, jobs=1))
    there, flag_there = _same_part(runner.compare("(distance-to (sense 1))", SCENARIO, jobs=2))
    assert (flag_here, flag_there) == (False, True)
    assert here == there


@needs_fork
def test_a_moving_refined_mesh_ends_where_the_serial_one_does():
    moving = SCENARIO.replace('name = "beside"', 'name = "beside"\nmotion = true')
    prog = "(mov (disperse))"
    runs = [runner.compare(prog, moving, jobs=j) for j in (1, 2)]
    here, there = (_same_part(r) for r in runs)
    assert here[0] == there[0] and there[1] is True


@needs_fork
def test_a_failing_child_is_rerun_here(monkeypatch):
    real = runner._refined_run

    def fails_in_child(*args):
        if beside.IN_CHILD:
            raise MemoryError("the child ran out")
        return real(*args)

    monkeypatch.setattr(runner, "_refined_run", fails_in_child)
    rep = runner.compare("(distance-to (sense 1))", SCENARIO, jobs=2)
    monkeypatch.setattr(runner, "_refined_run", real)
    want, _ = _same_part(runner.compare("(distance-to (sense 1))", SCENARIO, jobs=1))
    got, flag = _same_part(rep)
    assert flag is True and got == want


def _pid():
    return os.getpid()


def _raise_located():
    raise ScenarioError("expected a number", key="reference.points_per_neighbourhood")


def _unpicklable():
    return lambda: 0            # a result the pipe cannot carry


@needs_fork
def test_the_part_runs_in_a_child():
    b = Beside(_pid, jobs=2)
    assert b.forked and b.result() != os.getpid()


@needs_fork
def test_a_located_error_is_the_serial_one():
    b = Beside(_raise_located, jobs=2)
    assert b.forked
    with pytest.raises(ProtoError) as e:
        b.result()
    assert e.value.key == "reference.points_per_neighbourhood"


@needs_fork
def test_an_unpicklable_result_is_computed_here():
    b = Beside(_unpicklable, jobs=2)
    assert b.forked and b.result()() == 0


@needs_fork
def test_cancel_reaps_the_child():
    import time

    b = Beside(time.sleep, 30, jobs=2)
    pid = b._pid
    b.cancel()
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)


def test_one_job_or_small_work_stays_here():
    assert not Beside(_pid, jobs=1).forked
    assert not Beside(_pid, work=beside.MIN_WORK - 1).forked   # default jobs: too small
    assert Beside(_pid, jobs=1).result() == os.getpid()


def test_no_fork_beside_a_foreign_thread():
    stop = threading.Event()
    t = threading.Thread(target=stop.wait, daemon=True)
    t.start()
    try:
        assert not beside.can_fork()
        assert not Beside(_pid, jobs=2).forked
    finally:
        stop.set()
        t.join()


def test_jobs_from_the_environment(monkeypatch):
    monkeypatch.setenv("PROTO_REF_JOBS", "1")
    assert beside.jobs_wanted(None) == 1
    monkeypatch.setenv("PROTO_REF_JOBS", "lots")           # not a number: the cores
    assert beside.jobs_wanted(None) == beside.cores()
    assert beside.jobs_wanted(3) == 3


def test_cli_rejects_a_bad_jobs_count(capsys):
    from proto_ref.cli import main

    with pytest.raises(SystemExit) as e:
        main(["compare", "examples/distance-to.proto", "--jobs", "0"])
    assert e.value.code == 64         # the CLI's usage error (EX_USAGE)
    err = capsys.readouterr().err
    assert "--jobs" in err and "at least 1" in err and "Traceback" not in err
