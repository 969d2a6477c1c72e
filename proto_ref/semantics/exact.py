"""Closed-form continuum answers, to check the fine-mesh reference against.

* ``distance_to_region`` — the geodesic distance in the manifold M from
  each point to a source region: Euclidean when M is convex; around
  polygonal holes and obstacles (2D) by the visibility graph of M's
  reflex vertices (shortest paths bend only there) and Dijkstra
  (``scipy.sparse.csgraph``); inf on components without the region.
* ``dilate`` — distance < d; ``broadcast`` — the value of the nearest
  source; ``int_hood_one`` — |B(x, r) ∩ M|, what ``(int-hood 1)`` tends
  to; ``gradient`` — the gradient of an analytic field (sympy).

Regions are a ``Manifold`` (e.g. a ``Disk``), a boolean mask over the
query points, or an (s, d) array of source points. A manifold region is
taken as R ∩ M and should be convex there (a disk or box clear of
obstacles): the last leg of a geodesic then ends at the nearest point of R.
Curved boundaries (disks) enter the 2D visibility computations as
256-gons (distance error ≤ 1e-4 r).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from proto_ref.language.errors import ScenarioError
from proto_ref.space import geometry as geo
from proto_ref.space.manifold import (Ball, Box, Disk, Interval, Manifold, Obstructed, Polygon,
                                      Union, as_points)

# k nearest sources tried for direct visibility before the exhaustive pass.
_K_NEAREST = 16


# ---- regions ---------------------------------------------------------------------

def _region_sources(points: np.ndarray, region, dim: int):
    """('manifold', R) or ('points', S) for the three ways to give a region."""
    if isinstance(region, Manifold):
        if region.dim != dim:
            raise ScenarioError(f"the region is {region.dim}-dimensional, the points {dim}",
                                key="region")
        return "manifold", region
    arr = np.asarray(region)
    if arr.dtype == bool and arr.ndim == 1:
        if arr.shape[0] != points.shape[0]:
            raise ScenarioError(f"region mask has {arr.shape[0]} entries for "
                                f"{points.shape[0]} points", key="region")
        return "points", points[arr]
    return "points", as_points(np.asarray(region, dtype=float), dim)


def _clip_region(region: Manifold, manifold: Manifold) -> Manifold:
    """R ∩ M where it matters (2D): a region sticking out of M, or into obstacles."""
    if manifold.dim != 2:
        return region
    lo, hi = region.bounds()
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    if manifold.convex and manifold.contains(corners).all():
        return region
    if manifold.shape().contains(region.shape()):
        return region
    piece = region.shape().intersection(manifold.shape())
    if piece.is_empty:
        return None
    return Polygon.from_geometry(piece)


def _nearest_on_region(region: Manifold, points: np.ndarray) -> np.ndarray:
    """The nearest point of a (2D) region to each point (the point itself inside)."""
    if isinstance(region, Disk):
        v = points - region.center
        norm = np.linalg.norm(v, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            q = region.center + region.r * np.where(norm > 0, v / norm, 0.0)
        return np.where(norm <= region.r, points, q)
    if isinstance(region, Box):
        return np.clip(points, region.lo, region.hi)
    import shapely
    lines = shapely.shortest_line(region.shape(), shapely.points(points))
    return shapely.get_coordinates(lines).reshape(-1, 2, 2)[:, 0, :]


# ---- visibility in 2D --------------------------------------------------------------

class _Sight:
    """Exact segment visibility in a 2D manifold with a polygonal boundary."""

    def __init__(self, manifold: Manifold):
        self.manifold = manifold
        self.e0, self.e1, self.edge_ring = geo.oriented_edges(manifold.shape())
        self.reflex = geo.reflex_vertices(manifold.shape())

    def visible(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Segments that cross no boundary edge and whose midpoint is in M.

        Touching the boundary (running along an edge, grazing a corner) is
        allowed: that is how geodesics pass obstacles.
        """
        if a.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        mid_in = self.manifold.contains(0.5 * (a + b))
        return mid_in & ~geo.segments_cross_edges(a, b, self.e0, self.e1)


# ---- geodesic distance ---------------------------------------------------------------

def distance_to_region(points, region, manifold: Manifold) -> np.ndarray:
    """Geodesic distance in the manifold from each point to the region (inf if unreachable).

    Args:
        points: (n, d) query points (inside the manifold).
        region: a ``Manifold``, a bool mask over ``points``, or (s, d) sources.
        manifold: the space; holes and obstacles are walked around.
    """
    return _geodesic(points, region, manifold)[0]


def distance_to(manifold: Manifold, region, points) -> np.ndarray:
    """``distance_to_region`` with the manifold first (the reference tests' order)."""
    return distance_to_region(points, region, manifold)


def dilate(points, region, manifold: Manifold, d: float) -> np.ndarray:
    """(n,) bool: the points within geodesic distance < d of the region."""
    return distance_to_region(points, region, manifold) < float(d)


def broadcast(points, sources, values, manifold: Manifold) -> np.ndarray:
    """The value of the geodesically nearest source at each point (nan if none).

    Args:
        points: (n, d) query points.
        sources: bool mask over points, or (s, d) source points.
        values: (s,) or (s, k) values of the sources (for a mask: over all
            points, or over the sources only).
    """
    pts = as_points(points, manifold.dim)
    kind, src = _region_sources(pts, sources, manifold.dim)
    if kind != "points":
        raise ScenarioError("broadcast needs source points or a mask", key="sources")
    vals = np.asarray(values, dtype=float)
    mask = np.asarray(sources)
    if mask.dtype == bool and vals.shape[0] == pts.shape[0]:
        vals = vals[mask]
    if vals.shape[0] != src.shape[0]:
        raise ScenarioError(f"{vals.shape[0]} values for {src.shape[0]} sources", key="values")
    _, idx = _geodesic(pts, src, manifold)
    out = np.full((pts.shape[0],) + vals.shape[1:], np.nan)
    ok = idx >= 0
    out[ok] = vals[idx[ok]]
    return out


def _geodesic(points, region, manifold: Manifold):
    """(distance, nearest source index or -1) per point."""
    pts = as_points(points, manifold.dim)
    kind, src = _region_sources(pts, region, manifold.dim)
    n = pts.shape[0]
    if kind == "manifold":
        src = _clip_region(src, manifold)
        if src is None:
            return np.full(n, np.inf), np.full(n, -1)
    elif src.shape[0] == 0:
        return np.full(n, np.inf), np.full(n, -1)
    if manifold.convex:
        return _euclidean(pts, kind, src)
    if manifold.dim == 1:
        return _geodesic_1d(pts, kind, src, manifold)
    if manifold.dim == 2:
        return _geodesic_2d(pts, kind, src, manifold)
    return _geodesic_3d(pts, kind, src, manifold)


def _euclidean(pts, kind, src):
    if kind == "manifold":
        d = src.distance(pts)
        return d, np.full(pts.shape[0], -1)
    d, idx = cKDTree(src).query(pts, k=1)
    return d, idx


def _geodesic_1d(pts, kind, src, manifold):
    labels = manifold.component_labels(pts)
    dist = np.full(pts.shape[0], np.inf)
    idx = np.full(pts.shape[0], -1)
    if kind == "manifold":
        # Sources: region ∩ M, as sample-free intervals per component.
        from proto_ref.space.manifold import _intervals_of, _subtract
        spans = _intervals_of(manifold.base) if isinstance(manifold, Obstructed) else \
            _intervals_of(manifold)
        if isinstance(manifold, Obstructed):
            spans = _subtract(spans, _intervals_of(Union(manifold.obstacles)))
        rlo, rhi = float(src.bounds()[0][0]), float(src.bounds()[1][0])
        x = pts[:, 0]
        for lo, hi in spans:
            a, b = max(lo, rlo), min(hi, rhi)
            if a > b:
                continue
            here = (x >= lo) & (x <= hi)
            dist[here] = np.minimum(dist[here], np.maximum(np.maximum(a - x[here], x[here] - b), 0))
        return dist, idx
    src_labels = manifold.component_labels(src)
    for c in np.unique(labels[labels >= 0]):
        s = np.flatnonzero(src_labels == c)
        here = labels == c
        if s.size == 0:
            continue
        d, k = cKDTree(src[s]).query(pts[here], k=1)
        dist[here], idx[here] = d, s[k]
    return dist, idx


def _geodesic_3d(pts, kind, src, manifold):
    if not (isinstance(manifold, Union) and all(p.convex for p in manifold.parts)
            and manifold._touch.sum() == len(manifold.parts)):
        raise ScenarioError("exact geodesic distance in 3D needs a convex manifold or a union "
                            "of disjoint convex parts", key="manifold")
    labels = manifold.component_labels(pts)
    dist = np.full(pts.shape[0], np.inf)
    idx = np.full(pts.shape[0], -1)
    for c in range(len(manifold.parts)):
        here = labels == c
        part = manifold.parts[c]
        if kind == "manifold":
            inside = part.contains(pts[here]) & src.contains(pts[here])
            # The region inside a convex part is taken to be convex there.
            if not _regions_meet(src, part):
                continue
            dist[here] = np.where(inside, 0.0, src.distance(pts[here]))
            continue
        s = np.flatnonzero(part.contains(src))
        if s.size:
            d, k = cKDTree(src[s]).query(pts[here], k=1)
            dist[here], idx[here] = d, s[k]
    return dist, idx


def _regions_meet(a: Manifold, b: Manifold) -> bool:
    from proto_ref.space.manifold import _parts_touch
    return _parts_touch(a, b)


def _geodesic_2d(pts, kind, src, manifold):
    sight = _Sight(manifold)
    V = sight.reflex
    n, nv = pts.shape[0], V.shape[0]
    # Direct legs to the sources, for vertices and query points alike.
    d0_v, s0_v = _direct(V, kind, src, sight)
    d_p, s_p = _direct(pts, kind, src, sight)
    if nv == 0:
        return d_p, s_p
    # Visibility graph over the reflex vertices, plus a virtual source node
    # (index nv) joined to every vertex by its direct leg. Weights are
    # shifted by 1 so a zero-length leg stays an edge.
    ii, jj = np.triu_indices(nv, k=1)
    vis = sight.visible(V[ii], V[jj])
    ii, jj = ii[vis], jj[vis]
    w = np.linalg.norm(V[ii] - V[jj], axis=1)
    reach = np.isfinite(d0_v)
    rows = np.concatenate([ii, jj, np.full(reach.sum(), nv)])
    cols = np.concatenate([jj, ii, np.flatnonzero(reach)])
    data = np.concatenate([w + 1e-300, w + 1e-300, d0_v[reach] + 1.0])
    graph = csr_matrix((data, (rows, cols)), shape=(nv + 1, nv + 1))
    dist, pred = dijkstra(graph, directed=True, indices=nv, return_predecessors=True)
    dv = dist[:nv] - 1.0
    root = _roots(pred[:nv], nv)
    sv = np.where(root >= 0, s0_v[np.maximum(root, 0)], -1)
    # Query points: direct, or to a visible reflex vertex and on from there.
    best, best_src = d_p.copy(), s_p.copy()
    step = max(1, 2_000_000 // max(nv, 1))
    for s in range(0, n, step):
        p = pts[s:s + step]
        m = p.shape[0]
        a = np.repeat(p, nv, axis=0)
        b = np.tile(V, (m, 1))
        ok = sight.visible(a, b).reshape(m, nv)
        via = np.where(ok, np.linalg.norm(a - b, axis=1).reshape(m, nv) + dv[None, :], np.inf)
        k = np.argmin(via, axis=1)
        d = via[np.arange(m), k]
        better = d < best[s:s + step]
        best[s:s + step] = np.where(better, d, best[s:s + step])
        best_src[s:s + step] = np.where(better, sv[k], best_src[s:s + step])
    return best, best_src


def _roots(pred: np.ndarray, virtual: int) -> np.ndarray:
    """For each vertex, the first vertex after the virtual source on its path."""
    node = np.arange(pred.shape[0])
    root = np.where(pred == virtual, node, np.where(pred < 0, -1, pred))
    settled = (pred == virtual) | (pred < 0)
    for _ in range(pred.shape[0]):
        if settled.all():
            break
        up = pred[root[~settled]]
        fin = up == virtual
        idx = np.flatnonzero(~settled)
        root[idx[~fin]] = up[~fin]
        settled[idx[fin]] = True
    return root


def _direct(p: np.ndarray, kind, src, sight: _Sight):
    """Straight, unobstructed distance to the region (inf when the leg is blocked)."""
    n = p.shape[0]
    dist = np.full(n, np.inf)
    idx = np.full(n, -1)
    if n == 0:
        return dist, idx
    if kind == "manifold":
        q = _nearest_on_region(src, p)
        ok = sight.visible(p, q) | np.all(q == p, axis=1)
        dist[ok] = np.linalg.norm(p[ok] - q[ok], axis=1)
        return dist, idx
    k = min(_K_NEAREST, src.shape[0])
    dk, ik = cKDTree(src).query(p, k=k)
    dk, ik = dk.reshape(n, k), ik.reshape(n, k)
    ok = sight.visible(np.repeat(p, k, axis=0), src[ik.ravel()]).reshape(n, k)
    ok |= dk == 0
    first = np.argmax(ok, axis=1)
    found = ok[np.arange(n), first]
    dist[found] = dk[found, first[found]]
    idx[found] = ik[found, first[found]]
    rest = np.flatnonzero(~found)
    if rest.size and src.shape[0] > k:
        # Exhaustive pass for the points whose k nearest sources are all hidden.
        step = max(1, 2_000_000 // src.shape[0])
        for s in range(0, rest.size, step):
            r = rest[s:s + step]
            a = np.repeat(p[r], src.shape[0], axis=0)
            b = np.tile(src, (r.size, 1))
            d = np.where(sight.visible(a, b), np.linalg.norm(a - b, axis=1), np.inf)
            d = d.reshape(r.size, -1)
            j = np.argmin(d, axis=1)
            dist[r] = d[np.arange(r.size), j]
            idx[r] = np.where(np.isfinite(dist[r]), j, -1)
    return dist, idx


# ---- (int-hood 1) --------------------------------------------------------------------

def int_hood_one(points, radius, manifold: Manifold, *, quadrature: int = 256) -> np.ndarray:
    """|B(x, r) ∩ M| per point: the continuum value of ``(int-hood 1)``.

    Exact in 1D, for disks and for polygonal 2D manifolds (circle ∩
    polygon in closed form), and for balls; a box in 3D integrates exact
    disk ∩ rectangle slices with Gauss–Legendre (``quadrature`` nodes,
    relative error < 1e-5); other 3D manifolds use scrambled Sobol
    sampling (≈ 1e-3).
    """
    r = float(radius)
    if not r > 0:
        raise ScenarioError(f"radius must be > 0, got {radius!r}", key="radius")
    pts = as_points(points, manifold.dim)
    if manifold.dim == 1:
        from proto_ref.density.voronoi import _manifold_intervals
        x = pts[:, 0]
        out = np.zeros(x.shape[0])
        for lo, hi in _manifold_intervals(manifold):
            out += np.maximum(np.minimum(x + r, hi) - np.maximum(x - r, lo), 0.0)
        return out
    if isinstance(manifold, Disk):
        return geo.lens_area(np.linalg.norm(pts - manifold.center, axis=1), r, manifold.r)
    if manifold.dim == 2:
        return geo.disk_area_in_shape(pts, r, manifold.shape())
    if isinstance(manifold, Ball):
        return geo.ball_lens_volume(np.linalg.norm(pts - manifold.center, axis=1), r, manifold.r)
    if isinstance(manifold, Box):
        return _ball_in_box(pts, r, manifold, quadrature)
    return _ball_in_any(pts, r, manifold)


def _ball_in_box(pts, r, box: Box, nodes: int) -> np.ndarray:
    import shapely
    # z = pz + r sin(theta): slices of radius r cos(theta), dz = r cos(theta) dtheta.
    x, wq = np.polynomial.legendre.leggauss(nodes)
    out = np.zeros(pts.shape[0])
    lo_t = np.arcsin(np.clip((box.lo[2] - pts[:, 2]) / r, -1, 1))
    hi_t = np.arcsin(np.clip((box.hi[2] - pts[:, 2]) / r, -1, 1))
    rect = shapely.box(box.lo[0], box.lo[1], box.hi[0], box.hi[1])
    for xi, wi in zip(x, wq):
        theta = 0.5 * (hi_t - lo_t) * xi + 0.5 * (hi_t + lo_t)
        rho = r * np.cos(theta)
        area = geo.disk_area_in_shape(pts[:, :2], np.maximum(rho, 1e-300), rect)
        out += wi * 0.5 * (hi_t - lo_t) * area * r * np.cos(theta)
    return out


def _ball_in_any(pts, r, manifold, n: int = 2 ** 12) -> np.ndarray:
    from scipy.stats import qmc
    u = qmc.Sobol(3, scramble=True, seed=7).random_base2(int(np.log2(n)))
    cube = (2 * u - 1)
    inball = cube[np.einsum("ij,ij->i", cube, cube) <= 1] * r
    vol = 4.0 / 3.0 * np.pi * r ** 3
    out = np.empty(pts.shape[0])
    for i0 in range(0, pts.shape[0], 256):
        p = pts[i0:i0 + 256]
        y = (p[:, None, :] + inball[None, :, :]).reshape(-1, 3)
        out[i0:i0 + 256] = vol * manifold.contains(y).reshape(p.shape[0], -1).mean(axis=1)
    return out


# ---- analytic fields ------------------------------------------------------------------

def _field_symbols(expr, dim: int, symbols):
    import sympy
    if symbols is not None:
        return list(symbols)
    names = ("x", "y", "z")[:dim]
    return [sympy.Symbol(s) for s in names]


def field(expr, points, symbols=None) -> np.ndarray:
    """Values of an analytic field (sympy expression or string in x, y, z)."""
    import sympy
    pts = np.asarray(points, dtype=float)
    pts = pts[:, None] if pts.ndim == 1 else pts
    e = sympy.sympify(expr)
    syms = _field_symbols(e, pts.shape[1], symbols)
    f = sympy.lambdify(syms, e, "numpy")
    return np.broadcast_to(np.asarray(f(*pts.T), dtype=float), (pts.shape[0],)).copy()


def gradient(expr, points, symbols=None) -> np.ndarray:
    """(n, d) gradient of an analytic field at the points, by symbolic differentiation."""
    import sympy
    pts = np.asarray(points, dtype=float)
    pts = pts[:, None] if pts.ndim == 1 else pts
    e = sympy.sympify(expr)
    syms = _field_symbols(e, pts.shape[1], symbols)
    out = np.empty(pts.shape)
    for k, s in enumerate(syms):
        f = sympy.lambdify(syms, sympy.diff(e, s), "numpy")
        out[:, k] = np.broadcast_to(np.asarray(f(*pts.T), dtype=float), (pts.shape[0],))
    return out
