"""Fakes for the two paths, so the report is tested on known data."""

from types import SimpleNamespace

import numpy as np
import pytest

from proto_ref.runtime import RoundRecord, Trace

SCENARIO = """\
name = "synthetic"
seed = 1
rounds = 12
[manifold]
kind = "box"
lo = [0.0, 0.0]
hi = [10.0, 10.0]
[devices]
count = 60
range = 2.0
[sensors.sense1]
region = { shape = "disk", center = [1.0, 1.0], radius = 1.0 }
[[perturbations]]
round = 6
kind = "move-source"
to = [9.0, 9.0]
[reference]
points_per_neighbourhood = 20
"""


def _dist(sc, positions, r):
    return sc.sensors["sense1"].region_at(r).distance(positions)


@pytest.fixture
def fake_paths(monkeypatch):
    """Swarm = 1.05 x true distance (settles 2 rounds after the move);
    reference = true distance; refined reference = 1.001 x true distance."""
    from proto_ref.compare import runner

    def grid(n):
        g = np.linspace(0.0, 10.0, n)
        return np.array([(x, y) for x in g for y in g])

    def fake_meshes(setup):
        return (SimpleNamespace(positions=grid(30), n=900, weights=np.ones(900)),
                SimpleNamespace(positions=grid(42), n=1764, weights=np.ones(1764)))

    def fake_reference(program, mesh, setup, env, rng, rounds=None):
        sc = setup.scenario
        scale = 1.0 if mesh.n == 900 else 1.001
        recs = [RoundRecord(t=float(r), value=scale * _dist(sc, mesh.positions, r),
                            positions=mesh.positions) for r in range(rounds or setup.rounds)]
        return Trace(engine="reference", rounds=recs)

    def fake_swarm(program, setup, positions, env):
        sc = setup.scenario
        recs = []
        for r in range(setup.rounds):
            lag = r - 2 if r >= 6 else r     # two rounds of stale values after the move
            d = _dist(sc, positions, lag if 6 <= r < 8 else r)
            recs.append(RoundRecord(t=float(r), value=1.05 * d, positions=positions,
                                    alive=np.ones(len(positions), bool)))
        return Trace(engine="fake-swarm", rounds=recs)

    monkeypatch.setattr(runner, "make_meshes", fake_meshes)
    monkeypatch.setattr(runner, "run_reference", fake_reference)
    monkeypatch.setattr(runner, "run_swarm", fake_swarm)
    return SCENARIO
