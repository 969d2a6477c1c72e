"""VM backends: every backend computes exactly what the interpreter computes.

Bit-identical values, exports and actuators every round, on the ideal shim
and through the kernel (asynchronous batches, lossy tables), the same
located error where the interpreter raises one, and a script the fused
translation does not cover runs unchanged on the interpreter.
"""

from __future__ import annotations

import numpy as np
import pytest

from proto_ref.compiler.api import compile_program
from proto_ref.language.errors import ProtoError, ScenarioError
from proto_ref.language.loader import parse
from proto_ref.vm import ideal
from proto_ref.vm.backends import BACKENDS, available, have_numba, make_machine
from proto_ref.vm.backends.fused import FusedMachine
from proto_ref.vm.machine import Machine

from .helpers import make_medium
from .library_calls import CALLS

OTHERS = [b for b in available() if b != "interp"]
needs_numba = pytest.mark.skipif(not have_numba(), reason="numba not installed "
                                 "(a dependency; this install lacks it)")


def _leaves(v):
    if isinstance(v, tuple):
        return [x for e in v for x in _leaves(e)]
    return [np.asarray(v, dtype=float)]


def assert_identical(a, b, what=""):
    la, lb = _leaves(a), _leaves(b)
    assert len(la) == len(lb), what
    for x, y in zip(la, lb):
        assert x.shape == y.shape, what
        # bit for bit: same bits, nan included (-0.0 is not 0.0 here)
        assert np.array_equal(x.view(np.int64) if x.dtype == float else x,
                              y.view(np.int64) if y.dtype == float else y), what


def _ideal(text, backend, n=40, seed=1, rounds=6):
    medium = make_medium(n, seed)
    return ideal.run(parse(text), medium, rounds=rounds, rng=np.random.default_rng(seed),
                     backend=backend)


def _outcome(fn):
    try:
        return fn(), None
    except ProtoError as e:
        return None, e


def assert_same_runs(run_a, run_b):
    ta, ea = _outcome(run_a)
    tb, eb = _outcome(run_b)
    if ea is not None or eb is not None:
        assert type(ea) is type(eb), (ea, eb)
        assert ea.message == eb.message and ea.span == eb.span
        return
    assert len(ta.rounds) == len(tb.rounds)
    for k, (ra, rb) in enumerate(zip(ta.rounds, tb.rounds)):
        assert_identical(ra.value, rb.value, f"round {k}")
        assert set(ra.actuators) == set(rb.actuators)
        for name in ra.actuators:
            assert_identical(ra.actuators[name][0], rb.actuators[name][0], name)
            assert np.array_equal(ra.actuators[name][1], rb.actuators[name][1])


def test_backend_names():
    assert set(available()) <= set(BACKENDS) and "interp" in available()
    with pytest.raises(ScenarioError, match="unknown VM backend"):
        make_machine(compile_program(parse("1")), backend="gpu")


def test_numba_backend_needs_numba(monkeypatch):
    # (numba is a dependency, so this install may have it: its absence, as on
    # a platform without numba's wheel, is simulated)
    from proto_ref.vm.backends import jit

    monkeypatch.setattr(jit, "HAVE_NUMBA", False)
    with pytest.raises(ScenarioError, match="needs numba.*pip install numba"):
        make_machine(compile_program(parse("(min-hood (nbr 1))")), backend="numba")


@needs_numba
def test_numba_kernels_are_used():
    from proto_ref.vm.backends.jit import JitMachine

    script = compile_program(parse("(distance-to (< (vlen (coord)) 0.25))"))
    m = JitMachine(script)
    # (its two summaries: one group kernel, jit._group_source)
    assert m.covered and m.fused_source.count("rt_jit_ready") == 1
    tr = ideal.run(None, make_medium(60, 3), rounds=6, script=script, backend="numba")
    ref = ideal.run(None, make_medium(60, 3), rounds=6, script=script, backend="interp")
    assert tr.info["machine"].fallbacks == 0
    for a, b in zip(tr.rounds, ref.rounds):
        assert_identical(a.value, b.value)


def _kernel_patterns(machine) -> list:
    """Per compiled summary region, the validity patterns it has kernels for
    (a group kernel's: each of its regions' part of its patterns)."""
    from proto_ref.vm.backends.jit import _Lazy, _LazyGroup

    out = []
    for o in machine._fn.__globals__.values():
        # (a kernel's key: its patterns and whether it takes the self edges by
        # row, as every kernel hood's are, jit._selfs)
        if isinstance(o, _Lazy):
            assert all(by_row for _p, by_row in o.kernels)
            out.append(sorted({p for p, _by_row in o.kernels}))
        elif isinstance(o, _LazyGroup):
            assert all(by_row for _p, by_row in o.kernels)
            out += [sorted({p[r] for p, _by_row in o.kernels}) for r in range(len(o.regions))]
    return out


@needs_numba
def test_auto_compiles_on_first_large_batch(monkeypatch):
    """auto with numba: no kernel below ``min_edges`` (the fused numpy code),
    kernels compiled on first use above it; the run is the interpreter's either way."""
    from proto_ref.vm.backends.jit import AutoMachine

    text = "(tup (distance-to (< (vlen (coord)) 0.25)) (all-hood+ (< (nbr-range) 0.3)))"
    small = _ideal(text, "auto", rounds=3)
    assert type(small.info["machine"]) is AutoMachine
    assert _kernel_patterns(small.info["machine"]) == [[], [], []]
    monkeypatch.setattr(AutoMachine, "min_edges", 0)
    big = _ideal(text, "auto", rounds=3)
    # first round: no neighbour heard yet (validity arrays passed); later
    # rounds every neighbour present (none passed: the kernel without the tests)
    for patterns in _kernel_patterns(big.info["machine"]):
        k = len(patterns[0])
        assert patterns == [(False,) * k, (True,) * k]
    assert len(_kernel_patterns(big.info["machine"])) == 3
    assert_same_runs(lambda: _ideal(text, "interp", rounds=3), lambda: big)


@pytest.mark.parametrize("backend", OTHERS)
@pytest.mark.parametrize("name", sorted(CALLS))
def test_library_program_identical(name, backend):
    """Every library program: the backend's trace equals the interpreter's bit for bit."""
    text = CALLS[name]
    assert_same_runs(lambda: _ideal(text, "interp"), lambda: _ideal(text, backend))


def test_fused_covers_the_gradient_without_fallback():
    medium = make_medium(60, 3)
    script = compile_program(parse("(distance-to (< (vlen (coord)) 0.25))"))
    m = FusedMachine(script)
    assert m.covered, m.uncovered
    tr = ideal.run(None, medium, rounds=8, script=script, backend="fused")
    m2 = tr.info["machine"]
    ref = ideal.run(None, medium, rounds=8, script=script, backend="interp")
    for a, b in zip(tr.rounds, ref.rounds):
        assert_identical(a.value, b.value)
    assert isinstance(m2, FusedMachine)
    assert m2.fallbacks == 0 and m2.fused_rounds == 8


def test_uncovered_script_runs_on_the_interpreter():
    text = CALLS["position-last"]
    m = make_machine(compile_program(parse(text)), backend="fused")
    assert isinstance(m, FusedMachine) and not m.covered and "FUNC" in m.uncovered
    assert_same_runs(lambda: _ideal(text, "interp"), lambda: _ideal(text, "fused"))


def test_trace_interprets():
    m = make_machine(compile_program(parse("(+ 1 2)")), backend="fused", trace=[0])
    assert type(m) is Machine


@pytest.mark.parametrize("text", [
    "(sense 4)",                                     # a channel error, located
    "(+ (nbr-vec) (tup 1 2 3 4 5 6 7 8 9 10 11 12) (nbr-range))",
    "(min-hood (+ (nbr (tup 1 2)) 1))",              # a shape error over edges
    "(probe 1 0.5)",
])
@pytest.mark.parametrize("backend", OTHERS)
def test_located_errors_are_the_interpreters(text, backend):
    a = _outcome(lambda: _ideal(text, "interp", rounds=3))
    b = _outcome(lambda: _ideal(text, backend, rounds=3))
    assert (a[1] is None) == (b[1] is None)
    assert_same_runs(lambda: _ideal(text, "interp", rounds=3),
                     lambda: _ideal(text, backend, rounds=3))


@pytest.mark.parametrize("platform", ["sim", "swarmbot"])
@pytest.mark.parametrize("backend", OTHERS)
def test_kernel_platforms_identical(platform, backend):
    """Through the kernel (asynchronous batches, tables, loss): the same run."""
    from proto_ref.kernel import engine

    medium = make_medium(50, 4)
    prog = parse("(tup (distance-to (< (vlen (coord)) 0.3)) (max-hood+ (nbr (dt))) "
                 "(sum-hood (nbr-range)) (any-hood (> (nbr (1st (coord))) 0.5)))")

    def run(b):
        return engine.run(prog, medium, rounds=6, platform=platform,
                          rng=np.random.default_rng(7), backend=b)
    assert_same_runs(lambda: run("interp"), lambda: run(backend))


SUMMARIES = [
    # comparisons reduced as booleans, with and without absent neighbours
    "(tup (all-hood (< (nbr-range) 0.3)) (min-hood+ (<= (nbr (1st (coord))) 0.5)) "
    "(max-hood (>= (nbr (2nd (coord))) (1st (coord)))) (any-hood+ (= (nbr-range) 0)))",
    "(tup (all-hood+ (> (nbr-range) 0.1)) (min-hood (< (nbr-lag) (dt))) "
    "(max-hood+ (< (nbr (rep t 0 (+ t 1))) 3)))",
    # float summaries, plus and not, of fields with missing neighbours
    "(let ((x (rep t 0 (+ t (1st (coord)))))) (tup (min-hood+ (+ (nbr x) (nbr-range))) "
    "(max-hood (* (nbr x) 2)) (sum-hood (- (nbr x) x)) (max-hood+ (nbr-range))))",
]


@pytest.mark.parametrize("text", SUMMARIES)
@pytest.mark.parametrize("platform", ["ideal", "swarmbot"])
@pytest.mark.parametrize("backend", OTHERS)
def test_summaries_identical(text, platform, backend):
    from proto_ref.kernel import engine

    medium = make_medium(45, 5)

    def run(b):
        return engine.run(parse(text), medium, rounds=5, platform=platform,
                          rng=np.random.default_rng(3), backend=b)
    assert_same_runs(lambda: run("interp"), lambda: run(backend))
    if platform == "swarmbot":
        # the comparison really went the boolean way
        assert FusedMachine(compile_program(parse(text))).covered


RESTRICTED = [
    # nbr, feedback and an actuator inside branches; a body no device enters
    "(if (< (1st (coord)) 0.5) (min-hood (nbr (1st (coord)))) (max-hood+ (nbr (2nd (coord)))))",
    "(if (> (1st (coord)) 2) (rep t 0 (+ t (min-hood (nbr t)))) (rep u 1 (* u 0.5)))",
    "(tup (if (< (2nd (coord)) 0.3) (if (< (1st (coord)) 0.3) (rep t 0 (+ t 1)) "
    "(sum-hood (nbr 1))) (1st (mov (tup 0.1 0)))) (if (< (1st (coord)) 0.7) (any-hood+ "
    "(< (nbr-range) 0.2)) 0))",
    "(let ((c (< (1st (coord)) (rep t 0 (+ t 0.2))))) (if c (distance-to c) (- 1)))",
    # a fault only outside the domain: the interpreter retries on the domain
    "(if (< (mid) 2) (elt (tup 1 2 3) (mid)) 0)",
]


@pytest.mark.parametrize("text", RESTRICTED)
@pytest.mark.parametrize("platform", ["ideal", "sim", "swarmbot"])
@pytest.mark.parametrize("backend", OTHERS)
def test_restriction_identical(text, platform, backend):
    """Restricted bodies (exports, state, actuators under the mask; skipped
    bodies): the same run as the interpreter's, and translated, not interpreted."""
    from proto_ref.kernel import engine

    assert make_machine(compile_program(parse(text)), backend=backend).covered
    medium = make_medium(45, 6)

    def run(b):
        return engine.run(parse(text), medium, rounds=6, platform=platform,
                          rng=np.random.default_rng(5), backend=b)
    assert_same_runs(lambda: run("interp"), lambda: run(backend))


def test_random_draws_the_same_stream():
    text = "(+ (rnd 0 1) (min-hood (nbr (rnd 0 1))))"
    assert_same_runs(lambda: _ideal(text, "interp"), lambda: _ideal(text, "fused"))
