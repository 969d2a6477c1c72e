"""The Medium: points, measure weights, neighbourhoods, clocks.

One class for fine meshes and for device sets (ARCHITECTURE: "One
Medium"). Neighbourhoods are unit-disk (range r, the point itself
included), optionally limited by line of sight, as edge arrays in CSR
order built with ``scipy.spatial.cKDTree``. Clocks are synchronous with a
fixed ``period``: every point evaluates once per period.
"""

from __future__ import annotations


import numpy as np
from scipy.spatial import cKDTree

from proto_ref.density import density as _density
from proto_ref.density import mit_weights, voronoi_weights
from proto_ref.language.errors import ScenarioError
from proto_ref.runtime import Neighbourhood
from proto_ref.space.geometry import ball_measure, positive

_SIGHT_CHUNK = 500_000

#: Default ceiling on the memory of a medium's edge arrays (bytes).
DEFAULT_MEMORY_LIMIT = 4 * 2 ** 30

# Bytes per directed edge while building and holding a Neighbourhood:
# src, dst (int64), vec (d float64), lag, weight (float64), is_self, plus
# the cKDTree pair list and sparse-matrix temporaries.
def edge_bytes(dim: int) -> int:
    return 8 * 2 + 8 * dim + 8 * 2 + 1 + 40


def check_radius(radius) -> float:
    return positive(radius, "radius", "radius (communication range)")


def estimate_edges(tree: cKDTree, positions: np.ndarray, radius: float,
                   rng_seed: int = 0) -> float:
    """Expected number of directed edges (self edges included), from a sample."""
    n = positions.shape[0]
    if n <= 2000:
        return float(tree.count_neighbors(tree, radius))
    idx = np.random.default_rng(rng_seed).choice(n, 2000, replace=False)
    counts = tree.query_ball_point(positions[idx], radius, return_length=True)
    return float(np.mean(counts)) * n


class Medium:
    """A finite set of points standing for a manifold.

    Attributes:
        positions: (n, d) float64.
        radius: communication range r.
        weights: (n,) measure weight of each point.
        manifold: the ``Manifold`` the points stand for (or None).
        period: seconds between evaluations (synchronous clocks).
        line_of_sight: whether obstacles/holes/leaving the manifold cut edges.
        weight_mode: "voronoi", "mit" or "given".
        indptr, src, dst: CSR edges (self edge included, sorted by src then dst).
    """

    def __init__(self, positions, radius, weights, manifold, period, line_of_sight,
                 weight_mode, indptr, src, dst, memory_limit=DEFAULT_MEMORY_LIMIT,
                 samples_3d=1000):
        self.positions = positions
        self.radius = radius
        self.weights = weights
        self.manifold = manifold
        self.period = period
        self.line_of_sight = line_of_sight
        self.weight_mode = weight_mode
        self.indptr, self.src, self.dst = indptr, src, dst
        self.memory_limit = memory_limit
        self.samples_3d = samples_3d
        self.mesh_spec = None      # set by semantics.mesh for fine meshes
        self._hood = None

    # ---- construction ------------------------------------------------------------
    @classmethod
    def from_points(cls, positions, radius, *, manifold=None, weights="voronoi",
                    line_of_sight=False, period=1.0,
                    memory_limit=DEFAULT_MEMORY_LIMIT, samples_3d=1000) -> "Medium":
        """A medium over given points.

        Args:
            positions: (n, d) points, d = 1, 2 or 3.
            radius: communication range r (> 0).
            manifold: the space the points stand for (clips weights; needed
                for line of sight).
            weights: "voronoi" (cell ∩ half-range ball ∩ manifold), "mit"
                (MIT Proto's |B(r)| / neighbourhood size), or an (n,) array.
            line_of_sight: drop edges the manifold's ``line_of_sight`` blocks
                (obstacles, holes, segments leaving a non-convex manifold).
            period: seconds between rounds.
            memory_limit: bytes the edge arrays may take; exceeding it raises.
        """
        r = check_radius(radius)
        pos = _check_positions(positions, manifold)
        period = _check_period(period)
        if line_of_sight and manifold is None:
            raise ScenarioError("line of sight needs a manifold (its obstacles and walls)",
                                key="line_of_sight")
        indptr, src, dst = build_edges(pos, r, manifold if line_of_sight else None,
                                       memory_limit)
        mode, w = _weights(weights, pos, r, manifold, np.diff(indptr), samples_3d)
        return cls(pos, r, w, manifold, period, bool(line_of_sight), mode, indptr, src, dst,
                   memory_limit, samples_3d)

    def moved(self, new_positions) -> "Medium":
        """The same medium after its points moved: neighbourhoods and weights recomputed.

        Given weights (an array) stay with their points.
        """
        pos = _check_positions(new_positions, None)
        if pos.shape != self.positions.shape:
            raise ScenarioError(f"moved positions have shape {pos.shape}, the medium "
                                f"{self.positions.shape}", key="positions")
        weights = self.weights if self.weight_mode == "given" else self.weight_mode
        out = Medium.from_points(pos, self.radius, manifold=self.manifold, weights=weights,
                                 line_of_sight=self.line_of_sight, period=self.period,
                                 memory_limit=self.memory_limit, samples_3d=self.samples_3d)
        out.mesh_spec = self.mesh_spec
        return out

    # ---- views ---------------------------------------------------------------------
    @property
    def n(self) -> int:
        return int(self.positions.shape[0])

    @property
    def dim(self) -> int:
        return int(self.positions.shape[1])

    @property
    def n_edges(self) -> int:
        return int(self.src.shape[0])

    def neighbour_counts(self) -> np.ndarray:
        """(n,) neighbourhood sizes, the point itself included."""
        return np.diff(self.indptr)

    def density(self) -> np.ndarray:
        """(n,) rho = |B(r/2)| / weight (paper Sect. 2.2)."""
        return _density(self.weights, self.radius, self.dim)

    def neighbourhood(self) -> Neighbourhood:
        """The exact neighbourhood: true vectors, lag = period (0 on the self edge)."""
        if self._hood is None:
            is_self = self.src == self.dst
            self._hood = Neighbourhood(
                n=self.n, indptr=self.indptr, src=self.src, dst=self.dst,
                vec=self.positions[self.dst] - self.positions[self.src],
                lag=np.where(is_self, 0.0, self.period), weight=self.weights[self.dst],
                is_self=is_self)
        return self._hood

    def __repr__(self) -> str:
        return (f"Medium(n={self.n}, dim={self.dim}, radius={self.radius}, "
                f"edges={self.n_edges}, weights={self.weight_mode!r})")


# ---- helpers ------------------------------------------------------------------------

def _check_positions(positions, manifold) -> np.ndarray:
    try:
        p = np.array(positions, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError("positions must be an (n, d) array of numbers",
                            key="positions") from None
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2 or p.shape[1] not in (1, 2, 3):
        raise ScenarioError(f"positions must be (n, d) with d = 1, 2 or 3, got {p.shape}",
                            key="positions")
    if not np.all(np.isfinite(p)):
        raise ScenarioError("positions must be finite", key="positions")
    if manifold is not None and manifold.dim != p.shape[1]:
        raise ScenarioError(f"positions are {p.shape[1]}-dimensional, the manifold "
                            f"{manifold.dim}-dimensional", key="positions")
    return p


def _check_period(period) -> float:
    return positive(period, "period")


def build_edges(positions: np.ndarray, radius: float, sight_manifold=None,
                memory_limit: int = DEFAULT_MEMORY_LIMIT):
    """CSR unit-disk edges (self included), optionally cut by line of sight.

    Returns (indptr (n+1,), src (E,), dst (E,)) as int64, sorted by src then dst.
    """
    n, dim = positions.shape
    if n == 0:
        z = np.zeros(0, dtype=np.int64)
        return np.zeros(1, dtype=np.int64), z, z
    tree = cKDTree(positions)
    expected = estimate_edges(tree, positions, radius)
    need = expected * edge_bytes(dim)
    if need > memory_limit:
        raise ScenarioError(
            f"the neighbourhoods would need about {need / 2 ** 30:.1f} GiB "
            f"({expected:.3g} edges, {expected / n:.0f} per point), over the "
            f"{memory_limit / 2 ** 30:.1f} GiB limit", key="radius",
            hint="lower the range or the number of points, or raise memory_limit")
    pairs = tree.query_pairs(radius, output_type="ndarray")
    if sight_manifold is not None and pairs.shape[0]:
        # In chunks: the geometric tests make several temporaries per segment.
        seen = np.empty(pairs.shape[0], dtype=bool)
        for s in range(0, pairs.shape[0], _SIGHT_CHUNK):
            p = pairs[s:s + _SIGHT_CHUNK]
            seen[s:s + _SIGHT_CHUNK] = sight_manifold.line_of_sight(positions[p[:, 0]],
                                                                    positions[p[:, 1]])
        pairs = pairs[seen]
    # Sorting one int64 key src·n + dst orders edges by src then dst (keys
    # are unique); building the keys straight from the pairs saves passes.
    i = np.ascontiguousarray(pairs[:, 0], dtype=np.int64)
    j = np.ascontiguousarray(pairs[:, 1], dtype=np.int64)
    del pairs
    m = i.shape[0]
    key = np.empty(2 * m + n, dtype=np.int64)
    np.multiply(i, n, out=key[:m])
    key[:m] += j
    np.multiply(j, n, out=key[m:2 * m])
    key[m:2 * m] += i
    del i, j
    np.multiply(np.arange(n, dtype=np.int64), n + 1, out=key[2 * m:])
    key.sort()
    # Row starts by binary search (int64 division is slow in numpy).
    indptr = np.searchsorted(key, np.arange(n + 1, dtype=np.int64) * n).astype(np.int64)
    src = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    key -= src * n
    dst = key
    return indptr, src, dst


def _weights(weights, positions, radius, manifold, counts, samples_3d):
    if isinstance(weights, str):
        if weights == "voronoi":
            return "voronoi", voronoi_weights(positions, radius, manifold, samples_3d=samples_3d)
        if weights == "mit":
            return "mit", mit_weights(counts, radius, positions.shape[1])
        raise ScenarioError(f"unknown weights {weights!r}; expected 'voronoi', 'mit' or an "
                            "array", key="weights")
    w = np.array(weights, dtype=float).ravel()
    if w.shape[0] != positions.shape[0]:
        raise ScenarioError(f"weights has {w.shape[0]} entries for {positions.shape[0]} points",
                            key="weights")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ScenarioError("weights must be finite and ≥ 0", key="weights")
    return "given", w


def half_ball(radius: float, dim: int) -> float:
    """|B(r/2)|: the weight of an isolated point."""
    return float(ball_measure(radius / 2.0, dim))
