"""Backends: every VM backend is the interpreter, bit for bit.

Claim: on generated programs (the typed generator, library calls included,
and the untyped mixed-shape one) every backend of ``vm.backends`` gives the
interpreting VM's trace exactly — every value, actuator and driven mask of
every round, same bits — or the same located error (class, message, span).
With the adequacy property (run on the default backend, and here on every
other one this install runs, numba included, with and without motion)
every backend computes what the program means. The whole suite runs on one
backend with ``PROTO_REF_TEST_BACKEND=<name>`` (tests/conftest.py): every
engine-equality property then checks that backend against the reference.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

import proto_ref
from proto_ref.language.errors import ProtoError
from proto_ref.vm import ideal
from proto_ref.vm.backends import available, default

from .harness import assert_same_traces, medium_for, value_bits
from .strategies import Flags, budget, programs, small_scenarios
from .test_prop_mixed_shapes import mixed

# numba compiles a kernel per summary of each generated program (about a
# second each): it runs fewer examples
OTHERS = [b for b in available() if b not in ("interp", "numba")]
JIT = [b for b in available() if b == "numba"]
# auto on the properties' small batches is fused (numba only from 2^15 edges)
_RUN_BY_DEFAULT = "fused" if default() == "auto" else default()
NOT_DEFAULT = [b for b in available() if b != _RUN_BY_DEFAULT]


def _trace(text, sc, backend):
    try:
        tr = ideal.run(proto_ref.parse(text), medium_for(sc.positions(), sc.radius, sc),
                       rounds=sc.rounds, rng=np.random.default_rng(sc.seed), backend=backend)
    except ProtoError as e:
        return ("error", type(e).__name__, e.message, e.span)
    return [(value_bits(r.value), sorted((k, value_bits(v), m.tobytes())
                                    for k, (v, m) in r.actuators.items()))
            for r in tr.rounds]


@pytest.mark.parametrize("backend", OTHERS)
@budget(80)
@given(programs(Flags(library=True)), small_scenarios(max_devices=40))
def test_backend_is_the_interpreter(backend, prog, sc):
    """Claim: backend trace == interpreter trace, bit for bit (or the same error)."""
    text, _ = prog
    assert _trace(text, sc, backend) == _trace(text, sc, "interp"), text


@pytest.mark.parametrize("backend", JIT)
@budget(12)
@given(programs(Flags(library=True)), small_scenarios(max_devices=40))
def test_jit_backend_is_the_interpreter(backend, prog, sc):
    """Claim: the numba backend's trace == the interpreter's, bit for bit."""
    text, _ = prog
    assert _trace(text, sc, backend) == _trace(text, sc, "interp"), text


def _outcome(text, backend):
    try:
        return proto_ref.evaluate(text, engine="vm", platform="ideal", devices=4, rounds=3,
                                  seed=7, radius=60.0, backend=backend)
    except ProtoError as e:
        return (type(e).__name__, e.message, e.span)


@pytest.mark.parametrize("backend", OTHERS)
@budget(80)
@given(mixed())
def test_backend_mixed_shapes(backend, text):
    """Claim: on untyped shapes (errors included) a backend is the interpreter."""
    a, b = _outcome(text, backend), _outcome(text, "interp")
    assert repr(a) == repr(b), text


def _adequacy(backend, prog, sc):
    text, _ = prog
    assert_same_traces(text, sc.positions(), sc.radius, sc.rounds, seed=sc.seed, scenario=sc,
                       backend=backend)


def _adequacy_moving(backend, prog, sc):
    from proto_ref.semantics.motion import Motion

    text, _ = prog
    assert_same_traces(text, sc.positions(), sc.radius, sc.rounds, seed=sc.seed,
                       motion=Motion(max_speed=2.0), backend=backend)


MOVING = (programs(Flags(library=False, motion=True, max_depth=3)),
          small_scenarios(max_devices=30))


@pytest.mark.parametrize("backend", [b for b in NOT_DEFAULT if b != "numba"])
@budget(60)
@given(programs(Flags(library=True)), small_scenarios())
def test_adequacy_on_other_backends(backend, prog, sc):
    """Claim: adequacy (VM on ideal == reference) holds on the backends the
    default-backend properties do not run."""
    _adequacy(backend, prog, sc)


@pytest.mark.parametrize("backend", [b for b in NOT_DEFAULT if b != "numba"])
@budget(20)
@given(*MOVING)
def test_adequacy_with_motion_on_other_backends(backend, prog, sc):
    """Claim: adequacy with moving devices on those backends."""
    _adequacy_moving(backend, prog, sc)


# numba: fewer examples (each new summary is a kernel to compile, ~0.5 s)
@pytest.mark.parametrize("backend", [b for b in NOT_DEFAULT if b == "numba"])
@budget(10)
@given(programs(Flags(library=True)), small_scenarios())
def test_adequacy_on_numba(backend, prog, sc):
    """Claim: adequacy holds on the numba backend (its kernels in every summary)."""
    _adequacy(backend, prog, sc)


@pytest.mark.parametrize("backend", [b for b in NOT_DEFAULT if b == "numba"])
@budget(6)
@given(*MOVING)
def test_adequacy_with_motion_on_numba(backend, prog, sc):
    """Claim: adequacy with moving devices on the numba backend."""
    _adequacy_moving(backend, prog, sc)


@pytest.mark.parametrize("backend", JIT)
@budget(10)
@given(mixed())
def test_jit_backend_mixed_shapes(backend, text):
    """Claim: on untyped shapes (errors included) numba is the interpreter."""
    a, b = _outcome(text, backend), _outcome(text, "interp")
    assert repr(a) == repr(b), text
