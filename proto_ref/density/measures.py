"""Density and neighbourhood-size relations of a point set.

Density (paper Sect. 2.2, Fig. 4): rho = |B(r/2)| / V, the measure of the
half-range ball over the point's Voronoi weight V — in 2D
rho = (pi r^2 / 4) / V, in 1D r / V, in 3D (pi r^3 / 6) / V. An isolated
point (V = |B(r/2)|) has rho = 1; the measure is scale free: for a given
expected neighbourhood size the expected density is constant.
"""

from __future__ import annotations

import math

import numpy as np

from proto_ref.density.voronoi import _check_radius
from proto_ref.language.errors import ScenarioError
from proto_ref.space.geometry import ball_measure


def _check_dim(dim) -> int:
    if dim not in (1, 2, 3):
        raise ScenarioError(f"dimension must be 1, 2 or 3, got {dim!r}", key="dim")
    return int(dim)


def density(weights, radius, dim: int) -> np.ndarray:
    """rho = |B(r/2)| / w per point (inf where the weight is 0)."""
    r = _check_radius(radius)
    w = np.asarray(weights, dtype=float)
    with np.errstate(divide="ignore"):
        return ball_measure(r / 2.0, _check_dim(dim)) / w


def mit_weights(neighbour_counts, radius, dim: int) -> np.ndarray:
    """MIT Proto's volume element: |B(r)| / (neighbourhood size, self included).

    MIT Proto's ``int-hood`` multiplies by this, so ``(int-hood 1)`` is the
    ball measure at every point whatever the density; programs written for
    MIT Proto may rely on it.
    """
    r = _check_radius(radius)
    k = np.asarray(neighbour_counts, dtype=float)
    if np.any(k < 1):
        raise ScenarioError("neighbourhood sizes include the point itself, so are ≥ 1",
                            key="neighbour_counts")
    return ball_measure(r, _check_dim(dim)) / k


def _measure(manifold) -> float:
    m = float(manifold.measure())
    if not m > 0:
        raise ScenarioError("the manifold has zero measure", key="manifold")
    return m


def expected_neighbours(n, radius, manifold) -> float:
    """Expected neighbourhood size (self included) of n uniform points.

    k = n |B(r)| / |M|, ignoring the boundary (where balls stick out of M);
    it is the 'points per neighbourhood' of fine meshes.
    """
    r = _check_radius(radius)
    if n < 0:
        raise ScenarioError(f"n must be ≥ 0, got {n}", key="n")
    return float(n) * float(ball_measure(r, manifold.dim)) / _measure(manifold)


def radius_for_neighbours(k, n, manifold) -> float:
    """The range r at which n uniform points have k expected neighbours."""
    if not (k > 0) or not (n > 0):
        raise ScenarioError(f"need k > 0 and n > 0, got k={k}, n={n}",
                            key="k" if not k > 0 else "n")
    unit = float(ball_measure(1.0, manifold.dim))
    return (float(k) * _measure(manifold) / (float(n) * unit)) ** (1.0 / manifold.dim)


def count_for_neighbours(k, radius, manifold) -> int:
    """The number of uniform points giving k expected neighbours at range r (≥ 1)."""
    r = _check_radius(radius)
    if not (k > 0) or not math.isfinite(k):
        raise ScenarioError(f"k must be a finite number > 0, got {k}", key="k")
    return max(1, int(round(float(k) * _measure(manifold) / float(ball_measure(r, manifold.dim)))))
