"""Viral program distribution: a new version spreads hop by hop, packets and all."""

import numpy as np
import pytest

from proto_ref.kernel.distribution import Distribution, Inject, Version
from proto_ref.kernel.faults import Add
from proto_ref.kernel.kernel import Kernel
from proto_ref.platforms import load_platform

from .fakes import Counter


class Constant:
    """A second program: exports and reports a constant (and counts, to see state)."""

    def __init__(self, value):
        self.value = value

    def step(self, batch):
        out = Counter().step(batch)
        out.value = np.full(batch.n, self.value)   # another shape than version 0's
        return out


def line(n, spacing=0.5):
    return np.stack([np.arange(n) * spacing, np.zeros(n)], axis=1)


def _kernel(platform, n=8, packets_bytes=100, payload=25, faults=(), rng=0):
    versions = [Version(Counter(), 10), Version(Constant(7.0), packets_bytes)]
    dist = Distribution(n + sum(e.count for e in faults if isinstance(e, Add)), versions,
                        payload, helper_time=3.0)
    dist.install(np.arange(n), 0)
    return Kernel(Counter(), line(n), platform=platform, radius=0.6, distribution=dist,
                  faults=[Inject(t=2.0, version=1, devices=(0,)), *faults],
                  rng=np.random.default_rng(rng))


def test_distribution_counts_packets_and_spreads_hop_by_hop():
    k = _kernel(load_platform("ideal"))
    assert list(k.distribution.packets) == [1, 4]
    tr = k.run(40)
    d = k.distribution
    assert np.all(d.installed == 1)
    # the round at which each device first runs version 1 (its value is then a tuple)
    def runs_v1(r, j):   # records take the shape of the first value of their round
        return np.isnan(r.value[0][j]) if isinstance(r.value, tuple) else r.value[j] == 7.0
    switched = [next(i for i, r in enumerate(tr.rounds) if runs_v1(r, j)) for j in range(8)]
    steps = np.diff(switched)
    assert switched[0] == 2 and np.all(steps >= 4) and np.all(steps <= 6)   # 4 packets per hop


def test_new_program_starts_with_empty_state():
    k = _kernel(load_platform("ideal"))
    k.run(40)
    # version 1's own counter (state under its own keys) restarted at install
    count_v1 = k.state.read(next(key for key in k.state.keys() if getattr(key, "version", 0) == 1),
                            np.arange(8))[0]
    assert count_v1[0] == 40 - 2 and count_v1[7] < count_v1[1] < count_v1[0]


def test_distribution_survives_loss_and_reaches_newcomers():
    lossy = load_platform("sim").with_(neighbours={"discovery": "table"},
                                       comm={"rx_loss": 0.3})
    k = _kernel(lossy, faults=[Add(t=20.0, positions=[[4.0, 0.0]])], rng=3)
    assert k.distribution.installed[8] == -1
    k.run(160)   # 8 hops of 4 packets at 30 % loss: about 10 rounds a hop
    assert np.all(k.distribution.installed == 1)   # the newcomer got it from a neighbour


def test_engine_updates_compile_and_spread():
    pytest.importorskip("proto_ref.vm.machine")
    from types import SimpleNamespace

    from proto_ref.kernel import engine
    from proto_ref.language.loader import parse

    m = SimpleNamespace(positions=line(6), radius=0.6, weights=np.ones(6))
    tr = engine.run(parse("(rep x 0 (+ x 1))"), m, rounds=60, platform="swarmbot",
                    updates=[parse("(* 2 (mid))")], faults=[Inject(t=3.0, devices=(0,))],
                    rng=np.random.default_rng(0))
    d = tr.info["kernel"].distribution
    assert d.packets[1] >= 1 and np.all(d.installed == 1)
    assert np.array_equal(tr.final.value, 2 * np.arange(6.0))
