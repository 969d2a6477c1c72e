"""The kernel's own numbering of a large swarm (kernel/locality.py): rows in
space order change no record where auto chooses them, the records come out
in the user's numbering, and what names devices keeps the user's order."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from proto_ref.kernel import locality
from proto_ref.kernel.engine import build_kernel, run
from proto_ref.kernel.faults import Kill
from proto_ref.language.loader import parse
from proto_ref.platforms import load_platform
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment

# order-free programs: min, max, any, all summaries, measures, the device id
PLAIN = [
    "(distance-to (sense 1))",
    "(max-hood (nbr (mid)))",
    "(min-hood+ (+ (nbr (mid)) (nbr-range)))",
    "(rep x (mid) (max-hood (nbr x)))",
    "(any-hood (nbr (> (mid) 10)))",
    "(tup (all-hood (nbr (sense 1))) (min-hood (nbr-vec)) (coord))",
    "(if (sense 1) (mid) (- 0 (max-hood+ (nbr-lag))))",
    # sums and folds: a row's neighbours are kept in the user's order
    "(sum-hood (nbr (/ 1 (+ 1 (mid)))))",
    "(int-hood (nbr (* 0.1 (+ 1 (mid)))))",
    "(fold-hood* (fun (a b) (- (* a 0.5) b)) 0.3 (nbr (/ 1 (+ 3 (mid)))))",
    "(rep x 0.5 (/ (sum-hood (nbr (+ x (/ 1 (+ 2 (mid)))))) (+ 1 (sum-hood (nbr 1)))))",
]


def _env():
    return Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)


def _medium(n=200, dim=2, seed=3):
    rng = np.random.default_rng(seed)
    side = (n * np.pi / 15) ** (1 / dim) if dim == 2 else (n / 4.0) ** (1 / dim)
    return Medium.from_points(rng.uniform(0, side, (n, dim)), 1.0)


def _run(program, medium, order, rounds=6, platform="ideal", backend=None, **kw):
    return run(parse(program), medium, rounds=rounds, environment=_env(),
               rng=np.random.default_rng(7), platform=platform, order=order,
               backend=backend, **kw)


def _same_records(a, b) -> None:
    assert len(a.rounds) == len(b.rounds)
    for x, y in zip(a.rounds, b.rounds):
        assert x.t == y.t
        for u, v in zip(_leaves(x.value), _leaves(y.value)):
            assert u.tobytes() == v.tobytes()   # the same bits, not only close
        assert x.positions.tobytes() == y.positions.tobytes()
        np.testing.assert_array_equal(x.fired, y.fired)
        np.testing.assert_array_equal(x.alive, y.alive)


def _leaves(v):
    return [a for x in v for a in _leaves(x)] if isinstance(v, tuple) else [np.asarray(v)]


@pytest.mark.parametrize("program", PLAIN)
def test_space_order_changes_no_record_of_a_plain_program(program):
    medium = _medium()
    given_, ordered = _run(program, medium, "given"), _run(program, medium, "locality")
    assert given_.info["order"] == "given" and ordered.info["order"] == "locality"
    assert locality.plain_script(ordered.info["script"]) is None
    _same_records(given_, ordered)


@pytest.mark.parametrize("backend", ["interp", "fused", "numba"])
def test_every_backend_gives_the_same_records_in_space_order(backend):
    if backend == "numba":
        pytest.importorskip("numba", exc_type=ImportError)   # (a blocked or broken install: skipped)
    medium = _medium(n=300)
    _same_records(_run(PLAIN[0], medium, "given", backend=backend),
                  _run(PLAIN[0], medium, "locality", backend=backend))


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 120), dim=st.sampled_from([1, 2, 3]), seed=st.integers(0, 2**16),
       program=st.sampled_from(PLAIN), record=st.sampled_from(["all", "final"]),
       dup=st.booleans())
def test_space_order_is_invisible_on_any_swarm(n, dim, seed, program, record, dup):
    # (stacked devices, a swarm of one, a line, a volume)
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, max(1.0, (n / 4.0) ** (1 / dim)), (n, dim))
    if dup and n > 1:
        pos[n // 2:] = pos[: n - n // 2]
    medium = Medium.from_points(pos, 1.0)
    _same_records(_run(program, medium, "given", rounds=3, record=record),
                  _run(program, medium, "locality", rounds=3, record=record))


def test_records_and_mid_are_in_the_user_numbering():
    medium = _medium()
    tr = _run("(mid)", medium, "locality", rounds=2)
    np.testing.assert_array_equal(tr.final.value, np.arange(medium.positions.shape[0]))
    np.testing.assert_array_equal(tr.final.positions, medium.positions)
    k = tr.info["kernel"]
    assert not np.array_equal(k.ids, np.arange(k.n))        # the rows were renumbered
    np.testing.assert_array_equal(k.positions, medium.positions[k.ids])


def test_auto_renumbers_only_a_large_plain_run(monkeypatch):
    monkeypatch.setattr(locality, "LOCALITY_FROM", 100)
    medium = _medium()
    assert _run(PLAIN[0], medium, "auto", rounds=2).info["order"] == "locality"
    assert _run(PLAIN[0], _medium(n=50), "auto", rounds=2).info["order"] == "given"
    for program in ("(rnd 0 1)", "(mov (tup 1 0))", "(+ 1 (rndint 3))"):
        assert _run(program, medium, "auto", rounds=2).info["order"] == "given", program
    for platform in ("sim", "swarmbot", "mica2"):
        assert _run(PLAIN[0], medium, "auto", rounds=2, platform=platform).info["order"] == "given"
    assert _run(PLAIN[0], medium, "auto", rounds=2,
                faults=[Kill(0.5, devices=(3,))]).info["order"] == "given"
    assert _run(PLAIN[0], medium, "auto", rounds=2, watch=[4]).info["order"] == "given"


def test_auto_keeps_the_user_numbering_of_values_given_by_device(monkeypatch):
    monkeypatch.setattr(locality, "LOCALITY_FROM", 100)
    medium = _medium()
    env = Environment().set("temperature", np.arange(200.0))
    k = build_kernel(parse("(sense 'temperature)"), medium, environment=env,
                     platform="ideal", order="auto")
    assert k.ids is None
    assert "by device" in locality.plain_environment(env)


def test_locality_is_refused_where_the_inputs_name_devices():
    with pytest.raises(ValueError, match="faults"):
        _run(PLAIN[0], _medium(), "locality", faults=[Kill(0.5, devices=(3,))])
    with pytest.raises(ValueError, match="order must be one of"):
        _run(PLAIN[0], _medium(), "space")


def test_a_rows_links_stay_in_the_user_order_without_the_medium():
    # (a medium that hands over no edges: the kernel's own tree query, and
    # the self edge merged in by user id)
    from tests.kernel.media import DeviceMedium

    pos = np.random.default_rng(4).uniform(0, 5, (150, 2))
    program = PLAIN[-1]
    _same_records(_run(program, DeviceMedium(pos, 1.0), "given"),
                  _run(program, DeviceMedium(pos, 1.0), "locality"))


def test_a_moving_swarm_in_space_order_gives_the_same_values_closely():
    # (asked for: the graph after motion is queried anew and the weights are
    # a Voronoi decomposition of the points in the kernel's order)
    medium = _medium()
    program = "(mov (tup (* 0.01 (sin (mid))) 0.02))"
    a, b = _run(program, medium, "given"), _run(program, medium, "locality")
    np.testing.assert_allclose(a.final.positions, b.final.positions, rtol=0, atol=1e-12)


def test_z_order_is_a_stable_permutation_along_cells():
    pos = np.array([[3.5, 0.2], [0.1, 0.1], [0.2, 0.3], [1.5, 1.5], [0.9, 0.05]])
    ids = locality.z_order(pos, 1.0)
    assert sorted(ids) == list(range(5))
    # cells (0,0): rows 1, 2, 4 in the given order; then (1,1) before (3,0)
    np.testing.assert_array_equal(ids, [1, 2, 4, 3, 0])
    assert locality.z_order(np.zeros((0, 2)), 1.0).shape == (0,)
    np.testing.assert_array_equal(locality.inverse(ids)[ids], np.arange(5))


def test_only_deterministic_platforms_are_plain():
    assert locality.plain_platform(load_platform("ideal")) is None
    for name in ("sim", "mica2", "swarmbot", "topobo", "icreate"):
        assert locality.plain_platform(load_platform(name)) is not None, name


def test_a_mediums_edges_relabelled_are_the_edges_among_the_rows():
    from proto_ref.semantics.medium import build_edges

    pos = np.random.default_rng(2).uniform(0, 6, (400, 2))
    ids = locality.z_order(pos, 1.0)
    indptr, src, dst = locality.relabel_edges(*build_edges(pos, 1.0, None),
                                              locality.inverse(ids))
    want = build_edges(pos[ids], 1.0, None)
    np.testing.assert_array_equal(indptr, want[0])
    np.testing.assert_array_equal(src, want[1])
    # the same neighbours in each row, listed by the user's id
    assert (np.diff(ids[dst])[np.diff(src) == 0] > 0).all()
    by_row = np.lexsort((dst, src))
    np.testing.assert_array_equal(dst[by_row], want[2])
