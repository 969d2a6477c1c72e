"""Manifolds: the spaces a Proto program computes over.

A manifold is a closed region of R^d (d = 1, 2, 3): an interval, a box, a
disk, a polygon with holes, a ball, a union of these (possibly
disconnected), optionally with obstacles removed. Obstacles and holes block
line of sight; a segment that leaves the manifold is blocked too.

All queries are vectorised over arrays of points or segments.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from proto_ref.language.errors import ScenarioError
from proto_ref.space import geometry as geo

# Quarter-circle segments used when a curved boundary must be a polygon
# (shapely operations); the area error of the inscribed 256-gon is 1e-4.
_QUAD_SEGS = 64


def as_points(points, dim: int) -> np.ndarray:
    """Points as a (n, dim) float64 array; a flat array is (n, 1) in 1D."""
    p = np.asarray(points, dtype=float)
    if p.ndim == 1 and dim == 1:
        p = p[:, None]
    if p.ndim == 1 and p.shape[0] == dim:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != dim:
        raise ValueError(f"expected points of shape (n, {dim}), got {p.shape}")
    return p


class Manifold:
    """A closed region of R^dim. Subclasses fill the geometric queries."""

    dim: int = 0
    #: Whether straight segments between member points stay inside.
    convex: bool = False

    # ---- membership and extent -------------------------------------------------
    def contains(self, points) -> np.ndarray:
        """(n,) bool: which points lie in the (closed) manifold."""
        raise NotImplementedError

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounding box (lo, hi), each (dim,)."""
        raise NotImplementedError

    def measure(self) -> float:
        """Length, area or volume."""
        raise NotImplementedError

    def distance(self, points) -> np.ndarray:
        """Euclidean distance from each point to the set (0 inside)."""
        raise NotImplementedError

    # ---- sampling --------------------------------------------------------------
    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n points uniformly distributed inside, by rejection from the bounds."""
        n = _check_count(n, "n")
        lo, hi = self.bounds()
        box = float(np.prod(hi - lo))
        m = self.measure()
        if n and (m <= 0 or box <= 0):
            raise ScenarioError("cannot place points in a manifold of zero measure",
                                key="manifold")
        out = np.empty((0, self.dim))
        accept = max(m / box, 1e-6) if n else 1.0
        while out.shape[0] < n:
            want = n - out.shape[0]
            batch = int(min(max(2 * want / accept, 64), 5_000_000))
            cand = lo + (hi - lo) * rng.random((batch, self.dim))
            out = np.vstack([out, cand[self.contains(cand)]])
        return out[:n]

    # ---- line of sight ---------------------------------------------------------
    def line_of_sight(self, a, b) -> np.ndarray:
        """(m,) bool: segment a[i]→b[i] stays inside the manifold.

        False when an endpoint is outside, or the segment crosses a hole,
        an obstacle or the outer boundary.
        """
        a, b = as_points(a, self.dim), as_points(b, self.dim)
        ok = self.contains(a) & self.contains(b)
        if self.convex:
            return ok
        return ok & self._segment_inside(a, b)

    def _segment_inside(self, a, b) -> np.ndarray:
        # Generic fallback: dense samples along the segment (exact subclasses override).
        ok = np.ones(a.shape[0], dtype=bool)
        for t in np.linspace(0, 1, 65)[1:-1]:
            ok &= self.contains(a + t * (b - a))
        return ok

    def segment_interval(self, a, b):
        """Parameter interval [t0, t1] of segment ∩ set (convex sets only)."""
        raise NotImplementedError

    def segment_hits(self, a, b) -> np.ndarray:
        """(m,) bool: the segment meets the set (used when it is an obstacle)."""
        t0, t1 = self.segment_interval(a, b)
        return t0 <= t1

    def segment_enters(self, a, b, tol: float = 1e-9) -> np.ndarray:
        """(m,) bool: the segment passes through the set's interior.

        Touching the boundary (grazing a corner, running along a face) does
        not count: a path around an obstacle may touch it.
        """
        a, b = as_points(a, self.dim), as_points(b, self.dim)
        t0, t1 = self.segment_interval(a, b)
        length = np.linalg.norm(b - a, axis=1)
        return (t1 - t0) * length > tol * (1.0 + length)

    # ---- structure -------------------------------------------------------------
    def shape(self):
        """The region as a shapely geometry (2D only; curves as 256-gons)."""
        raise NotImplementedError(f"{type(self).__name__} has no 2D shape")

    def component_labels(self, points) -> np.ndarray:
        """(n,) int: connected component of each point, -1 outside."""
        pts = as_points(points, self.dim)
        return np.where(self.contains(pts), 0, -1)

    def components(self) -> int:
        """Number of connected components."""
        return 1

    def boundary_vertices(self) -> np.ndarray:
        """Vertices of the polygonal boundary (2D): where geodesics bend."""
        coords, *_ = geo.polygon_rings(np.array([self.shape()], dtype=object))
        return np.unique(coords, axis=0)

    def to_spec(self) -> dict:
        raise NotImplementedError

    @staticmethod
    def from_spec(spec, key: str = "manifold") -> "Manifold":
        """Build a manifold from a plain dict (see ``_from_spec``)."""
        return _from_spec(spec, key)

    def __repr__(self) -> str:
        try:
            return f"Manifold.from_spec({self.to_spec()!r})"
        except NotImplementedError:
            return object.__repr__(self)


# ---- convex pieces ------------------------------------------------------------

class Interval(Manifold):
    """The closed interval [a, b] of the line."""

    dim = 1
    convex = True

    def __init__(self, a: float, b: float):
        a, b = float(a), float(b)
        if not (math.isfinite(a) and math.isfinite(b)) or b <= a:
            raise ScenarioError(f"interval needs finite a < b, got [{a}, {b}]", key="b")
        self.lo, self.hi = np.array([a]), np.array([b])

    def contains(self, points):
        p = as_points(points, 1)[:, 0]
        return (p >= self.lo[0]) & (p <= self.hi[0])

    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    def measure(self):
        return float(self.hi[0] - self.lo[0])

    def distance(self, points):
        p = as_points(points, 1)[:, 0]
        return np.maximum(np.maximum(self.lo[0] - p, p - self.hi[0]), 0.0)

    def segment_interval(self, a, b):
        return geo.segment_box_interval(as_points(a, 1), as_points(b, 1), self.lo, self.hi)

    def to_spec(self):
        return {"kind": "interval", "a": float(self.lo[0]), "b": float(self.hi[0])}


class Box(Manifold):
    """An axis-aligned rectangle (2D) or cuboid (3D)."""

    convex = True

    def __init__(self, lo: Sequence[float], hi: Sequence[float]):
        lo, hi = np.asarray(lo, dtype=float).ravel(), np.asarray(hi, dtype=float).ravel()
        if lo.shape != hi.shape or lo.shape[0] not in (1, 2, 3):
            raise ScenarioError("box needs lo and hi of equal length 1, 2 or 3", key="lo")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) or np.any(hi <= lo):
            raise ScenarioError(f"box needs finite lo < hi in every axis, got {lo} / {hi}",
                                key="hi")
        self.lo, self.hi, self.dim = lo, hi, lo.shape[0]

    def contains(self, points):
        p = as_points(points, self.dim)
        return np.all((p >= self.lo) & (p <= self.hi), axis=1)

    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    def measure(self):
        return float(np.prod(self.hi - self.lo))

    def distance(self, points):
        p = as_points(points, self.dim)
        return np.linalg.norm(p - np.clip(p, self.lo, self.hi), axis=1)

    def segment_interval(self, a, b):
        return geo.segment_box_interval(as_points(a, self.dim), as_points(b, self.dim),
                                        self.lo, self.hi)

    def segment_enters(self, a, b, tol: float = 1e-9):
        return _box_enters(self, as_points(a, self.dim), as_points(b, self.dim), tol)

    def shape(self):
        import shapely
        if self.dim != 2:
            return super().shape()
        return shapely.box(self.lo[0], self.lo[1], self.hi[0], self.hi[1])

    def to_spec(self):
        return {"kind": "box", "lo": self.lo.tolist(), "hi": self.hi.tolist()}


class _Round(Manifold):
    """A disk or ball: centre and radius."""

    convex = True
    kind = ""

    def __init__(self, center: Sequence[float], r: float):
        c = np.asarray(center, dtype=float).ravel()
        if c.shape[0] != self.dim or not np.all(np.isfinite(c)):
            raise ScenarioError(f"{self.kind} needs a finite centre of {self.dim} coordinates",
                                key="center")
        r = float(r)
        if not math.isfinite(r) or r <= 0:
            raise ScenarioError(f"{self.kind} needs a radius > 0, got {r}", key="r")
        self.center, self.r = c, r

    def contains(self, points):
        p = as_points(points, self.dim)
        return np.einsum("ij,ij->i", p - self.center, p - self.center) <= self.r * self.r

    def bounds(self):
        return self.center - self.r, self.center + self.r

    def measure(self):
        return float(geo.ball_measure(self.r, self.dim))

    def distance(self, points):
        p = as_points(points, self.dim)
        return np.maximum(np.linalg.norm(p - self.center, axis=1) - self.r, 0.0)

    def segment_interval(self, a, b):
        return geo.segment_ball_interval(as_points(a, self.dim), as_points(b, self.dim),
                                         self.center, self.r)

    def to_spec(self):
        return {"kind": self.kind, "center": self.center.tolist(), "r": self.r}


class Disk(_Round):
    """A closed disk in the plane."""

    dim = 2
    kind = "disk"

    def shape(self):
        import shapely
        return shapely.Point(*self.center).buffer(self.r, quad_segs=_QUAD_SEGS)


class Ball(_Round):
    """A closed ball in space."""

    dim = 3
    kind = "ball"


# ---- polygons -----------------------------------------------------------------

class Polygon(Manifold):
    """A planar polygon with optional holes (exact via shapely)."""

    dim = 2

    def __init__(self, shell, holes=()):
        import shapely
        try:
            shell = np.asarray(shell, dtype=float)
            holes = [np.asarray(h, dtype=float) for h in holes]
            poly = shapely.Polygon(shell, holes)
        except (ValueError, TypeError) as exc:
            raise ScenarioError(f"polygon shell/holes must be lists of [x, y] points: {exc}",
                                key="shell") from None
        if shell.ndim != 2 or shell.shape[1] != 2 or shell.shape[0] < 3:
            raise ScenarioError("polygon shell needs at least 3 [x, y] points", key="shell")
        if not poly.is_valid or poly.area <= 0:
            reason = shapely.is_valid_reason(poly)
            raise ScenarioError(f"polygon is not a valid region ({reason})", key="shell")
        self._init_geom(poly)

    def _init_geom(self, geom):
        import shapely
        self.geom = geom
        shapely.prepare(self.geom)
        coords, ring, _, _ = geo.polygon_rings(np.array([geom], dtype=object))
        self._e0, self._e1, _ = geo.ring_edges(coords, ring)
        hull = geom.convex_hull
        self.convex = bool(len(getattr(geom, "interiors", ())) == 0
                           and geom.geom_type == "Polygon"
                           and abs(hull.area - geom.area) <= 1e-12 * hull.area)

    @classmethod
    def from_geometry(cls, geom) -> "Polygon":
        """Wrap an existing shapely (Multi)Polygon."""
        self = cls.__new__(cls)
        self._init_geom(geom)
        return self

    def contains(self, points):
        import shapely
        p = as_points(points, 2)
        return shapely.intersects_xy(self.geom, p[:, 0], p[:, 1])

    def bounds(self):
        b = np.asarray(self.geom.bounds)
        return b[:2].copy(), b[2:].copy()

    def measure(self):
        return float(self.geom.area)

    def distance(self, points):
        import shapely
        p = as_points(points, 2)
        return shapely.distance(self.geom, shapely.points(p))

    def _segment_inside(self, a, b):
        # A segment between member points leaves iff it crosses the boundary;
        # the midpoint test catches a segment through two boundary vertices.
        return ~geo.segments_cross_edges(a, b, self._e0, self._e1) & self.contains(0.5 * (a + b))

    def segment_hits(self, a, b):
        a, b = as_points(a, 2), as_points(b, 2)
        return (self.contains(a) | self.contains(b)
                | geo.segments_cross_edges(a, b, self._e0, self._e1))

    def segment_enters(self, a, b, tol: float = 1e-9):
        import shapely
        a, b = as_points(a, 2), as_points(b, 2)
        mid = 0.5 * (a + b)
        strictly = shapely.contains_xy(self.geom, mid[:, 0], mid[:, 1])
        for p in (a, b):
            strictly |= shapely.contains_xy(self.geom, p[:, 0], p[:, 1])
        return strictly | geo.segments_cross_edges(a, b, self._e0, self._e1)

    def shape(self):
        return self.geom

    def components(self):
        return len(getattr(self.geom, "geoms", [self.geom]))

    def component_labels(self, points):
        return _shape_labels(self, points)

    def to_spec(self):
        g = self.geom
        if g.geom_type != "Polygon":
            return {"kind": "union",
                    "parts": [Polygon.from_geometry(p).to_spec() for p in g.geoms]}
        return {"kind": "polygon", "shell": np.asarray(g.exterior.coords)[:-1].tolist(),
                "holes": [np.asarray(h.coords)[:-1].tolist() for h in g.interiors]}


def _shape_labels(manifold, points):
    """Component labels in 2D from the shapely shape's connected pieces."""
    import shapely
    p = as_points(points, 2)
    inside = manifold.contains(p)
    shape = manifold.shape()
    pieces = list(getattr(shape, "geoms", [shape]))
    labels = np.full(p.shape[0], -1)
    if not pieces or not inside.any():
        return labels
    pts = shapely.points(p[inside])
    # The nearest piece, so points on a curved boundary (outside the
    # inscribed polygon by < 1e-4 r) still get their component.
    dist = np.stack([shapely.distance(piece, pts) for piece in pieces], axis=1)
    labels[inside] = np.argmin(dist, axis=1)
    return labels


# ---- unions and obstacles -----------------------------------------------------

class Union(Manifold):
    """A union of manifolds of one dimension; may be disconnected."""

    def __init__(self, parts: Sequence[Manifold]):
        parts = list(parts)
        if not parts:
            raise ScenarioError("union needs at least one part", key="parts")
        dims = {p.dim for p in parts}
        if len(dims) != 1:
            raise ScenarioError(f"union parts have different dimensions {sorted(dims)}",
                                key="parts")
        self.parts, self.dim = parts, dims.pop()
        self._touch = _touch_matrix(parts)
        from scipy.sparse.csgraph import connected_components
        self._n_comp, self._part_comp = connected_components(self._touch, directed=False)
        self.convex = len(parts) == 1 and parts[0].convex
        self._measure = None

    def contains(self, points):
        p = as_points(points, self.dim)
        out = np.zeros(p.shape[0], dtype=bool)
        for part in self.parts:
            out |= part.contains(p)
        return out

    def bounds(self):
        lo = np.min([p.bounds()[0] for p in self.parts], axis=0)
        hi = np.max([p.bounds()[1] for p in self.parts], axis=0)
        return lo, hi

    def measure(self):
        if self._measure is None:
            self._measure = self._compute_measure()
        return self._measure

    def _compute_measure(self):
        overlapping = bool((self._touch.sum() - len(self.parts)) > 0)
        if not overlapping:
            return float(sum(p.measure() for p in self.parts))
        if self.dim == 1:
            return float(sum(hi - lo for lo, hi in _merged_intervals(self.parts)))
        if all(isinstance(p, (Box, Interval)) for p in self.parts) and len(self.parts) <= 12:
            return _box_union_measure(self.parts)
        if self.dim == 2:
            return float(self.shape().area)
        return qmc_measure(self)

    def distance(self, points):
        return np.min([p.distance(points) for p in self.parts], axis=0)

    def _segment_inside(self, a, b):
        if all(p.convex for p in self.parts):
            ts = [p.segment_interval(a, b) for p in self.parts]
            t0 = np.stack([t[0] for t in ts], axis=1)
            t1 = np.stack([t[1] for t in ts], axis=1)
            return geo.intervals_cover_unit(t0, t1)
        if self.dim == 2:
            return Polygon.from_geometry(self.shape())._segment_inside(a, b)
        return super()._segment_inside(a, b)

    def segment_hits(self, a, b):
        out = np.zeros(as_points(a, self.dim).shape[0], dtype=bool)
        for p in self.parts:
            out |= p.segment_hits(a, b)
        return out

    def segment_enters(self, a, b, tol: float = 1e-9):
        out = np.zeros(as_points(a, self.dim).shape[0], dtype=bool)
        for p in self.parts:
            out |= p.segment_enters(a, b, tol)
        return out

    def shape(self):
        import shapely
        return shapely.union_all([p.shape() for p in self.parts])

    def components(self):
        if self.dim == 2:
            s = self.shape()
            return len(getattr(s, "geoms", [s]))
        return int(self._n_comp)

    def component_labels(self, points):
        if self.dim == 2:
            return _shape_labels(self, points)
        p = as_points(points, self.dim)
        labels = np.full(p.shape[0], -1)
        for i, part in reversed(list(enumerate(self.parts))):
            labels[part.contains(p)] = self._part_comp[i]
        return labels

    def to_spec(self):
        return {"kind": "union", "parts": [p.to_spec() for p in self.parts]}


def _touch_matrix(parts) -> np.ndarray:
    """(p, p) bool: which convex parts meet (conservatively True otherwise)."""
    k = len(parts)
    touch = np.eye(k, dtype=bool)
    for i in range(k):
        for j in range(i + 1, k):
            touch[i, j] = touch[j, i] = _parts_touch(parts[i], parts[j])
    return touch


def _parts_touch(p: Manifold, q: Manifold) -> bool:
    lo1, hi1 = p.bounds()
    lo2, hi2 = q.bounds()
    if np.any(hi1 < lo2) or np.any(hi2 < lo1):
        return False
    if isinstance(p, _Round) and isinstance(q, _Round):
        return bool(np.linalg.norm(p.center - q.center) <= p.r + q.r)
    if isinstance(p, _Round) and isinstance(q, (Box, Interval)):
        return bool(q.distance(p.center[None, :])[0] <= p.r)
    if isinstance(q, _Round) and isinstance(p, (Box, Interval)):
        return bool(p.distance(q.center[None, :])[0] <= q.r)
    if isinstance(p, (Box, Interval)) and isinstance(q, (Box, Interval)):
        return True   # bounding boxes overlap, and these are their own boxes
    if p.dim == 2:
        return bool(p.shape().intersects(q.shape()))
    return True


def _box_union_measure(parts) -> float:
    """Exact measure of a union of boxes by inclusion–exclusion (boxes ∩ boxes are boxes)."""
    from itertools import combinations
    total = 0.0
    for k in range(1, len(parts) + 1):
        for combo in combinations(parts, k):
            lo = np.max([p.lo for p in combo], axis=0)
            hi = np.min([p.hi for p in combo], axis=0)
            if np.all(hi > lo):
                total += (-1) ** (k + 1) * float(np.prod(hi - lo))
    return total


def _merged_intervals(parts) -> list[tuple[float, float]]:
    spans = sorted((float(p.bounds()[0][0]), float(p.bounds()[1][0])) for p in parts)
    merged: list[list[float]] = []
    for lo, hi in spans:
        if merged and lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    return [tuple(m) for m in merged]


def _intervals_of(m: Manifold) -> list[tuple[float, float]]:
    if isinstance(m, Union):
        return _merged_intervals(m.parts)
    return _merged_intervals([m])


def _subtract(spans, cuts):
    out = []
    for lo, hi in spans:
        pieces = [(lo, hi)]
        for clo, chi in cuts:
            nxt = []
            for plo, phi in pieces:
                if chi <= plo or clo >= phi:
                    nxt.append((plo, phi))
                    continue
                if clo > plo:
                    nxt.append((plo, clo))
                if chi < phi:
                    nxt.append((chi, phi))
            pieces = nxt
        out.extend(pieces)
    return out


def _interval_length(spans) -> float:
    return float(sum(hi - lo for lo, hi in spans))


class Obstructed(Manifold):
    """A manifold with obstacles removed; obstacles block line of sight."""

    def __init__(self, base: Manifold, obstacles: Sequence[Manifold]):
        obstacles = list(obstacles)
        for i, ob in enumerate(obstacles):
            if ob.dim != base.dim:
                raise ScenarioError(f"obstacle {i} has dimension {ob.dim}, the manifold "
                                    f"{base.dim}", key=f"obstacles[{i}]")
        self.base, self.obstacles, self.dim = base, obstacles, base.dim
        self.convex = base.convex and not obstacles
        self._measure = None

    def contains(self, points):
        p = as_points(points, self.dim)
        out = self.base.contains(p)
        for ob in self.obstacles:
            out &= ~_interior(ob, p)
        return out

    def bounds(self):
        return self.base.bounds()

    def measure(self):
        if self._measure is None:
            if self.dim == 2:
                self._measure = float(self.shape().area)
            elif self.dim == 1:
                self._measure = _interval_length(_subtract(_intervals_of(self.base),
                                                           _intervals_of(Union(self.obstacles))))
            else:
                self._measure = qmc_measure(self)
        return self._measure

    def distance(self, points):
        p = as_points(points, self.dim)
        if self.dim == 2:
            import shapely
            return shapely.distance(self.shape(), shapely.points(p))
        # 1D/3D: the base's distance (exact off the obstacles, 0 inside them).
        return self.base.distance(p)

    def line_of_sight(self, a, b):
        a, b = as_points(a, self.dim), as_points(b, self.dim)
        ok = self.base.line_of_sight(a, b)
        for ob in self.obstacles:
            ok &= ~ob.segment_enters(a, b)
        return ok

    def segment_hits(self, a, b):
        return self.base.segment_hits(a, b)

    def shape(self):
        import shapely
        return self.base.shape().difference(shapely.union_all([o.shape() for o in self.obstacles]))

    def components(self):
        if self.dim == 2:
            s = self.shape()
            return len(getattr(s, "geoms", [s]))
        return self.base.components()

    def component_labels(self, points):
        if self.dim == 2:
            return _shape_labels(self, points)
        p = as_points(points, self.dim)
        return np.where(self.contains(p), self.base.component_labels(p), -1)

    def to_spec(self):
        spec = dict(self.base.to_spec())
        spec["obstacles"] = [o.to_spec() for o in self.obstacles]
        return spec


def _box_enters(box: "Box", a, b, tol) -> np.ndarray:
    # Open slabs: a segment lying in a face plane never enters.
    d = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (box.lo - a) / d
        tb = (box.hi - a) / d
    t_near = np.minimum(ta, tb)
    t_far = np.maximum(ta, tb)
    parallel = d == 0
    inside = (a > box.lo) & (a < box.hi)
    t_near = np.where(parallel, np.where(inside, -np.inf, np.inf), t_near)
    t_far = np.where(parallel, np.where(inside, np.inf, -np.inf), t_far)
    t0 = np.maximum(t_near.max(axis=1), 0.0)
    t1 = np.minimum(t_far.min(axis=1), 1.0)
    length = np.linalg.norm(d, axis=1)
    return (t1 - t0) * length > tol * (1.0 + length)


def _interior(ob: Manifold, p: np.ndarray) -> np.ndarray:
    """Points strictly inside an obstacle (its boundary stays in the manifold)."""
    if isinstance(ob, Box):
        return np.all((p > ob.lo) & (p < ob.hi), axis=1)
    if isinstance(ob, _Round):
        return np.einsum("ij,ij->i", p - ob.center, p - ob.center) < ob.r * ob.r
    if isinstance(ob, Polygon):
        import shapely
        return shapely.contains_xy(ob.geom, p[:, 0], p[:, 1])
    return ob.contains(p)


def with_obstacles(manifold: Manifold, obstacles: Sequence[Manifold]) -> Manifold:
    """The manifold minus obstacles that block line of sight."""
    obstacles = list(obstacles)
    return Obstructed(manifold, obstacles) if obstacles else manifold


def qmc_measure(manifold: Manifold, n: int = 2 ** 20) -> float:
    """Measure by scrambled Sobol sampling of the bounds (fixed seed).

    Relative error about 1e-3 or better for n = 2^20 on the shapes used here.
    """
    from scipy.stats import qmc
    lo, hi = manifold.bounds()
    pts = qmc.Sobol(manifold.dim, scramble=True, seed=12345).random(n)
    pts = lo + (hi - lo) * pts
    return float(np.prod(hi - lo) * manifold.contains(pts).mean())


# ---- specs --------------------------------------------------------------------

def _check_count(n, key: str) -> int:
    try:
        ni = int(n)
    except (TypeError, ValueError):
        raise ScenarioError(f"{key} must be a whole number, got {n!r}", key=key) from None
    if ni != n or ni < 0:
        raise ScenarioError(f"{key} must be a whole number ≥ 0, got {n!r}", key=key)
    return ni


def _need(spec: dict, name: str, key: str):
    if name not in spec:
        raise ScenarioError(f"manifold of kind '{spec.get('kind')}' needs '{name}'",
                            key=f"{key}.{name}")
    return spec[name]


def _numbers(value, key: str, length=None) -> list[float]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"expected a list of numbers, got {value!r}", key=key) from None
    if arr.ndim != 1 or (length is not None and arr.shape[0] not in length):
        want = " or ".join(str(x) for x in length) if length else "some"
        raise ScenarioError(f"expected a list of {want} numbers, got {value!r}", key=key)
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(f"coordinates must be finite, got {value!r}", key=key)
    return arr.tolist()


def _number(value, key: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"expected a number, got {value!r}", key=key) from None
    if not math.isfinite(x):
        raise ScenarioError(f"expected a finite number, got {value!r}", key=key)
    return x


def _rekey(exc: ScenarioError, key: str) -> ScenarioError:
    return ScenarioError(exc.message, key=f"{key}.{exc.key}" if exc.key else key,
                         hint=exc.hint)


_KINDS = ("interval", "box", "disk", "ball", "polygon", "union")


def _from_spec(spec, key: str) -> Manifold:
    """Build a manifold from a dict such as ``{"kind": "box", "lo": [0, 0], "hi": [1, 1]}``.

    Kinds: interval (a, b), box (lo, hi), disk (center, r), ball (center, r),
    polygon (shell, holes), union (parts); any kind may carry
    ``obstacles`` (a list of specs). Bad specs raise ``ScenarioError`` whose
    key names the offending entry, e.g. ``manifold.parts[1].r``.
    """
    if not isinstance(spec, dict):
        raise ScenarioError(f"a manifold is a table with a 'kind', got {spec!r}", key=key)
    kind = spec.get("kind")
    if kind not in _KINDS:
        raise ScenarioError(f"unknown manifold kind {kind!r}; expected one of "
                            f"{', '.join(_KINDS)}", key=f"{key}.kind")
    try:
        m = _build(kind, spec, key)
    except ScenarioError as exc:
        if exc.key and exc.key.startswith(key):
            raise
        raise _rekey(exc, key) from None
    obstacles = spec.get("obstacles", [])
    if not isinstance(obstacles, (list, tuple)):
        raise ScenarioError("obstacles must be a list of manifold tables", key=f"{key}.obstacles")
    obs = [_from_spec(o, f"{key}.obstacles[{i}]") for i, o in enumerate(obstacles)]
    try:
        return with_obstacles(m, obs)
    except ScenarioError as exc:
        raise _rekey(exc, key) from None


def _build(kind: str, spec: dict, key: str) -> Manifold:
    if kind == "interval":
        names = ("a", "b") if ("a" in spec or "b" in spec) else ("lo", "hi")
        ends = []
        for name in names:
            v = _need(spec, name, key)
            v = _numbers(v, f"{key}.{name}", (1,))[0] if isinstance(v, (list, tuple)) else v
            ends.append(_number(v, f"{key}.{name}"))
        return Interval(*ends)
    if kind == "box":
        lo = _numbers(_need(spec, "lo", key), f"{key}.lo", (1, 2, 3))
        hi = _numbers(_need(spec, "hi", key), f"{key}.hi", (len(lo),))
        if len(lo) == 1:
            return Interval(lo[0], hi[0])
        return Box(lo, hi)
    if kind in ("disk", "ball"):
        n = 2 if kind == "disk" else 3
        c = _numbers(_need(spec, "center", key), f"{key}.center", (n,))
        r = _number(spec["r"] if "r" in spec else _need(spec, "radius", key), f"{key}.r")
        return Disk(c, r) if kind == "disk" else Ball(c, r)
    if kind == "polygon":
        shell = _need(spec, "shell", key)
        holes = spec.get("holes", [])
        if not isinstance(holes, (list, tuple)):
            raise ScenarioError("holes must be a list of rings", key=f"{key}.holes")
        for i, h in enumerate(holes):
            _ring(h, f"{key}.holes[{i}]")
        return Polygon(_ring(shell, f"{key}.shell"), [np.asarray(h, float) for h in holes])
    parts = _need(spec, "parts", key)
    if not isinstance(parts, (list, tuple)) or not parts:
        raise ScenarioError("union needs a non-empty list of parts", key=f"{key}.parts")
    return Union([_from_spec(p, f"{key}.parts[{i}]") for i, p in enumerate(parts)])


def _ring(value, key: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"a ring is a list of [x, y] points, got {value!r}", key=key) from None
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 3:
        raise ScenarioError("a ring needs at least 3 [x, y] points", key=key)
    if not np.all(np.isfinite(arr)):
        raise ScenarioError("ring coordinates must be finite", key=key)
    return arr
