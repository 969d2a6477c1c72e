"""What the fused backends compute once instead of twice, and when they may not.

Two ``nbr`` of one value under one restriction (the two ``nbr d`` of
distance-to) read the neighbours' exports once when the driver vouches the
two slots arrived identical (``received.same``); the run stays the
interpreter's bit for bit, and a driver that says nothing (or says no)
gets every slot gathered.
"""

from __future__ import annotations

import numpy as np
import pytest

from proto_ref.kernel import engine
from proto_ref.kernel.store import same_bits
from proto_ref.language.loader import parse
from proto_ref.vm.backends import available

from .helpers import make_medium
from .test_backends import assert_same_runs

OTHERS = [b for b in available() if b != "interp"]
TWICE = "(let ((x (rep t 0 (+ t (1st (coord)))))) (tup (min-hood+ (nbr x)) (max-hood (nbr x))))"


def _counting(monkeypatch):
    """Count the gathers of every export slot the kernel's readers serve."""
    from proto_ref.kernel.kernel import Kernel

    calls: dict = {}
    inner = Kernel._reader

    def reader(self, topo, board):
        received = inner(self, topo, board)

        def counted(key):
            calls[key] = calls.get(key, 0) + 1
            return received(key)
        counted.fresh = received.fresh
        counted.same = received.same
        return counted
    monkeypatch.setattr(Kernel, "_reader", reader)
    return calls


@pytest.mark.parametrize("backend", OTHERS)
def test_second_nbr_of_a_value_is_not_gathered(monkeypatch, backend):
    calls = _counting(monkeypatch)
    medium = make_medium(40, 2)

    def run(b):
        return engine.run(parse(TWICE), medium, rounds=5, platform="ideal",
                          rng=np.random.default_rng(1), backend=b)
    assert_same_runs(lambda: run("interp"), lambda: run(backend))
    calls.clear()
    run("interp")
    interp = dict(calls)
    calls.clear()
    run(backend)
    slots = sorted(interp)
    assert len(slots) == 2 and interp[slots[0]] == interp[slots[1]] == 5
    # the first round hears nothing (no slot stored yet: both asked), then one gather
    assert calls[slots[0]] == 5 and calls[slots[1]] == 1


@pytest.mark.parametrize("backend", OTHERS)
def test_slots_that_differ_are_gathered(monkeypatch, backend):
    """A driver that cannot vouch for the slots (``same`` false): both gathered."""
    from proto_ref.kernel.kernel import Kernel

    inner = Kernel._reader

    def reader(self, topo, board):
        received = inner(self, topo, board)
        received.same = lambda key, other: False
        return received
    calls = _counting(monkeypatch)
    monkeypatch.setattr(Kernel, "_reader", lambda self, t, b: _wrap(reader(self, t, b), calls))
    medium = make_medium(40, 2)

    def run(b):
        return engine.run(parse(TWICE), medium, rounds=4, platform="swarmbot",
                          rng=np.random.default_rng(1), backend=b)
    assert_same_runs(lambda: run("interp"), lambda: run(backend))
    calls.clear()
    run(backend)
    assert len(calls) == 2 and len(set(calls.values())) == 1


def _wrap(received, calls):
    def counted(key):
        calls[key] = calls.get(key, 0) + 1
        return received(key)
    counted.fresh, counted.same = received.fresh, received.same
    return counted


def test_same_bits_tells_zeros_and_nans_apart():
    a = np.array([[0.0], [np.nan], [1.0]])
    assert same_bits(a, a.copy())
    assert not same_bits(a, np.array([[-0.0], [np.nan], [1.0]]))
    assert not same_bits(a, np.array([[0.0], [np.nan], [1.0], [2.0]]))
    assert same_bits(np.zeros((3, 0)), np.zeros((3, 0)))
