"""Fine meshes: quasi-uniform Media that densely fill a manifold.

A fine mesh has about ``points_per_neighbourhood`` points within range r
of an interior point (default 200), laid out as a jittered lattice or a
scrambled low-discrepancy sequence and rejected outside the manifold.
``refine`` doubles the number of points at the same range, so the
reference can report its own uncertainty (the difference between the two
resolutions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from proto_ref.density import count_for_neighbours
from proto_ref.language.errors import ScenarioError
from proto_ref.semantics.medium import (DEFAULT_MEMORY_LIMIT, Medium, check_radius,
                                        edge_bytes)
from proto_ref.space.geometry import reflex_vertices

_METHODS = ("jittered", "halton", "sobol")

# Bytes per mesh point besides its edges (positions, weights, Voronoi and
# clipping temporaries).
_POINT_BYTES = 600


@dataclass(frozen=True)
class MeshSpec:
    """Everything that defines a fine mesh except its random draw."""

    manifold: object
    radius: float
    points_per_neighbourhood: float = 200.0
    method: str = "jittered"
    line_of_sight: bool | None = None
    weights: str = "voronoi"
    period: float = 1.0
    memory_limit: int = DEFAULT_MEMORY_LIMIT
    jitter: float = 0.5
    conform: bool = True
    anchors: tuple = ()     # callables spacing -> (m, dim) points the mesh must hold

    @property
    def count(self) -> int:
        """Points inside the manifold: k |M| / |B(r)| (boundary ignored)."""
        return count_for_neighbours(self.points_per_neighbourhood, self.radius, self.manifold)


def fine_mesh(manifold, radius, *, points_per_neighbourhood=200, rng=None,
              method="jittered", line_of_sight=None, weights="voronoi", period=1.0,
              memory_limit=DEFAULT_MEMORY_LIMIT, jitter=0.5, conform=True,
              anchors=()) -> Medium:
    """A quasi-uniform Medium filling the manifold.

    Args:
        manifold: a ``proto_ref.space.Manifold``.
        radius: communication range r (> 0).
        points_per_neighbourhood: target expected neighbourhood size k; the
            mesh has about k |M| / |B(r)| points.
        rng: ``numpy.random.Generator`` (None: a fixed seed, 0).
        method: "jittered" (lattice, each point displaced within its cell),
            "halton" or "sobol" (scrambled low-discrepancy sequences).
        line_of_sight: cut edges that cross obstacles or leave the manifold;
            None means "when the manifold is not convex", so the continuum's
            geodesics are the mesh's.
        weights: "voronoi" or "mit".
        period: seconds per round.
        memory_limit: bytes the mesh may take (estimated before allocating).
        jitter: displacement of a lattice point within its cell, as a
            fraction of the cell (1 = anywhere in the cell). 0.5 keeps the
            mesh even; graph distances on it are closer to Euclidean.
        conform: in 2D non-convex manifolds, put points on the reflex
            corners (obstacle corners), where geodesics bend.
        anchors: callables ``spacing -> (m, dim) points`` the mesh must
            hold, e.g. ``region_boundary(region)`` for a sensor region: a
            region's edge then lies on mesh points, so a point just outside
            a source is not a whole mesh gap from the source's nearest
            point (that gap is otherwise the reference's largest error).
            Called again with the finer spacing on ``refine``.
    """
    jitter = float(jitter)
    if not 0.0 <= jitter <= 1.0:
        raise ScenarioError(f"jitter must be in [0, 1], got {jitter}", key="jitter")
    spec = MeshSpec(manifold, check_radius(radius), _check_k(points_per_neighbourhood),
                    _check_method(method), line_of_sight, weights, period, memory_limit,
                    jitter, bool(conform), tuple(anchors))
    return build(spec, rng)


def build(spec: MeshSpec, rng=None) -> Medium:
    """The mesh of a spec, drawn with rng."""
    rng = np.random.default_rng(0) if rng is None else rng
    if not isinstance(rng, np.random.Generator):
        raise ScenarioError("rng must be a numpy.random.Generator", key="rng")
    _check_memory(spec)
    points = _points(spec, rng)
    if points.shape[0] == 0:
        raise ScenarioError("the mesh has no points inside the manifold",
                            key="points_per_neighbourhood")
    sight = (not spec.manifold.convex) if spec.line_of_sight is None else bool(spec.line_of_sight)
    try:
        medium = Medium.from_points(points, spec.radius, manifold=spec.manifold,
                                    weights=spec.weights, line_of_sight=sight,
                                    period=spec.period, memory_limit=spec.memory_limit)
    except ScenarioError as exc:
        if exc.key == "radius" and "GiB" in exc.message:
            raise ScenarioError(exc.message, key="points_per_neighbourhood", hint=exc.hint) from None
        raise
    medium.mesh_spec = spec
    return medium


def refine(medium_or_spec, rng=None, factor: float = 2.0) -> Medium:
    """The same mesh at ``factor`` × the points (default ×2), same range."""
    spec = medium_or_spec.mesh_spec if isinstance(medium_or_spec, Medium) else medium_or_spec
    if not isinstance(spec, MeshSpec):
        raise ScenarioError("refine needs a fine mesh (made by fine_mesh) or a MeshSpec",
                            key="mesh")
    finer = replace(spec, points_per_neighbourhood=spec.points_per_neighbourhood * factor)
    return build(finer, rng)


# ---- internals ------------------------------------------------------------------

def _check_k(k) -> float:
    try:
        kf = float(k)
    except (TypeError, ValueError):
        raise ScenarioError(f"points_per_neighbourhood must be a number, got {k!r}",
                            key="points_per_neighbourhood") from None
    if not math.isfinite(kf) or kf < 1:
        raise ScenarioError(f"points_per_neighbourhood must be ≥ 1, got {k!r}",
                            key="points_per_neighbourhood")
    return kf


def _check_method(method) -> str:
    if method not in _METHODS:
        raise ScenarioError(f"unknown mesh method {method!r}; expected one of "
                            f"{', '.join(_METHODS)}", key="method")
    return method


def _box_fraction(manifold) -> float:
    lo, hi = manifold.bounds()
    return float(np.prod(hi - lo)) / float(manifold.measure())


def estimate_bytes(spec: MeshSpec) -> float:
    """Bytes the mesh of ``spec`` takes while built (edges, candidates,
    per-point arrays), estimated before anything is allocated."""
    n = spec.count
    candidates = n * _box_fraction(spec.manifold)
    return (n * spec.points_per_neighbourhood * edge_bytes(spec.manifold.dim)
            + candidates * 8 * spec.manifold.dim * 3 + n * _POINT_BYTES)


def _check_memory(spec: MeshSpec) -> None:
    n = spec.count
    need = estimate_bytes(spec)
    if need > spec.memory_limit:
        raise ScenarioError(
            f"a mesh of {n:,} points at {spec.points_per_neighbourhood:g} per "
            f"neighbourhood needs about {need / 2 ** 30:.1f} GiB, over the "
            f"{spec.memory_limit / 2 ** 30:.1f} GiB limit", key="points_per_neighbourhood",
            hint="lower points_per_neighbourhood or raise memory_limit")


def _lattice_counts(width: np.ndarray, cells: float) -> np.ndarray:
    """Cells per axis, nearly square, whose product is nearest ``cells``.

    Rounding every axis of a cubic lattice alike can miss the count by
    (1 ± 1/2k)^d; choosing floor or ceil per axis over a scan of the
    spacing keeps the cells within one step of square and fixes the total.
    """
    from itertools import product
    d = width.shape[0]
    h0 = (float(np.prod(width)) / cells) ** (1.0 / d)
    best, best_err = None, np.inf
    for scale in np.linspace(0.9, 1.1, 41):
        raw = width / (h0 * scale)
        for pick in product((np.floor, np.ceil), repeat=d):
            counts = np.maximum(1, [f(x) for f, x in zip(pick, raw)]).astype(int)
            aspect = np.max(width / counts) / np.min(width / counts) if d > 1 else 1.0
            err = abs(float(np.prod(counts)) - cells) / cells + 0.05 * (aspect - 1.0)
            if err < best_err:
                best, best_err = counts, err
    return best


def _points(spec: MeshSpec, rng) -> np.ndarray:
    m = spec.manifold
    n = spec.count
    lo, hi = m.bounds()
    if spec.method == "jittered":
        # Spacing from the measure, so about n lattice cells fall inside M.
        counts = _lattice_counts(hi - lo, n * _box_fraction(m))
        cell = (hi - lo) / counts
        axes = [np.arange(c) for c in counts]
        idx = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, m.dim)
        offset = 0.5 + spec.jitter * (rng.random(idx.shape) - 0.5)
        pts = lo + (idx + offset) * cell
    else:
        from scipy.stats import qmc
        total = int(math.ceil(n * _box_fraction(m)))
        seed = int(rng.integers(2 ** 63))
        if spec.method == "halton":
            unit = qmc.Halton(m.dim, scramble=True, seed=seed).random(total)
        else:
            # Sobol' balance needs a power of two; its prefix stays low-discrepancy.
            power = max(0, int(math.ceil(math.log2(max(total, 1)))))
            unit = qmc.Sobol(m.dim, scramble=True, seed=seed).random_base2(power)[:total]
        pts = lo + unit * (hi - lo)
    pts = pts[m.contains(pts)]
    spacing = (m.measure() / max(n, 1)) ** (1.0 / m.dim)
    if spec.conform:
        pts = _conform(pts, m, spacing)
    if spec.anchors:
        pts = _anchor(pts, m, spec.anchors, spacing)
    return pts


def region_boundary(region, geometry=None):
    """An anchor for ``fine_mesh``: points along a 2D region's edge.

    ``region`` has ``contains(points)``; its outline is ``geometry`` (a
    shapely geometry) or, by default, ``region.shape()`` as the manifolds of
    ``space`` have it. The points are spaced about one mesh spacing apart
    and nudged inside the region by 1e-9 of the spacing, so the region's
    sensor reads true on them.
    """
    def points(spacing: float) -> np.ndarray:
        import shapely

        geom = geometry if geometry is not None else region.shape()
        lines = getattr(geom.boundary, "geoms", [geom.boundary])
        out = []
        for line in lines:
            k = max(int(math.ceil(line.length / spacing)), 3)
            at = shapely.line_interpolate_point(line, np.linspace(0, line.length, k,
                                                                  endpoint=False))
            xy = shapely.get_coordinates(at)
            inward = np.asarray(geom.representative_point().coords[0]) - xy
            norm = np.maximum(np.linalg.norm(inward, axis=1, keepdims=True), 1e-300)
            out.append(xy + 1e-9 * spacing * inward / norm)
        pts = np.vstack(out) if out else np.zeros((0, 2))
        return pts[region.contains(pts)]
    return points


def _anchor(pts: np.ndarray, manifold, anchors, spacing: float) -> np.ndarray:
    """Add the anchors' points (inside the manifold); lattice points closer
    than half a spacing to one give way, so the density stays even."""
    extra = [np.asarray(a(spacing), dtype=float).reshape(-1, manifold.dim) for a in anchors]
    extra = np.vstack(extra) if extra else np.zeros((0, manifold.dim))
    extra = extra[manifold.contains(extra)] if extra.shape[0] else extra
    if extra.shape[0] == 0:
        return pts
    from scipy.spatial import cKDTree
    d, _ = cKDTree(extra).query(pts, k=1)
    return np.vstack([pts[d >= 0.5 * spacing], extra])


def _conform(pts: np.ndarray, manifold, spacing: float) -> np.ndarray:
    """Put mesh points on the reflex corners of a planar manifold.

    Geodesics bend exactly at those corners (around obstacles and holes);
    a mesh point there lets graph paths bend there too instead of detouring
    by up to a spacing at every corner. A lattice point closer than half a
    spacing to a corner gives way, so the density stays even.
    """
    if manifold.dim != 2 or manifold.convex:
        return pts
    corners = reflex_vertices(manifold.shape())
    corners = corners[manifold.contains(corners)] if corners.shape[0] else corners
    if corners.shape[0] == 0:
        return pts
    from scipy.spatial import cKDTree
    d, _ = cKDTree(corners).query(pts, k=1)
    return np.vstack([pts[d >= 0.5 * spacing], corners])
