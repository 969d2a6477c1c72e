"""Voronoi measure weights: the share of space each point stands for.

The weight of a point x of a set P with communication range r is the
measure of (Voronoi cell of x in P) ∩ (ball of radius r/2 around x) ∩ M —
the paper's half-range mapping (Sect. 2.2, Figs. 3–4). The weights of all
points sum to the measure of M ∩ (union of half-range balls), the space
the set approximates well.

* 1D: exact (interval arithmetic).
* 2D: exact for polygonal manifolds: cells from the Delaunay triangulation,
  clipped to M with shapely where the half-range disk reaches M's
  boundary, and intersected with the disk in closed form (signed
  triangle ∩ disk areas summed over cell edges). Curved manifold
  boundaries (disks) are 256-gons: relative error ≤ 1e-4 on boundary cells.
* 3D, convex manifold (box, ball) or none: a cell whose vertices all lie
  within r/2 of its site and inside M (every interior cell of a fine mesh)
  is a convex polyhedron inside its ball: its volume is exact, from the
  Delaunay triangulation (``density/cells3d.py``). The other cells are
  convex and star-shaped from the site, so V = ∫ ρ(u)³/3 dΩ with the exact
  ray extent ρ(u) (bisector planes, the half-range sphere, M's boundary),
  integrated over ``samples_3d`` Fibonacci-sphere directions: with the
  default 1000 the relative error of such a weight is ≈ 5e-4 rms and
  about 1 % at worst (cells barely cut by the sphere), of a sum ≈ 1e-5.
* 3D, non-convex manifold (obstacles, unions): a lattice estimate. Points
  of one global, randomly offset (fixed seed) cubic lattice of spacing
  h ≈ r / (6·samples_3d/π)^(1/3) are assigned to their nearest site; a
  site's weight is h³ × its lattice points within r/2 and inside M. Each
  lattice point counts once, so the weights sum to the lattice estimate of
  the covered volume (≈ 1e-3 relative); one weight is within a few %.

Coincident points split their common weight equally.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import Delaunay, Voronoi, cKDTree

from proto_ref.language.errors import ScenarioError
from proto_ref.space import geometry as geo

_LATTICE_SEED = 20240613


def _check_radius(radius) -> float:
    return geo.positive(radius, "radius")


def _as_positions(positions, manifold) -> np.ndarray:
    p = np.asarray(positions, dtype=float)
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2 or p.shape[1] not in (1, 2, 3):
        raise ScenarioError(f"positions must be (n, d) with d = 1, 2 or 3, got {p.shape}",
                            key="positions")
    if manifold is not None and manifold.dim != p.shape[1]:
        raise ScenarioError(f"positions are {p.shape[1]}-dimensional, the manifold "
                            f"{manifold.dim}-dimensional", key="positions")
    return p


def voronoi_weights(positions, radius, manifold=None, *, samples_3d: int = 1000) -> np.ndarray:
    """Measure of Voronoi cell ∩ ball(r/2) ∩ manifold for each point.

    Args:
        positions: (n, d) points, d = 1, 2 or 3.
        radius: communication range r (> 0).
        manifold: a ``proto_ref.space.Manifold``, or None for the union of
            the half-range balls (then the weight is cell ∩ ball).
        samples_3d: lattice points per half-range ball in 3D (accuracy).

    Returns:
        (n,) float64 weights.
    """
    r = _check_radius(radius)
    pts = _as_positions(positions, manifold)
    n, d = pts.shape
    if n == 0:
        return np.zeros(0)
    uniq, inverse, mult = _merge_coincident(pts, r)
    if d == 1:
        w = _weights_1d(uniq[:, 0], r, manifold)
    elif d == 2:
        w = _weights_2d(uniq, r, manifold)
    else:
        w = _weights_3d(uniq, r, manifold, samples_3d)
    return (w / mult)[inverse]


def _merge_coincident(pts: np.ndarray, r: float):
    """Sites closer than 1e-9 r count as one (they split its weight).

    Near-coincident sites make circumcentres ill-conditioned; merging
    changes a weight by at most a sliver of width 1e-9 r.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    uniq, inverse, mult = np.unique(pts, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    close = cKDTree(uniq).query_pairs(1e-9 * r, output_type="ndarray")
    if close.shape[0] == 0:
        return uniq, inverse, mult
    m = uniq.shape[0]
    graph = coo_matrix((np.ones(close.shape[0]), (close[:, 0], close[:, 1])), shape=(m, m))
    _, label = connected_components(graph, directed=False)
    first = np.unique(label, return_index=True)[1]
    group_mult = np.bincount(label, weights=mult)
    return uniq[first], label[inverse], group_mult


# ---- 1D -----------------------------------------------------------------------

def _manifold_intervals(manifold) -> list[tuple[float, float]]:
    from proto_ref.space.manifold import Obstructed, Union, _intervals_of, _subtract
    if isinstance(manifold, Obstructed):
        return _subtract(_manifold_intervals(manifold.base),
                         _intervals_of(Union(manifold.obstacles)))
    return _intervals_of(manifold)


def _weights_1d(x: np.ndarray, r: float, manifold) -> np.ndarray:
    # x is sorted and unique (np.unique).
    mid = 0.5 * (x[1:] + x[:-1])
    left = np.maximum(np.concatenate([[-np.inf], mid]), x - r / 2)
    right = np.minimum(np.concatenate([mid, [np.inf]]), x + r / 2)
    if manifold is None:
        return right - left
    w = np.zeros_like(x)
    for lo, hi in _manifold_intervals(manifold):
        w += np.maximum(np.minimum(right, hi) - np.maximum(left, lo), 0.0)
    return w


# ---- 2D -----------------------------------------------------------------------

def _voronoi_rings(pts: np.ndarray, r: float):
    """Voronoi cells of pts as rings: (vertex coords, owner per vertex, lengths).

    Built from the Delaunay triangulation (half the cost of qhull's Voronoi
    here): a cell's vertices are the circumcentres of the triangles around
    its site, in angular order about the site (the cell is convex and holds
    it). Four far-away guard sites make every real cell bounded.
    """
    n = pts.shape[0]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c = 0.5 * (lo + hi)
    far = 10.0 * (float(np.max(hi - lo)) + r) + 1.0
    guards = c + far * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
    allp = np.vstack([pts, guards])
    tri = Delaunay(allp)
    if tri.coplanar.shape[0]:
        return _voronoi_rings_qhull(allp, n)
    s = tri.simplices
    a, b, cc = allp[s[:, 0]], allp[s[:, 1]] - allp[s[:, 0]], allp[s[:, 2]] - allp[s[:, 0]]
    bb, cs = np.einsum("ij,ij->i", b, b), np.einsum("ij,ij->i", cc, cc)
    d = 2.0 * (b[:, 0] * cc[:, 1] - b[:, 1] * cc[:, 0])
    centre = a + np.stack([cc[:, 1] * bb - b[:, 1] * cs, b[:, 0] * cs - cc[:, 0] * bb], axis=1) / d[:, None]
    site = s.ravel()
    t = np.repeat(np.arange(s.shape[0]), 3)
    keep = site < n
    site, t = site[keep], t[keep]
    angle = np.arctan2(centre[t, 1] - pts[site, 1], centre[t, 0] - pts[site, 0])
    order = np.lexsort((angle, site))
    site, t = site[order], t[order]
    lengths = np.bincount(site, minlength=n)
    if np.any(lengths < 3):
        return _voronoi_rings_qhull(allp, n)
    return centre[t], site, lengths


def _voronoi_rings_qhull(allp: np.ndarray, n: int):
    """The same rings from qhull's Voronoi (degenerate inputs)."""
    vor = Voronoi(allp)
    regions = [vor.regions[k] for k in vor.point_region[:n]]
    lengths = np.fromiter((len(g) for g in regions), dtype=np.int64, count=n)
    if np.any(lengths < 3) or any(-1 in g for g in regions):
        raise AssertionError("unbounded Voronoi cell despite guard sites")
    flat = np.fromiter((v for g in regions for v in g), dtype=np.int64, count=int(lengths.sum()))
    return vor.vertices[flat], np.repeat(np.arange(n), lengths), lengths


def _weights_2d(pts: np.ndarray, r: float, manifold) -> np.ndarray:
    n = pts.shape[0]
    half = r / 2.0
    if n == 1:
        import shapely
        square = shapely.box(pts[0, 0] - r, pts[0, 1] - r, pts[0, 0] + r, pts[0, 1] + r)
        if manifold is None:
            return np.array([math.pi * half * half])
        geom = square.intersection(manifold.shape())
        return geo.disk_area_in_geoms(pts, half, np.array([geom], dtype=object))
    coords, owner, lengths = _voronoi_rings(pts, r)
    # Edges of each (convex, simple) cell: vertex k → vertex k+1 cyclically.
    start = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    nxt = np.arange(coords.shape[0]) + 1
    ends = start + lengths - 1
    nxt[ends] = start
    areas = geo.disk_edge_areas(pts[owner], half, coords, coords[nxt])
    w = np.abs(np.bincount(owner, weights=areas, minlength=n))
    if manifold is None:
        return w
    import shapely
    shape = manifold.shape()
    shapely.prepare(shape)
    boxes = shapely.box(pts[:, 0] - half, pts[:, 1] - half, pts[:, 0] + half, pts[:, 1] + half)
    cut = ~shapely.contains(shape, boxes)
    if cut.any():
        idx = np.flatnonzero(cut)
        sel = np.isin(owner, idx)
        ring_coords = coords[sel]
        ring_owner = owner[sel]
        # Close each ring (repeat its first vertex) for shapely's ragged layout.
        first = np.flatnonzero(np.r_[True, ring_owner[1:] != ring_owner[:-1]])
        closed = np.insert(ring_coords, np.r_[first[1:], len(ring_coords)],
                           ring_coords[first], axis=0)
        counts = lengths[idx] + 1
        offsets = (np.r_[0, np.cumsum(counts)], np.arange(len(idx) + 1))
        cells = shapely.from_ragged_array(shapely.GeometryType.POLYGON, closed, offsets)
        cells = shapely.intersection(cells, boxes[idx])
        cells = shapely.intersection(cells, shape)
        w[idx] = geo.disk_area_in_geoms(pts[idx], half, cells)
    return w


# ---- 3D -----------------------------------------------------------------------

def _weights_3d(pts: np.ndarray, r: float, manifold, samples: int) -> np.ndarray:
    if not (manifold is None or (manifold.convex and bool(manifold.contains(pts).all()))):
        return _weights_3d_lattice(pts, r, manifold, samples)
    if pts.shape[0] < 5:
        return _weights_3d_rays(pts, r, manifold, samples)
    from proto_ref.density.cells3d import Triangulation3D
    tri = Triangulation3D(pts, r)
    if tri.degenerate:
        return _weights_3d_rays(pts, r, manifold, samples)
    # Cells inside their half-range ball (and M) are exact polyhedra; the
    # rest (sparse or boundary points) go to the ray quadrature.
    inner = tri.inner_cells(r, manifold)
    w = tri.cell_volumes(inner)
    rest = ~inner
    if rest.any():
        pairs = tri.edges()
        d = np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1)
        w[rest] = _weights_3d_rays(pts, r, manifold, samples, rows=np.flatnonzero(rest),
                                   pairs=pairs[d < r])
    return w


def _weights_3d_lattice(pts: np.ndarray, r: float, manifold, samples: int) -> np.ndarray:
    """Lattice estimate for non-convex 3D manifolds (obstacles, unions)."""
    n = pts.shape[0]
    half = r / 2.0
    m = max(4, int(round((6.0 * samples / math.pi) ** (1.0 / 3.0))))
    h = r / m
    offset = np.random.default_rng(_LATTICE_SEED).random(3)
    span = np.arange(m + 2)
    stencil = np.stack(np.meshgrid(span, span, span, indexing="ij"), axis=-1).reshape(-1, 3)
    tree = cKDTree(pts)
    counts = np.zeros(n)
    chunk = max(1, 4_000_000 // stencil.shape[0])
    for s in range(0, n, chunk):
        x = pts[s:s + chunk]
        base = np.floor((x - half) / h - offset)
        y = (base[:, None, :] + stencil[None, :, :] + offset) * h      # (c, S, 3)
        own = np.repeat(np.arange(s, s + x.shape[0]), stencil.shape[0])
        y = y.reshape(-1, 3)
        keep = np.einsum("ij,ij->i", y - pts[own], y - pts[own]) <= half * half
        y, own = y[keep], own[keep]
        if manifold is not None:
            inside = manifold.contains(y)
            y, own = y[inside], own[inside]
        _, nearest = tree.query(y, k=1, workers=-1)
        mine = nearest == own
        counts += np.bincount(own[mine], minlength=n)
    return counts * h ** 3


def _sphere_directions(n_dirs: int) -> np.ndarray:
    """Fibonacci-sphere directions: an equal-weight quadrature of the sphere."""
    k = np.arange(n_dirs) + 0.5
    z = 1.0 - 2.0 * k / n_dirs
    phi = math.pi * (1.0 + math.sqrt(5.0)) * k
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)


def _neighbour_pairs_3d(pts: np.ndarray, r: float) -> np.ndarray:
    """Pairs whose Voronoi cells share a facet and lie within r of each other.

    Only those bisectors can cut a half-range ball. Falls back to every pair
    within r when qhull cannot triangulate (too few points).
    """
    n = pts.shape[0]
    if n >= 5:
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        far = 10.0 * (float(np.max(hi - lo)) + r) + 1.0
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
        try:
            vor = Voronoi(np.vstack([pts, 0.5 * (lo + hi) + far * corners]))
            pairs = vor.ridge_points
            pairs = pairs[(pairs < n).all(axis=1)]
            d = np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1)
            return pairs[d < r]
        except Exception:  # qhull degeneracy: the brute-force pairs are still exact
            pass
    return cKDTree(pts).query_pairs(r, output_type="ndarray")


def _padded_neighbours(pts: np.ndarray, r: float, pairs=None, rows=None):
    """Offsets to the relevant neighbours of ``rows``, as (len(rows), kmax, 3) zero-padded."""
    pairs = (_neighbour_pairs_3d(pts, r) if pairs is None else pairs).reshape(-1, 2)
    rows = np.arange(pts.shape[0]) if rows is None else rows
    n = rows.shape[0]
    slot_of = np.full(pts.shape[0], -1)
    slot_of[rows] = np.arange(n)
    src = np.concatenate([pairs[:, 0], pairs[:, 1]])
    dst = np.concatenate([pairs[:, 1], pairs[:, 0]])
    mine = slot_of[src] >= 0
    src, dst = src[mine], dst[mine]
    order = np.argsort(src, kind="stable")
    src, dst = src[order], dst[order]
    row = slot_of[src]
    counts = np.bincount(row, minlength=n)
    kmax = int(counts.max()) if src.size else 0
    slot = np.arange(src.shape[0]) - np.repeat(np.cumsum(counts) - counts, counts)
    off = np.zeros((n, max(kmax, 1), 3))
    off[row, slot] = pts[dst] - pts[src]
    return off


def _weights_3d_rays(pts: np.ndarray, r: float, manifold, n_dirs: int, rows=None,
                     pairs=None) -> np.ndarray:
    """Star-shaped quadrature: V = ∫_S² ρ(u)³/3 dΩ, ρ the exact ray extent.

    cell ∩ ball ∩ M is convex and contains the site when M is convex, so
    along each direction u it extends to ρ(u) = min(r/2, exit from M,
    min_j |z_j - x|² / (2 u·(z_j - x))) over the neighbours z_j with
    u·(z_j - x) > 0. Written as ρ = 1 / max(2/r, max_j u·g_j) with
    g_j = 2 (z_j - x) / |z_j - x|², it is one matrix product per chunk; a
    box manifold adds its six faces as further planes.
    """
    from proto_ref.space.manifold import Box
    rows = np.arange(pts.shape[0]) if rows is None else rows
    off = _padded_neighbours(pts, r, pairs, rows)
    pts = pts[rows]
    n = pts.shape[0]
    half = r / 2.0
    dirs = _sphere_directions(n_dirs)
    sq = np.einsum("nkd,nkd->nk", off, off)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(sq[..., None] > 0, 2.0 * off / sq[..., None], 0.0)
    planar_box = isinstance(manifold, Box)
    if planar_box:
        # Face planes: distance along the outward normal, floored so a site on
        # a face gives a huge (finite) slope instead of inf·0 = nan.
        floor = 1e-12 * r
        up = 1.0 / np.maximum(manifold.hi - pts, floor)
        down = -1.0 / np.maximum(pts - manifold.lo, floor)
        faces = np.concatenate([up[:, None, :] * np.eye(3)[None], down[:, None, :] * np.eye(3)[None]],
                               axis=1)
        g = np.concatenate([g, faces], axis=1)
    out = np.empty(n)
    chunk = max(1, 8_000_000 // (n_dirs * g.shape[1]))
    for s in range(0, n, chunk):
        slope = np.matmul(g[s:s + chunk], dirs.T).max(axis=1)        # (c, N)
        t = 1.0 / np.maximum(slope, 1.0 / half)
        if manifold is not None and not planar_box:
            c = t.shape[0]
            x = np.repeat(pts[s:s + chunk], n_dirs, axis=0)
            far = x + half * np.tile(dirs, (c, 1))
            _, t1 = manifold.segment_interval(x, far)
            t = np.minimum(t, (np.maximum(t1, 0.0) * half).reshape(t.shape))
        out[s:s + chunk] = (4.0 * math.pi / n_dirs) * (t ** 3).sum(axis=1) / 3.0
    return out
