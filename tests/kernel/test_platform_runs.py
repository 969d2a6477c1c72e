"""Every bundled platform runs the paper's programs; same seed, same run."""

import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("proto_ref.vm.machine")
pytest.importorskip("proto_ref.compiler.api")

from proto_ref.kernel import engine  # noqa: E402
from proto_ref.language.loader import load  # noqa: E402
from proto_ref.platforms import BUNDLED  # noqa: E402

from .media import make_medium  # noqa: E402
from .test_adequacy import ARENA, EXAMPLES, environment, placement, _rows  # noqa: E402

FAST = ["distance-to", "dilate", "disperse", "flock"]
ALL = sorted(p.stem for p in Path(EXAMPLES).glob("*.proto"))
OTHERS = [p for p in BUNDLED if p != "ideal"]


def _finite(trace):
    return [np.isfinite(c) for c in _rows(trace.final.value)]


def _run(name, platform, seed=0, n=25, rounds=100):
    # range 1.2 over a 0.8 m grid: every device has links that work most of
    # the time even on mica2's distance-dependent radio
    medium = make_medium(placement("grid", n, seed), 1.2, ARENA)
    return engine.run(load(EXAMPLES / f"{name}.proto"), medium, rounds=rounds,
                      environment=environment(), rng=np.random.default_rng(seed),
                      platform=platform)


def _check(name):
    ideal = _finite(_run(name, "ideal"))
    for platform in OTHERS:
        tr = _run(name, platform)
        assert len(tr.rounds) == 100
        for a, b in zip(ideal, _finite(tr)):
            bad = np.flatnonzero(a & ~b)
            assert bad.size == 0, f"{name} on {platform}: devices {bad[:5]} not finite"


@pytest.mark.parametrize("name", FAST)
def test_paper_programs_run_on_every_platform(name):
    _check(name)


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("PROTO_REF_SLOW"), reason="set PROTO_REF_SLOW=1")
@pytest.mark.parametrize("name", [n for n in ALL if n not in FAST])
def test_every_paper_program_runs_on_every_platform(name):
    _check(name)


@pytest.mark.parametrize("platform", BUNDLED)
def test_same_seed_same_run(platform):
    a = _run("search-and-rescue", platform, seed=4, n=30, rounds=15)
    b = _run("search-and-rescue", platform, seed=4, n=30, rounds=15)
    assert len(a.rounds) == len(b.rounds)
    for ra, rb in zip(a.rounds, b.rounds):
        for ca, cb in zip(_rows(ra.value), _rows(rb.value)):
            assert np.array_equal(ca, cb, equal_nan=True)
        assert np.array_equal(ra.positions, rb.positions)
        assert ra.t == rb.t
    for key in ("messages", "packets", "receipts"):
        assert a.info[key] == b.info[key]
    c = _run("search-and-rescue", platform, seed=5, n=30, rounds=15)
    if platform != "ideal":  # another seed, another run (phases, noise, loss)
        assert any(not np.array_equal(x, y, equal_nan=True) for x, y in
                   zip(_rows(a.final.value), _rows(c.final.value))) or a.info != c.info
