"""Robustness: platform error models perturb values, within stated bounds.

Claim (finite): under every bundled platform's error model the outputs of
the paper's distance program stay finite wherever the ideal run's are.

Claim (ranging bound): with ranging noise of standard deviation σ (m) per
measurement and no other error, the CRF distance estimate at a device h
hops from the source differs from the noiseless estimate by at most
4·σ·h + 0.05·r. Why: each hop adds one measured range; the triangle
inequality takes the minimum over neighbours, which selects negative noise
(the minimum of ~15 Gaussian draws is about −1.7σ and rarely below −3σ),
so h hops accumulate at most about 4σ·h; 0.05·r absorbs the rise-rate
slack of the CRF constraint test. The bound grows linearly with σ.
"""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import proto_ref
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment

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


@settings(max_examples=10)
@given(st.sampled_from([0.0, 0.005, 0.01, 0.02, 0.05]), st.integers(0, 10_000))
def test_ranging_error_bound(sigma, seed):
    """Claim: |noisy − noiseless| ≤ 4·σ·h + 0.05·r at h hops (σ = ranging s.d.)."""
    medium, env = _setup()
    base = platforms.load_platform("ideal")
    loc = dataclasses.replace(base.localisation, range_error=sigma, error_at_range=1.0)
    noisy_platform = dataclasses.replace(base, localisation=loc, name="ideal+ranging")
    program = proto_ref.parse(PROGRAM)
    clean = engine.run(program, medium, rounds=60, environment=env,
                       rng=np.random.default_rng(seed), platform=base)
    noisy = engine.run(program, medium, rounds=60, environment=env,
                       rng=np.random.default_rng(seed), platform=noisy_platform)
    a = np.asarray(clean.final.value)
    b = np.asarray(noisy.final.value)
    hops = np.ceil(a / medium.radius)
    assert np.all(np.abs(b - a) <= 4 * sigma * np.maximum(hops, 1) + 0.05 * medium.radius), (
        sigma, np.max(np.abs(b - a)))
