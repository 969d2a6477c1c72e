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


def faulted_swarm(platform, backend, rounds, faults=True):
    """CRF distance-to on 80 devices of a 4 m square under ``platform``,
    with (``faults``) kills at 2.5 s, a move of the east side at 4.5 s and
    six newcomers at 5.5 s, so the link graph changes and the tables are
    searched, filled and emptied again: the kernel after ``rounds`` rounds
    and its trace."""
    from proto_ref.kernel import faults as F
    from proto_ref.kernel.engine import build_kernel
    from proto_ref.language.loader import parse
    from proto_ref.semantics.medium import Medium
    from proto_ref.space.sensors import Environment

    pos = np.random.default_rng(0).uniform(0.0, 4.0, (80, 2))
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
    events = [F.Kill(2.5, devices=tuple(range(0, 80, 9))),
              F.Displace(4.5, vector=(0.5, -0.3), region=lambda p: p[:, 0] > 3.0),
              F.Add(5.5, positions=np.random.default_rng(1).uniform(0.0, 4.0, (6, 2)))]
    kernel = build_kernel(parse("(distance-to (sense 1))"), Medium.from_points(pos, 1.0),
                          environment=env, rng=np.random.default_rng(0), platform=platform,
                          faults=events if faults else (), backend=backend)
    return kernel, kernel.run(rounds)
