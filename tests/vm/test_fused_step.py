"""The fused backends' per-round shortcuts (what a round no longer recomputes
or re-checks) give the interpreter's bits, and are taken (no round falls
back to the interpreter): a feedback outside every restriction, a uniform
local whose bits change between rounds (zeros of both signs), literals over
batches of changing size, muxes of plain columns, and hoods whose summaries
meet devices with no neighbour but themselves (or none at all)."""

from __future__ import annotations

import numpy as np
import pytest

from proto_ref.compiler.api import compile_program
from proto_ref.kernel import engine
from proto_ref.language.loader import parse
from proto_ref.runtime import Neighbourhood, RoundInput, previous_round_receiver
from proto_ref.vm.backends import available, make_machine

from .helpers import make_medium
from .test_backends import assert_identical, assert_same_runs

OTHERS = [b for b in available() if b != "interp"]


def _kernel_runs(text, platform, backend, rounds=6, n=40):
    """(trace, machine) of a seeded kernel run."""
    k = engine.build_kernel(parse(text), make_medium(n, 2), platform=platform,
                            rng=np.random.default_rng(3), backend=backend, record="all")
    return k.run(rounds), k.executor.machine


def _same_and_fused(text, platform, rounds=6, n=40):
    """Every backend's run is the interpreter's, and ran fused (no fallback)."""
    want, _ = _kernel_runs(text, platform, "interp", rounds, n)
    for backend in OTHERS:
        got, m = _kernel_runs(text, platform, backend, rounds, n)
        assert_same_runs(lambda: want, lambda: got)
        assert m.fallbacks == 0 and m.fused_rounds > 0, (backend, m.fallbacks)
    return m


@pytest.mark.parametrize("platform", ["ideal", "sim", "swarmbot"])
def test_feedback_at_top_and_under_restriction(platform):
    # a tuple state at the top (every device's first round, then none), and a
    # state inside a restriction whose domain changes with the round
    text = ("(let ((x (rep s (tup 0 1) (tup (+ (1st s) (dt)) (* -1 (2nd s))))) "
            "(y (if (< (mod (rep c 0 (+ c 1)) 2) 1) (rep t 0 (+ t 1)) -1))) "
            "(tup (1st x) (2nd x) y))")
    _same_and_fused(text, platform)


def test_uniform_local_with_zeros_of_both_signs_between_rounds():
    # z is one bit pattern at every device, and flips between 0.0 and -0.0
    # from round to round: an edge operation kept for one must not serve the other
    text = ("(let ((z (rep t 0 (* -1 t)))) (tup (min-hood (/ 1 (* (nbr-lag) z))) "
            "(max-hood+ (+ (* (nbr-lag) z) (dt))) (any-hood (< (* (nbr-range) 0) z))))")
    m = _same_and_fused(text, "ideal")
    if m.backend == "fused":
        assert m._uniform          # (the local did take the uniform path)


def test_uniform_values_changing_between_rounds():
    # (no nan into a summary here: numpy's maximum.reduceat and numba's fold
    # may give nans of different signs, a difference of the numba backend)
    text = ("(let ((u (rep t 0 (+ t 1))) (q (/ 0 0))) "
            "(tup (min-hood+ (+ (nbr-lag) u)) (max-hood (* (nbr-lag) u)) (min-hood (- u (nbr-lag))) "
            "(+ q u)))")
    _same_and_fused(text, "ideal")


@pytest.mark.parametrize("platform", ["sim", "swarmbot"])
def test_literals_over_batches_of_changing_size(platform):
    text = "(tup (elt (tup 1.5 (tup -0.0 2)) 1) (min-hood (+ (nbr-range) 0.25)) (+ (dt) -0.0 3))"
    # (60 devices: with 40, sim's batches are all 20 rows and nothing varies)
    _same_and_fused(text, platform, n=60)
    _, m = _kernel_runs(text, platform, "fused", n=60)   # the fused machine itself,
    sizes = {n for _k, n in m._literals}                 # whatever else is installed
    assert len(sizes) > 1      # batches of several sizes ...
    lits = {key: _leaves(v) for key, v in m._literals.items()}   # ... read views of a
    views = [(k, n) for (k, n), v in lits.items()                 # larger one
             if any(k2 == k and n2 > n and np.shares_memory(v[0], w[0])
                    for (k2, n2), w in lits.items())]
    assert not any(a.flags.writeable for v in lits.values() for a in v)
    # (sim's two groups come smaller first, so each size builds its base;
    # swarmbot's sizes go down as well as up)
    assert views if platform == "swarmbot" else len(views) == 0


def _leaves(v):
    """The arrays of a local value (an array or nested tuples of them)."""
    return [a for x in v for a in _leaves(x)] if isinstance(v, tuple) else [v]


def test_mux_of_plain_columns_zeros_and_nans():
    text = ("(let ((x (1st (coord))) (q (/ 0 0))) "
            "(tup (mux (< x 0.5) -0.0 0.0) (mux (* (- x 0.5) 0) 1 2) (mux q -0.0 q) "
            "(mux (< x 0.3) (tup 1 -0.0) (tup q 0.0))))")
    _same_and_fused(text, "ideal", rounds=2)


def _odd_hood() -> Neighbourhood:
    """Row 0: itself and row 1; row 1: itself only; row 2: no edge at all;
    row 3: rows 0 and 1 then itself (its self edge last)."""
    src = np.array([0, 0, 1, 3, 3, 3], dtype=np.int64)
    dst = np.array([0, 1, 1, 0, 1, 3], dtype=np.int64)
    indptr = np.array([0, 2, 3, 3, 6], dtype=np.int64)
    vec = np.array([[0.0, 0], [0.5, 0], [0, 0], [-0.25, 0], [0.25, 0], [0, 0]])
    lag = np.where(src == dst, 0.0, 1.0)
    return Neighbourhood(4, indptr, src, dst, vec, lag, np.ones(6))


@pytest.mark.parametrize("backend", OTHERS)
@pytest.mark.parametrize("text", [
    "(let ((x (rep t 1 (- t 0.5)))) (tup (max-hood+ (< (nbr x) 0.7)) (min-hood+ (< (nbr x) 0.7)) "
    "(min-hood+ (+ (nbr x) (nbr-range))) (max-hood (nbr x)) (all-hood (> (nbr-range) x))))",
    "(rep s (tup 0 1) (tup (+ (1st s) 1) (min-hood+ (+ (nbr (2nd s)) (nbr-range)))))",
])
def test_devices_alone_or_without_edges(backend, text):
    """A hand-made hood (rows with no neighbour but themselves, a row with no
    edge at all, a self edge last): three rounds, each machine fed its previous
    round's exports as a synchronous driver would, two devices starting again
    (a first round with state left) in the third."""
    script = compile_program(parse(text))
    hood = _odd_hood()
    machines = [make_machine(script, np.random.default_rng(0), backend=b)
                for b in ("interp", backend)]
    previous = [{}, {}]
    for r in range(3):
        outs = []
        for i, m in enumerate(machines):
            inp = RoundInput(t=float(r), dt=np.ones(4), hood=hood,
                             sensors=lambda name, args: np.zeros(4),
                             received=previous_round_receiver(previous[i], hood),
                             # (a device may start again with state left: its first round)
                             first=np.full(4, r == 0) | ((r == 2) & (np.arange(4) % 2 == 1)))
            outs.append(m.step(inp))
            previous[i] = outs[-1].exports
        assert_identical(outs[0].value, outs[1].value, f"round {r}")
    assert machines[1].fallbacks == 0


def test_a_drivers_self_edges_are_checked_not_trusted():
    from proto_ref.vm.backends.fused_rt import _self_edges_are

    is_self = np.array([True, False, False, True, False, True])
    good = np.array([0, 3, 5], dtype=np.int64)
    assert _self_edges_are(good, is_self)
    for bad in ([0, 3], [0, 3, 4], [3, 0, 5], [0, 3, 5, 5], [0, 3, 6], [-1, 3, 5]):
        assert not _self_edges_are(np.array(bad, dtype=np.int64), is_self), bad
    assert not _self_edges_are(good.astype(np.int32), is_self)
    assert not _self_edges_are(None, is_self)
    assert _self_edges_are(np.zeros(0, dtype=np.int64), np.zeros(3, dtype=bool))


def test_the_round_mask_is_a_fresh_writable_all_true_array():
    # (FusedMachine._prepare copies a kept all-true mask: each round's its own)
    import numpy as np
    from proto_ref.kernel.engine import build_kernel
    from proto_ref.language.loader import parse
    from proto_ref.semantics.medium import Medium

    pos = np.random.default_rng(1).uniform(0, 3, (30, 2))
    k = build_kernel(parse("(min-hood (nbr 1))"), Medium.from_points(pos, 1.0), platform="ideal",
                     backend="fused", rng=np.random.default_rng(1))
    m = k.executor.machine
    masks = []
    prepare = m._prepare

    def spy(inp):
        prepare(inp)
        masks.append(m.mask)
    m._prepare = spy
    k.run(3)
    assert len(masks) >= 3 and masks[0] is not masks[1]
    for mask in masks:
        assert mask.dtype == bool and mask.flags.writeable and mask.all()
        assert mask.shape == (30,)


def test_the_pair_mux_and_binary_arith_fast_paths_give_the_general_paths_bits():
    from types import SimpleNamespace

    from proto_ref.vm.backends import fused_rt as rt

    nan, rng = float("nan"), np.random.default_rng(3)
    cols = [np.array([0.0, -0.0, 1.0, nan, -1.0, np.inf]), rng.normal(size=6)]
    test = np.array([0.0, -0.0, nan, 2.0, 1.0, 0.0])
    a, b = (cols[0], cols[1]), (cols[1] * 2, -cols[0])

    def bits(v):
        return [x.view(np.int64).tolist() for x in v]

    def no_impl(*_):
        raise AssertionError("the fast path should answer")
    got = rt.mux(SimpleNamespace(), no_impl, test, a, b)
    assert type(got) is tuple and bits(got) == bits(rt._where(test != 0.0, a, b))
    for ufunc in (np.add, np.true_divide, np.maximum):
        want = ufunc(cols[0], cols[1])
        assert bits([rt.arith(ufunc, no_impl, None, *cols)]) == bits([want])
        out = np.empty(6)
        assert rt.arith(ufunc, no_impl, out, *cols) is out and bits([out]) == bits([want])
    # off the fast path (a uniform float, a column of another length): the table's
    assert rt.arith(np.add, lambda *v: "table", None, cols[0], 1.0) == "table"
    assert rt.arith(np.add, lambda *v: "table", None, cols[0], cols[0][:3]) == "table"
