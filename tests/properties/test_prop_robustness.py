"""Robustness: platform error models perturb values, within stated bounds.

Claim (finite): under every bundled platform's error model the outputs of
the paper's distance program stay finite wherever the ideal run's are.

Claim (ranging bound): with ranging noise of standard deviation σ (m) per
measurement and no other error, the CRF distance estimate at a device h
hops from the source differs from the noiseless estimate by at most
(h + 4)·r/12 + 4·σ·h. Why: each hop adds one measured range, and the
triangle inequality takes the minimum over neighbours, which selects
negative noise (the minimum of ~15 Gaussian draws is about −1.7σ and
rarely below −3σ), so h hops accumulate about 4σ·h. The r/12 steps are the
CRF rise mechanism, present at any σ > 0: when fresh noise leaves a device
with no supporting neighbour its estimate climbs by v0 = r/12 per round,
and the support test needs a slack of v0·(lag + dt) = 2·v0, so a climb
lasts about three rounds; a climbing upstream neighbour can add a step per
hop. This part is a sketch, not a proof: over 80 seeds the worst excess
measured was h + 3.4 steps at σ = 0.005 and h + 0.1 at σ = 0.05 (and
exactly 0 at σ = 0). The σ term grows linearly with the ranging error.
"""

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import proto_ref
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment

from .strategies import budget

engine = pytest.importorskip("proto_ref.kernel.engine")
platforms = pytest.importorskip("proto_ref.platforms")

PROGRAM = "(distance-to (> (sense 1) 0))"


def _setup(n_side=8, spacing=0.4, r=1.0):
    xs, ys = np.meshgrid(np.arange(n_side), np.arange(n_side))
    pts = np.c_[xs.ravel(), ys.ravel()].astype(float) * spacing
    env = Environment()
    env.set_region("sense", 1, lambda p: np.linalg.norm(p, axis=1) <= 1e-9)
    return Medium.from_points(pts, r), env


@pytest.mark.parametrize("name", ["ideal", "sim", "mica2", "topobo", "swarmbot", "icreate"])
def test_finite_where_ideal_is_finite(name):
    """Claim: every platform keeps the outputs finite where the ideal run's are."""
    medium, env = _setup()
    program = proto_ref.parse(PROGRAM)
    ideal = engine.run(program, medium, rounds=40, environment=env,
                       rng=np.random.default_rng(1), platform="ideal")
    run = engine.run(program, medium, rounds=40, environment=env,
                     rng=np.random.default_rng(1), platform=name)
    a = np.asarray(ideal.final.value)
    b = np.asarray(run.final.value)
    assert np.all(np.isfinite(b[np.isfinite(a)])), (name, b)


@budget(25)
@given(st.sampled_from([0.0, 0.005, 0.01, 0.02, 0.05]), st.integers(0, 10_000))
def test_ranging_error_bound(sigma, seed):
    """Claim: |noisy − noiseless| ≤ (h + 4)·r/12 + 4·σ·h at h hops (σ = ranging s.d.)."""
    medium, env = _setup()
    base = platforms.load_platform("ideal")
    loc = dataclasses.replace(base.localisation, range_error=sigma, error_at_range=1.0)
    noisy_platform = dataclasses.replace(base, localisation=loc, name="ideal+ranging")
    program = proto_ref.parse(PROGRAM)
    clean = engine.run(program, medium, rounds=40, environment=env,
                       rng=np.random.default_rng(seed), platform=base)
    noisy = engine.run(program, medium, rounds=40, environment=env,
                       rng=np.random.default_rng(seed), platform=noisy_platform)
    a = np.asarray(clean.final.value)
    b = np.asarray(noisy.final.value)
    hops = np.ceil(a / medium.radius)
    h = np.maximum(hops, 1)
    bound = (h + 4) * medium.radius / 12 + 4 * sigma * h
    if sigma == 0:
        bound = 0.0 * bound   # no noise: the platform is ideal, values are identical
    assert np.all(np.abs(b - a) <= bound), (
        sigma, np.max(np.abs(b - a)))


@budget(60)
@given(st.sampled_from(["ideal", "sim", "mica2", "topobo", "swarmbot", "icreate"]),
       st.sampled_from(["(distance-to (> (sense 1) 0))", "(mux (dilate (> (sense 1) 0) 1.5) 1 0)",
                        "(broadcast (> (sense 1) 0) (+ 5 (1st (coord))))",
                        "(vlen (grad-finite (distance-to (> (sense 1) 0))))"]),
       st.floats(0, 0.1), st.floats(0, 10), st.floats(0, 0.5), st.integers(0, 10_000))
def test_finite_under_random_error_parameters(name, text, range_error, bearing, loss, seed):
    """Claim: with random ranging, bearing and loss figures on any platform, values stay
    finite wherever the ideal run's are.

    The gradient is ``grad-finite``: the paper's printed ``grad`` is itself
    infinite wherever a neighbour's estimate still is (its slope has no
    guard), which loss makes happen where the ideal run has none (topobo,
    loss 0.5, seed 0: one device inf) — a property of the program, not of
    the platform's error model (the library's grad-finite comment)."""
    medium, env = _setup()
    p = platforms.load_platform(name)
    p = p.with_(localisation={"range_error": range_error, "bearing_error_deg": bearing},
                comm={"rx_loss": loss})
    program = proto_ref.parse(text)
    ideal = engine.run(program, medium, rounds=30, environment=env,
                       rng=np.random.default_rng(seed), platform="ideal")
    run = engine.run(program, medium, rounds=30, environment=env,
                     rng=np.random.default_rng(seed), platform=p)
    a, b = np.asarray(ideal.final.value), np.asarray(run.final.value)
    assert np.all(np.isfinite(b[np.isfinite(a)])), (name, text, range_error, bearing, loss, b)
