"""Same seed, bit-identical trace; another seed, another trace."""

import numpy as np

from .helpers import trace

SRC = "(rep x 0 (+ x (rnd 0 1) (min-hood (nbr (rnd 0 1)))))"


def _run(seed):
    tr = trace(SRC, rounds=5, rng=np.random.default_rng(seed))
    return np.stack([r.value for r in tr.rounds])


def test_same_seed_same_trace():
    assert np.array_equal(_run(3), _run(3))


def test_other_seed_other_trace():
    assert not np.array_equal(_run(3), _run(4))


def test_same_seed_same_trace_when_blocked(monkeypatch):
    from proto_ref.language.loader import parse
    from proto_ref import runtime
    from proto_ref.semantics import reference
    from proto_ref.semantics.mesh import fine_mesh
    from proto_ref.space.manifold import Box

    monkeypatch.setattr(runtime, "BLOCK_EDGES", 500)   # the blocking rule lives there
    mesh = fine_mesh(Box([0.0, 0.0], [20.0, 20.0]), 4.0, points_per_neighbourhood=30,
                     rng=np.random.default_rng(0))

    def once():
        tr = reference.run(parse(SRC), mesh, rounds=4, rng=np.random.default_rng(9))
        assert tr.info["blocks"] > 1
        return np.stack([r.value for r in tr.rounds])

    assert np.array_equal(once(), once())
