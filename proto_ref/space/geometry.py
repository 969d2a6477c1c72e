"""Vectorised geometric kernels shared by manifolds, density and exact answers.

Everything here works on whole arrays of segments or points at once (no
per-point Python loops); the helpers are exact up to floating point.
"""

from __future__ import annotations

import math

import numpy as np

# Bound the (segments × edges) temporaries of the crossing test, in elements.
_CHUNK_ELEMENTS = 4_000_000


def ball_measure(radius, dim: int):
    """Length, area or volume of a ball of ``radius`` in R^dim."""
    r = np.asarray(radius, dtype=float)
    if dim == 1:
        return 2.0 * r
    if dim == 2:
        return math.pi * r * r
    if dim == 3:
        return 4.0 / 3.0 * math.pi * r ** 3
    raise ValueError(f"dimension {dim} is not 1, 2 or 3")


def _orient(ax, ay, bx, by, cx, cy):
    """Twice the signed area of triangle abc (> 0 counter-clockwise)."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def segments_cross_edges(a: np.ndarray, b: np.ndarray, e0: np.ndarray,
                         e1: np.ndarray) -> np.ndarray:
    """Whether each segment a[i]→b[i] properly crosses any edge e0[k]→e1[k].

    A proper crossing has both segments' endpoints strictly on opposite
    sides of the other's line; touching and collinear overlaps do not
    count (the interior points of a fine mesh meet them with probability
    zero, and callers that need the degenerate cases use shapely).

    Args:
        a, b: (m, 2) segment endpoints.
        e0, e1: (K, 2) edge endpoints.

    Returns:
        (m,) bool.
    """
    m = a.shape[0]
    out = np.zeros(m, dtype=bool)
    k = e0.shape[0]
    if m == 0 or k == 0:
        return out
    step = max(1, _CHUNK_ELEMENTS // k)
    ex0, ey0, ex1, ey1 = e0[:, 0], e0[:, 1], e1[:, 0], e1[:, 1]
    for s in range(0, m, step):
        ax, ay = a[s:s + step, 0:1], a[s:s + step, 1:2]
        bx, by = b[s:s + step, 0:1], b[s:s + step, 1:2]
        o1 = _orient(ax, ay, bx, by, ex0, ey0)
        o2 = _orient(ax, ay, bx, by, ex1, ey1)
        hit = (o1 * o2) < 0
        o3 = _orient(ex0, ey0, ex1, ey1, ax, ay)
        o4 = _orient(ex0, ey0, ex1, ey1, bx, by)
        hit &= (o3 * o4) < 0
        out[s:s + step] = hit.any(axis=1)
    return out


def segment_box_interval(a: np.ndarray, b: np.ndarray, lo: np.ndarray,
                         hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parameter interval [t0, t1] of a + t(b-a), t∈[0,1], inside a closed box.

    Empty intervals come back with t0 > t1 (slab method).
    """
    d = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (lo - a) / d
        tb = (hi - a) / d
    t_near = np.minimum(ta, tb)
    t_far = np.maximum(ta, tb)
    # A segment parallel to a slab is inside it for all t, or for none.
    parallel = d == 0
    inside = (a >= lo) & (a <= hi)
    t_near = np.where(parallel, np.where(inside, -np.inf, np.inf), t_near)
    t_far = np.where(parallel, np.where(inside, np.inf, -np.inf), t_far)
    t0 = np.maximum(t_near.max(axis=1), 0.0)
    t1 = np.minimum(t_far.min(axis=1), 1.0)
    return t0, t1


def segment_ball_interval(a: np.ndarray, b: np.ndarray, center: np.ndarray,
                          radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Parameter interval [t0, t1] of a + t(b-a), t∈[0,1], inside a closed ball."""
    d = b - a
    f = a - center
    qa = np.einsum("ij,ij->i", d, d)
    qb = 2.0 * np.einsum("ij,ij->i", f, d)
    qc = np.einsum("ij,ij->i", f, f) - radius * radius
    disc = qb * qb - 4.0 * qa * qc
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        r0 = (-qb - sq) / (2.0 * qa)
        r1 = (-qb + sq) / (2.0 * qa)
    degenerate = qa == 0
    point_in = qc <= 0
    r0 = np.where(degenerate, np.where(point_in, 0.0, np.inf), r0)
    r1 = np.where(degenerate, np.where(point_in, 1.0, -np.inf), r1)
    r0 = np.where(disc < 0, np.inf, r0)
    r1 = np.where(disc < 0, -np.inf, r1)
    return np.maximum(r0, 0.0), np.minimum(r1, 1.0)


def intervals_cover_unit(t0: np.ndarray, t1: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """Whether the union of intervals [t0[:, j], t1[:, j]] covers [0, 1] per row.

    Args:
        t0, t1: (m, p) interval ends (empty when t0 > t1).
    """
    m, p = t0.shape
    empty = t0 > t1
    s0 = np.where(empty, np.inf, t0)
    s1 = np.where(empty, -np.inf, t1)
    order = np.argsort(s0, axis=1)
    s0 = np.take_along_axis(s0, order, axis=1)
    s1 = np.take_along_axis(s1, order, axis=1)
    reach = np.zeros(m)
    ok = np.ones(m, dtype=bool)
    # p is the number of parts (small): a loop over parts, vectorised over segments.
    for j in range(p):
        usable = s0[:, j] <= reach + tol
        reach = np.where(usable, np.maximum(reach, s1[:, j]), reach)
    ok &= reach >= 1.0 - tol
    return ok


def disk_edge_areas(center: np.ndarray, radius, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Signed area of triangle (center, p, q) ∩ disk(center, radius), per edge.

    Summed over the edges of a closed ring this gives ± the exact area of
    (ring interior ∩ disk), sign = ring orientation (Green's theorem), for
    any simple ring, convex or not.

    Args:
        center: (K, 2) disk centres (one per edge).
        radius: scalar or (K,).
        p, q: (K, 2) edge endpoints.
    """
    R = np.broadcast_to(np.asarray(radius, dtype=float), (p.shape[0],))
    a = p - center
    d = q - p
    qa = np.einsum("ij,ij->i", d, d)
    qb = 2.0 * np.einsum("ij,ij->i", a, d)
    qc = np.einsum("ij,ij->i", a, a) - R * R
    disc = qb * qb - 4.0 * qa * qc
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        t1 = (-qb - sq) / (2.0 * qa)
        t2 = (-qb + sq) / (2.0 * qa)
    miss = (disc <= 0) | (qa == 0)
    s1 = np.where(miss, 0.0, np.clip(t1, 0.0, 1.0))
    s2 = np.where(miss, 0.0, np.clip(t2, 0.0, 1.0))
    u1 = a + s1[:, None] * d
    u2 = a + s2[:, None] * d
    b = a + d

    def cross(x, y):
        return x[:, 0] * y[:, 1] - x[:, 1] * y[:, 0]

    def sector(x, y):
        ang = np.arctan2(cross(x, y), np.einsum("ij,ij->i", x, y))
        return 0.5 * R * R * ang

    # Outside pieces contribute circular sectors, the inside piece a triangle.
    return sector(a, u1) + 0.5 * cross(u1, u2) + sector(u2, b)


def ring_edges(coords: np.ndarray, ring_index: np.ndarray):
    """Consecutive-vertex edges of closed rings given as shapely coordinates.

    Returns (p, q, ring) with one row per edge.
    """
    same = ring_index[1:] == ring_index[:-1]
    return coords[:-1][same], coords[1:][same], ring_index[:-1][same]


def polygon_rings(geoms):
    """Rings of the polygonal parts of shapely geometries, with signs.

    Returns (coords, ring_of_coord, owner_of_ring, sign_of_ring): sign +1
    for exterior rings and -1 for holes, owner the index into ``geoms``.
    """
    import shapely

    geoms = np.asarray(geoms, dtype=object)
    parts, owner = shapely.get_parts(geoms, return_index=True)
    keep = shapely.get_type_id(parts) == 3  # polygons only (drop stray lines/points)
    parts, owner = parts[keep], owner[keep]
    rings, ring_part = shapely.get_rings(parts, return_index=True)
    first = np.ones(len(ring_part), dtype=bool)
    first[1:] = ring_part[1:] != ring_part[:-1]
    sign = np.where(first, 1.0, -1.0)
    coords, ring_of_coord = shapely.get_coordinates(rings, return_index=True)
    return coords, ring_of_coord, owner[ring_part], sign


def disk_area_in_geoms(centers: np.ndarray, radius, geoms) -> np.ndarray:
    """Exact area of disk(centers[i], radius) ∩ geoms[i] for polygonal geoms."""
    n = centers.shape[0]
    coords, ring, owner, sign = polygon_rings(geoms)
    out = np.zeros(n)
    if coords.shape[0] == 0:
        return out
    p, q, r = ring_edges(coords, ring)
    R = np.broadcast_to(np.asarray(radius, dtype=float), (n,))
    edge_owner = owner[r]
    per_edge = disk_edge_areas(centers[edge_owner], R[edge_owner], p, q)
    per_ring = np.bincount(r, weights=per_edge, minlength=len(owner))
    np.add.at(out, owner, sign * np.abs(per_ring))
    return out


def disk_area_in_shape(points: np.ndarray, radius, shape) -> np.ndarray:
    """Exact area of disk(points[i], radius) ∩ one polygonal shape, per point."""
    coords, ring, owner, sign = polygon_rings(np.array([shape], dtype=object))
    p, q, r = ring_edges(coords, ring)
    m = points.shape[0]
    out = np.zeros(m)
    if p.shape[0] == 0:
        return out
    R = np.broadcast_to(np.asarray(radius, dtype=float), (m,))
    step = max(1, _CHUNK_ELEMENTS // p.shape[0])
    n_rings = len(owner)
    for s in range(0, m, step):
        c = points[s:s + step]
        mm = c.shape[0]
        cc = np.repeat(c, p.shape[0], axis=0)
        rr = np.repeat(R[s:s + step], p.shape[0])
        pe = disk_edge_areas(cc, rr, np.tile(p, (mm, 1)), np.tile(q, (mm, 1)))
        pe = pe.reshape(mm, -1)
        per_ring = np.zeros((mm, n_rings))
        for j in range(n_rings):   # rings of one manifold: a handful
            per_ring[:, j] = pe[:, r == j].sum(axis=1)
        out[s:s + step] = (np.abs(per_ring) * sign[None, :]).sum(axis=1)
    return out


def lens_area(d: np.ndarray, r1: float, r2: float) -> np.ndarray:
    """Area of the intersection of two disks of radii r1, r2 at centre distance d."""
    d = np.asarray(d, dtype=float)
    out = np.zeros_like(d)
    small = min(r1, r2)
    inside = d <= abs(r1 - r2)
    out[inside] = math.pi * small * small
    part = (~inside) & (d < r1 + r2)
    dd = d[part]
    a1 = r1 * r1 * np.arccos(np.clip((dd * dd + r1 * r1 - r2 * r2) / (2 * dd * r1), -1, 1))
    a2 = r2 * r2 * np.arccos(np.clip((dd * dd + r2 * r2 - r1 * r1) / (2 * dd * r2), -1, 1))
    k = 0.5 * np.sqrt(np.maximum((-dd + r1 + r2) * (dd + r1 - r2) * (dd - r1 + r2) * (dd + r1 + r2), 0))
    out[part] = a1 + a2 - k
    return out


def ball_lens_volume(d: np.ndarray, r1: float, r2: float) -> np.ndarray:
    """Volume of the intersection of two balls of radii r1, r2 at centre distance d."""
    d = np.asarray(d, dtype=float)
    out = np.zeros_like(d)
    small = min(r1, r2)
    inside = d <= abs(r1 - r2)
    out[inside] = 4.0 / 3.0 * math.pi * small ** 3
    part = (~inside) & (d < r1 + r2)
    dd = d[part]
    out[part] = (math.pi * (r1 + r2 - dd) ** 2
                 * (dd * dd + 2 * dd * (r1 + r2) - 3 * (r1 - r2) ** 2) / (12 * dd))
    return out


def oriented_edges(shape):
    """Boundary edges of a (Multi)Polygon with the interior on their left.

    Exterior rings counter-clockwise, holes clockwise. Returns (e0, e1, ring).
    """
    import shapely
    if hasattr(shapely, "orient_polygons"):
        oriented = shapely.orient_polygons(shape)
    else:  # shapely < 2.1
        from shapely.geometry import MultiPolygon
        from shapely.geometry.polygon import orient
        oriented = (MultiPolygon([orient(p, 1.0) for p in shape.geoms])
                    if shape.geom_type == "MultiPolygon" else orient(shape, 1.0))
    coords, ring, _, _ = polygon_rings(np.array([oriented], dtype=object))
    return ring_edges(coords, ring)


def reflex_vertices(shape) -> np.ndarray:
    """Vertices where a planar region's interior angle exceeds 180°.

    Shortest paths inside the region bend only there (corners of holes and
    obstacles, inward corners of the outer boundary). With the interior on
    the left of every edge, a right turn (negative cross product) is reflex.
    """
    e0, e1, ring = oriented_edges(shape)
    if e0.shape[0] == 0:
        return np.zeros((0, 2))
    # Edge k ends where the next edge of its ring starts; the last edge of a
    # ring continues with the ring's first.
    nxt = np.arange(e0.shape[0]) + 1
    last = np.r_[ring[1:] != ring[:-1], True]
    starts = np.flatnonzero(np.r_[True, ring[1:] != ring[:-1]])
    ring_start = starts[np.searchsorted(starts, np.arange(e0.shape[0]), "right") - 1]
    nxt[last] = ring_start[last]
    u = e1 - e0
    w = e1[nxt] - e0[nxt]
    cross = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    scale = np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1)
    return np.unique(e1[cross < -1e-12 * scale], axis=0)


def positive(value, key: str, what: str | None = None) -> float:
    """``value`` as a finite float > 0, else a ScenarioError naming ``key``."""
    from proto_ref.language.errors import ScenarioError

    name = what or key
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"{name} must be a number, got {value!r}", key=key) from None
    if not math.isfinite(x) or x <= 0:
        raise ScenarioError(f"{name} must be > 0, got {value!r}", key=key)
    return x
