"""Kept topologies and blocked batches change no result (topology.py).

The kernel keeps each batch's edge structure between rounds and runs a
large batch in blocks of edges; both are performance structure only, so a
run must be bit-identical with the cache disabled and with the batch
unblocked, on every kind of neighbourhood (blackboard and tables) and
across the faults that invalidate the cache (motion, kill, add, displace).
"""

import numpy as np
import pytest

from proto_ref.kernel import topology
from proto_ref.kernel.engine import build_kernel
from proto_ref.kernel.faults import Add, Displace, Kill
from proto_ref.kernel.radio import pairs_among
from proto_ref.language.loader import parse
from proto_ref.semantics.reference import blocks_of
from proto_ref.space.sensors import Environment

from proto_ref.semantics.medium import Medium

PROGRAMS = ["(distance-to (sense 1))", "(mov (disperse))", "(sum-hood (nbr-lag))",
            "(max-hood (nbr (mid)))"]
FAULTS = (Kill(2.2, devices=(3, 4)), Displace(3.4, vector=(0.3, 0.0), devices=(5, 6, 7)),
          Add(4.1, positions=np.array([[1.0, 1.0], [2.0, 0.5]])))


def _run(program, platform, faults=(), rounds=7, n=60, seed=3):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 4, (n, 2))
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
    k = build_kernel(parse(program), Medium.from_points(pos, 1.0, weights="mit"), environment=env,
                     rng=np.random.default_rng(seed), platform=platform, faults=faults)
    tr = k.run(rounds)
    return [np.asarray(r.value, dtype=float) for r in tr.rounds], tr.final.positions, k.stats


def _same(a, b):
    va, pa, sa = a
    vb, pb, sb = b
    assert len(va) == len(vb)
    for x, y in zip(va, vb):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(pa, pb)
    assert sa == sb


@pytest.mark.parametrize("platform", ["ideal", "sim", "swarmbot", "mica2"])
@pytest.mark.parametrize("program", PROGRAMS)
def test_kept_topology_changes_nothing(monkeypatch, platform, program):
    kept = _run(program, platform, FAULTS)
    monkeypatch.setattr(topology.TopologyCache, "get",
                        lambda self, version, rows, build, tag=None, stale=None: build())
    _same(kept, _run(program, platform, FAULTS))


@pytest.mark.parametrize("platform", ["ideal", "sim", "swarmbot"])
@pytest.mark.parametrize("program", PROGRAMS)
def test_blocked_batches_change_nothing(monkeypatch, platform, program):
    whole = _run(program, platform, FAULTS)
    monkeypatch.setattr(topology.block_bounds, "__defaults__", (40,))   # many blocks
    _same(whole, _run(program, platform, FAULTS))


def test_blocks_are_the_references():
    """The same blocks as the reference's, so random primitives draw alike."""
    rng = np.random.default_rng(0)
    for n, size in [(1, 5), (10, 3), (500, 7), (3000, 40)]:
        indptr = np.concatenate([[0], np.cumsum(rng.integers(1, 30, n))])
        assert topology.block_bounds(indptr, size) == blocks_of(indptr, size)
    assert topology.BLOCK_EDGES == __import__("proto_ref.semantics.reference",
                                              fromlist=["x"]).BLOCK_EDGES


def _unseeded(kernel):
    kernel.graph._seed = None
    return kernel


@pytest.mark.parametrize("platform", ["ideal", "sim"])
@pytest.mark.parametrize("faults", [(), FAULTS], ids=["static", "faults"])
def test_medium_edges_stand_for_the_link_graph_only_while_exact(platform, faults):
    """The first round reads the medium's edges instead of building links
    (radio.CommGraph.seeded): the run is bit-identical to one that builds
    them, and the seed stops applying once a device moves or dies."""
    rng = np.random.default_rng(5)
    medium = Medium.from_points(rng.uniform(0, 4, (80, 2)), 1.0, weights="mit")

    def run(seed_it):
        k = build_kernel(parse("(distance-to (sense 1))"), medium, platform=platform,
                         rng=np.random.default_rng(1), faults=faults,
                         environment=Environment().set_region("sense", 1, lambda p: p[:, 0] < 1))
        k = k if seed_it else _unseeded(k)
        v = k.run(6).final.value
        return k, np.asarray(v, dtype=float)

    k, seeded = run(True)
    _k, built = run(False)
    assert np.array_equal(seeded, built, equal_nan=True)
    g = k.graph
    assert g._seed is not None
    alive = np.ones(medium.n, dtype=bool)
    ip, src, dst = g.seeded(medium.positions, alive)
    q, j = pairs_among(medium.positions, medium.radius)
    keep = src != dst
    assert np.array_equal(src[keep], q) and np.array_equal(dst[keep], j)
    moved = medium.positions.copy()
    moved[0, 0] += 1e-9
    assert g.seeded(moved, alive) is None
    alive[3] = False
    assert g.seeded(medium.positions, alive) is None


def test_no_seed_where_the_model_cuts_links():
    """Walls, wires and a probabilistic reach make links the medium's disk
    edges are not: those graphs are built as before."""
    from proto_ref.space.manifold import Manifold

    room = Manifold.from_spec({"kind": "box", "lo": [0, 0], "hi": [4, 4],
                               "obstacles": [{"kind": "box", "lo": [1.9, 0], "hi": [2.1, 4]}]})
    pos = np.random.default_rng(2).uniform(0.1, 3.9, (40, 2))
    every = np.ones(len(pos), dtype=bool)
    for platform, manifold in (("swarmbot", room), ("topobo", None), ("mica2", None)):
        medium = Medium.from_points(pos, 1.0, weights="mit", manifold=manifold)
        k = build_kernel(parse("(distance-to (sense 1))"), medium, platform=platform,
                         rng=np.random.default_rng(1))
        assert k.graph._seed is not None
        assert (k.graph.seeded(medium.positions, every) is None) == \
            (k.graph.comm.model != "unit-disk")


def test_a_medium_runs_topology_is_the_merged_one():
    """``Topology.of_csr`` / ``of_csr_rows`` (the medium's runs, self edges in
    place) equal ``Topology.build`` of the same links without them, for
    every device and for scattered, unsorted and empty batches."""
    rng = np.random.default_rng(4)
    medium = Medium.from_points(rng.uniform(0, 3, (70, 2)), 1.0, weights="mit")
    ip, src, dst = medium.indptr, medium.src, medium.dst
    keep = src != dst
    j_all, ip_all = dst[keep], ip - np.arange(len(ip))
    for rows in (np.arange(70), np.sort(rng.choice(70, 25, replace=False)),
                 rng.permutation(70)[:9], np.zeros(0, dtype=np.int64)):
        lens = ip_all[rows + 1] - ip_all[rows]
        indptr = np.zeros(len(rows) + 1, dtype=np.int64)
        np.cumsum(lens, out=indptr[1:])
        j = np.concatenate([j_all[ip_all[r]:ip_all[r + 1]] for r in rows] + [j_all[:0]])
        want = topology.Topology.build(rows, indptr, j)
        make = topology.Topology.of_csr if len(rows) == 70 and (rows == np.arange(70)).all() \
            else topology.Topology.of_csr_rows
        got = make(rows, ip, src, dst)
        for name in ("rows", "indptr", "src", "dst", "is_self", "self_idx", "where", "nbr", "obs"):
            a, b = getattr(want, name), getattr(got, name)
            assert a.dtype == b.dtype and np.array_equal(a, b), name
