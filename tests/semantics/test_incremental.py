"""Evaluating only the points whose inputs changed gives the same trace, bit
for bit, as evaluating every point every round (semantics/incremental.py)."""

import numpy as np
import pytest

from proto_ref import runtime
from proto_ref.language.loader import parse
from proto_ref.semantics import incremental, reference
from proto_ref.space.sensors import Environment

from .helpers import TinyMedium

# Each exercises a different input of a point's round: a source that moves
# (sensor readings change with time), restriction with feedback and nbr in
# the branches, tuples and lexicographic extrema, actuators, summaries of
# locals and weights, a measure's presence inside a branch.
PROGRAMS = {
    "distance-to": "(distance-to (sense 1))",
    "branches": """
        (let ((d (distance-to (sense 1))))
          (tup d
               (if (< d 3) (rep c 0 (+ c 1)) (min-hood (nbr (mid))))
               (if (> d 2) (max-hood+ (+ (nbr d) (nbr-range))) (sum-hood (nbr-lag)))
               (green (int-hood d))
               (min-hood (nbr (tup (floor d) (mid))))))""",
    "counter": "(rep c 0 (if (< c 5) (+ c (dt)) c))",
    "gossip": "(rep m (mid) (max m (max-hood (nbr m))))",
    "coord": "(tup (min-hood+ (nbr (1st (coord)))) (all-hood (nbr (sense 2))) (red (sense 1)))",
}


def _env(moves_at: int | None):
    env = Environment()
    if moves_at is None:
        env.set_region("sense", 1, lambda p: p[:, 0] < 1.5)
    else:
        env.set_region("sense", 1, incremental.pure(
            lambda p, t: (p[:, 0] < 1.5) if t < moves_at else (p[:, 0] > 6.5)))
    env.set_region("sense", 2, incremental.pure(lambda p, t: p[:, 1] < 4 + (t > 12)))
    return env


def _flat(v):
    return np.concatenate([_flat(x) for x in v]) if isinstance(v, tuple) else np.asarray(v)


def _bits(v):
    return _flat(v).astype(float).view(np.uint64)


def _trace(src, inc, *, moves_at=None, on_round=None, rounds=30):
    pts = np.random.default_rng(3).uniform(0, 8, (60, 2))
    return reference.run(parse(src), TinyMedium(pts, 2.0), rounds=rounds,
                         environment=_env(moves_at), rng=np.random.default_rng(0),
                         on_round=on_round, incremental=inc)


def _same(a, b):
    assert len(a.rounds) == len(b.rounds)
    for ra, rb in zip(a.rounds, b.rounds):
        assert np.array_equal(_bits(ra.value), _bits(rb.value))
        assert np.array_equal(ra.positions, rb.positions)
        assert ra.actuators.keys() == rb.actuators.keys()
        for k in ra.actuators:
            assert np.array_equal(_bits(ra.actuators[k][0]), _bits(rb.actuators[k][0]))
            assert np.array_equal(ra.actuators[k][1], rb.actuators[k][1])


@pytest.fixture
def partial(monkeypatch):
    """Counts the rounds that ran on part of the medium."""
    seen = {"rounds": 0, "points": 0}
    step = incremental.Incremental.step

    def counting(self, k, medium, hood, *rest):
        out = step(self, k, medium, hood, *rest)
        if out is not None:
            seen["rounds"] += 1
            seen["points"] += self.points_run - seen["points"]
        return out
    monkeypatch.setattr(incremental.Incremental, "step", counting)
    return seen


@pytest.mark.parametrize("name", sorted(PROGRAMS))
@pytest.mark.parametrize("moves_at", [None, 9])
def test_incremental_rounds_equal_whole_rounds(name, moves_at, partial):
    src = PROGRAMS[name]
    _same(_trace(src, False, moves_at=moves_at), _trace(src, True, moves_at=moves_at))
    # the path under test did run, and skipped points
    assert partial["rounds"] > 0 and partial["points"] < 60 * partial["rounds"]


def test_blocks_and_chunks(monkeypatch, partial):
    """A medium of many blocks, and dirty points in several chunks."""
    monkeypatch.setattr(runtime, "BLOCK_EDGES", 40)
    src = PROGRAMS["branches"]
    whole, inc = _trace(src, False, moves_at=9), _trace(src, True, moves_at=9)
    assert whole.info["blocks"] > 3
    _same(whole, inc)
    assert partial["rounds"] > 0


def test_a_moved_medium_runs_whole_then_resumes(partial):
    def shove(k, t, medium):
        return medium.positions + [0.5, 0.0] if k == 12 else None
    src = PROGRAMS["distance-to"]
    _same(_trace(src, False, on_round=shove), _trace(src, True, on_round=shove))
    assert partial["rounds"] > 0


def test_a_settled_run_evaluates_almost_nothing(partial):
    _same(_trace(PROGRAMS["gossip"], False), _trace(PROGRAMS["gossip"], True))
    assert partial["points"] < 60 * 10      # 28 partial rounds, mostly empty


def test_errors_are_those_of_the_whole_round():
    # elt past the end only once the counter reaches 3, in some points first
    src = "(let ((c (rep c 0 (+ c (if (< (mid) 20) 1 0.5))))) (elt (tup 1 2 3) (floor c)))"
    errs = []
    for inc in (False, True):
        with pytest.raises(Exception) as e:
            _trace(src, inc)
        errs.append((type(e.value), str(e.value)))
    assert errs[0] == errs[1]


@pytest.mark.parametrize("src", ["(rnd 0 1)", "(sin (mid))", "(vlen (coord))",
                                 "(fold-hood* (fun (a b) (+ a b)) 0 (nbr 1))"])
def test_programs_outside_the_exact_set_run_whole(src):
    assert not incremental.eligible(parse(src))
    assert incremental.eligible(parse(PROGRAMS["branches"]))


def test_sources_that_may_not_be_re_read_run_whole():
    """A callable of time may draw noise or count its calls: not re-read."""
    calls = []

    def counting(p, t):
        calls.append(t)
        return p[:, 0] < 1.5
    env = Environment().set_region("sense", 1, counting)
    assert not incremental.pure_environment(env)
    assert not incremental.eligible(parse(PROGRAMS["distance-to"]), environment=env)
    pts = np.random.default_rng(3).uniform(0, 8, (60, 2))
    reference.run(parse(PROGRAMS["distance-to"]), TinyMedium(pts, 2.0), rounds=12,
                  environment=env)
    assert len(calls) == 12                       # one reading a round, as ever
    assert incremental.pure_environment(Environment().set("sense", 1.0, 1))
    assert incremental.pure_environment(_env(9)) and incremental.pure_environment(None)

    class Mine(Environment):
        pass
    assert not incremental.pure_environment(Mine())
