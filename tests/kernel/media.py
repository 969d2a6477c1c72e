"""Device media for kernel tests: the real Medium when it exists, else a
stand-in with the same interface (unit-disk CSR neighbourhoods with the
self edge, exact vectors, lag = period off the self edge, Voronoi weights)."""

import numpy as np
from scipy.spatial import cKDTree

from proto_ref.runtime import Neighbourhood


def _voronoi(positions, radius, manifold):
    try:
        from proto_ref.density.voronoi import voronoi_weights
        return np.asarray(voronoi_weights(positions, radius, manifold), dtype=float)
    except Exception:  # density not built: any positive weights will do for equality
        return np.ones(len(positions))


class DeviceMedium:
    def __init__(self, positions, radius, manifold=None, period=1.0, weights=None):
        self.positions = np.asarray(positions, dtype=float)
        self.n, self.dim = self.positions.shape
        self.radius, self.manifold, self.period = float(radius), manifold, float(period)
        self.weights = _voronoi(self.positions, radius, manifold) if weights is None else weights

    def neighbourhood(self):
        lists = cKDTree(self.positions).query_ball_point(self.positions, self.radius)
        src = np.concatenate([np.full(len(l), i) for i, l in enumerate(lists)]).astype(np.int64)
        dst = np.concatenate([np.sort(l) for l in lists]).astype(np.int64)
        indptr = np.concatenate([[0], np.cumsum([len(l) for l in lists])]).astype(np.int64)
        vec = self.positions[dst] - self.positions[src]
        return Neighbourhood(n=self.n, indptr=indptr, src=src, dst=dst, vec=vec,
                             lag=np.where(src == dst, 0.0, self.period), weight=self.weights[dst])

    def moved(self, new_positions):
        return DeviceMedium(new_positions, self.radius, self.manifold, self.period)


def make_medium(positions, radius, manifold=None, weights="voronoi"):
    try:
        from proto_ref.semantics.medium import Medium
    except ImportError:
        return DeviceMedium(positions, radius, manifold)
    return Medium.from_points(positions, radius, manifold=manifold, weights=weights)
