"""Evaluating the medium in blocks of points changes nothing but speed."""

import numpy as np

from proto_ref import runtime
from proto_ref.language.loader import parse
from proto_ref.semantics import reference
from proto_ref.semantics.motion import Motion
from proto_ref.space.sensors import Environment

from .helpers import TinyMedium

SRC = """
(let ((d (distance-to (sense 1))))
  (tup d
       (if (< d 3) (rep c 0 (+ c 1)) (min-hood (nbr (mid))))
       (green (int-hood d))
       (mov (tup (* 0.1 (- 2 d)) 0))
       (fold-hood (fun (a b) (max a b)) (tup 0 0) (coord))))
"""


def _run(block_edges, monkeypatch):
    monkeypatch.setattr(runtime, "BLOCK_EDGES", block_edges)   # the rule lives there
    pts = np.random.default_rng(0).uniform(0, 8, (40, 2))
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1)
    tr = reference.run(parse(SRC), TinyMedium(pts, 2.5), rounds=8, environment=env,
                       motion=Motion())
    return tr


def _flat(v):
    return np.concatenate([_flat(x) for x in v]) if isinstance(v, tuple) else np.asarray(v)


def test_blocks_cover_the_points_in_order():
    indptr = np.arange(0, 101, 10)     # 10 points of 10 edges
    blocks = reference.blocks_of(indptr, block_edges=25)
    assert blocks[0][0] == 0 and blocks[-1][1] == 10 and len(blocks) > 1
    assert all(a[1] == b[0] for a, b in zip(blocks, blocks[1:]))
    assert reference.blocks_of(indptr, block_edges=1000) == [(0, 10)]


def test_blocked_run_equals_the_whole_run(monkeypatch):
    whole = _run(1 << 20, monkeypatch)
    blocked = _run(16, monkeypatch)
    assert blocked.info["blocks"] > 5 and whole.info["blocks"] == 1
    for a, b in zip(whole.rounds, blocked.rounds):
        assert np.array_equal(_flat(a.value), _flat(b.value))
        assert np.array_equal(a.positions, b.positions)
        assert np.array_equal(_flat(a.actuators["green"][0]), _flat(b.actuators["green"][0]))
