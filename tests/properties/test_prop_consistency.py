"""Consistency: continuity-respecting programs converge to the continuum.

Claim: for distance-to, dilate, broadcast, (int-hood 1) and grad, the error
of the swarm (devices on the sim platform) against the fine-mesh reference
falls as the device density rises.

The test (stated so its false-alarm rate is known): for each program, five
paired seeds; at each seed the mean absolute error against the fine-mesh
reference (read at the device positions) is measured at ~6 and at ~48
expected neighbours (8x the density). A device whose value is infinite
where the reference is finite (e.g. a sparse swarm with no device in the
source region) counts the whole range of the reference as its error. The
claim passes if the error at 48 is below the error at 6 for at least 4 of
the 5 seeds. If the claim holds with per-seed
probability p ≥ 0.95, the chance the test fails anyway (a false alarm) is
1 − p⁵ − 5p⁴(1−p) ≤ 2.3%; the seeds are fixed, so the outcome is
reproducible.
"""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import proto_ref
from proto_ref.density import count_for_neighbours
from proto_ref.semantics import reference
from proto_ref.semantics.medium import Medium
from proto_ref.semantics.mesh import fine_mesh
from proto_ref.space.manifold import Box
from proto_ref.space.placement import uniform
from proto_ref.space.sensors import Environment

BOX = Box([0.0, 0.0], [60.0, 60.0])
R = 10.0
PROGRAMS = {
    "distance-to": "(distance-to (> (sense 1) 0))",
    "dilate": "(mux (dilate (> (sense 1) 0) 20) 1 0)",
    "broadcast": "(broadcast (> (sense 1) 0) (+ 5 (1st (coord))))",
    "int-hood": "(int-hood 1)",
    "grad": "(vlen (grad (distance-to (> (sense 1) 0))))",
}
ROUNDS = 40


def _env():
    env = Environment()
    env.set_region("sense", 1, lambda p: np.linalg.norm(p - np.array([10.0, 10.0]), axis=1) <= 6.0)
    return env


@pytest.fixture(scope="module")
def mesh_reference():
    mesh = fine_mesh(BOX, R, points_per_neighbourhood=200, rng=np.random.default_rng(7))
    out = {}
    for name, text in PROGRAMS.items():
        tr = reference.run(proto_ref.parse(text), mesh, rounds=ROUNDS, environment=_env(),
                           rng=np.random.default_rng(0), record=False)
        out[name] = np.asarray(tr.final.value, dtype=float)
    return mesh, out


def _swarm_error(name, k, seed, mesh, ref):
    rng = np.random.default_rng(seed)
    n = int(count_for_neighbours(k, R, BOX))
    pts = uniform(BOX, n, rng)
    medium = Medium.from_points(pts, R, manifold=BOX)
    from proto_ref.kernel import engine

    tr = engine.run(proto_ref.parse(PROGRAMS[name]), medium, rounds=ROUNDS, environment=_env(),
                    rng=rng, platform="sim", record="final")
    value = np.asarray(tr.final.value, dtype=float)
    _, idx = cKDTree(mesh.positions).query(pts)
    truth = ref[idx]
    ok = np.isfinite(truth)
    # interior devices only for the boundary-sensitive integral
    if name == "int-hood":
        ok &= np.all((pts > R) & (pts < 60 - R), axis=1)
    finite_ref = ref[np.isfinite(ref)]
    spread = float(finite_ref.max() - finite_ref.min()) if finite_ref.size else 0.0
    err = np.where(np.isfinite(value), np.abs(value - truth), spread)
    return float(np.mean(err[ok]))


@pytest.mark.parametrize("name", list(PROGRAMS))
def test_error_falls_as_density_rises(name, mesh_reference):
    """Claim: swarm error vs the fine-mesh reference is lower at 48 than at 6 neighbours."""
    mesh, refs = mesh_reference
    wins = 0
    pairs = []
    for seed in range(5):
        lo = _swarm_error(name, 6, seed, mesh, refs[name])
        hi = _swarm_error(name, 48, seed, mesh, refs[name])
        pairs.append((lo, hi))
        wins += hi < lo
    assert wins >= 4, (name, pairs)
