"""Regions of a scenario: where a sensor reads true, where devices are moved.

A region is a shape in the manifold's coordinates. Each answers three
questions over an ``(n, d)`` array of positions, vectorised: is the point
inside (``contains``), how far is it from the region (``distance``, 0
inside — the "true distance to the source" covariate of the metrics), and
where is it (``center``, moved by a ``move-source`` perturbation).

Shapes: ``disk`` (a ball in any dimension: ``center``, ``radius``), ``box``
(``min``, ``max``), ``polygon`` (2D ``points``, via shapely), ``everywhere``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

SHAPES = ("disk", "ball", "box", "interval", "polygon", "everywhere")


@dataclass(frozen=True)
class Region:
    shape: str
    center: tuple = ()
    radius: float = 0.0
    lo: tuple = ()
    hi: tuple = ()
    points: tuple = ()     # polygon vertices, relative to ``center``

    @property
    def dim(self) -> int | None:
        if self.shape == "everywhere":
            return None
        return len(self.center)

    def moved_to(self, center) -> "Region":
        """The same shape translated so that its centre is ``center``."""
        c = np.asarray(center, float)
        if self.shape in ("box", "interval"):
            shift = c - np.asarray(self.center)
            return replace(self, center=tuple(c), lo=tuple(np.asarray(self.lo) + shift),
                           hi=tuple(np.asarray(self.hi) + shift))
        return replace(self, center=tuple(c))

    def _pad(self, positions) -> np.ndarray:
        p = np.atleast_2d(np.asarray(positions, float))
        d = self.dim
        if d is None or p.shape[1] == d:
            return p
        out = np.zeros((p.shape[0], d))
        k = min(d, p.shape[1])
        out[:, :k] = p[:, :k]
        return out

    def contains(self, positions) -> np.ndarray:
        return self.distance(positions) <= 0.0

    def distance(self, positions) -> np.ndarray:
        """Straight-line distance from each position to the region (0 inside)."""
        p = self._pad(positions)
        if self.shape == "everywhere":
            return np.zeros(p.shape[0])
        if self.shape in ("disk", "ball"):
            r = np.linalg.norm(p - np.asarray(self.center), axis=1)
            return np.maximum(r - self.radius, 0.0)
        if self.shape in ("box", "interval"):
            below = np.maximum(np.asarray(self.lo) - p, 0.0)
            above = np.maximum(p - np.asarray(self.hi), 0.0)
            return np.linalg.norm(np.maximum(below, above), axis=1)
        return self._polygon_distance(p)

    def _polygon_distance(self, p) -> np.ndarray:
        import shapely

        poly = shapely.Polygon(np.asarray(self.points) + np.asarray(self.center))
        pts = shapely.points(p[:, 0], p[:, 1])
        return np.asarray(shapely.distance(poly, pts), float)

    def geometry(self):
        """The region's outline as a shapely geometry (2D shapes), else None."""
        import shapely

        if self.dim != 2:
            return None
        c = np.asarray(self.center, float)
        if self.shape == "disk":
            return shapely.Point(*c).buffer(self.radius, quad_segs=64)
        if self.shape == "box":
            return shapely.box(self.lo[0], self.lo[1], self.hi[0], self.hi[1])
        if self.shape == "polygon":
            return shapely.Polygon(np.asarray(self.points) + c)
        return None

    def samples(self, k: int = 7) -> np.ndarray:
        """A few points of the region (centre, and a grid), to test overlap."""
        if self.shape == "everywhere":
            return np.zeros((0, 0))
        c = np.asarray(self.center, float)
        if self.shape in ("box", "interval"):
            lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        elif self.shape == "polygon":
            pts = np.asarray(self.points) + c
            lo, hi = pts.min(axis=0), pts.max(axis=0)
        else:
            lo, hi = c - self.radius, c + self.radius
        axes = [np.linspace(a, b, k) for a, b in zip(lo, hi)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(c))
        grid = np.vstack([c[None, :], grid])
        return grid[self.contains(grid)]

    def to_dict(self) -> dict:
        if self.shape == "everywhere":
            return {"shape": "everywhere"}
        if self.shape in ("disk", "ball"):
            return {"shape": self.shape, "center": list(self.center), "radius": self.radius}
        if self.shape in ("box", "interval"):
            return {"shape": self.shape, "min": list(self.lo), "max": list(self.hi)}
        pts = (np.asarray(self.points) + np.asarray(self.center)).tolist()
        return {"shape": "polygon", "points": pts}


def disk(center, radius) -> Region:
    return Region("disk", center=tuple(float(x) for x in center), radius=float(radius))


def box(lo, hi) -> Region:
    lo = tuple(float(x) for x in lo)
    hi = tuple(float(x) for x in hi)
    center = tuple((a + b) / 2 for a, b in zip(lo, hi))
    return Region("box", center=center, lo=lo, hi=hi)


def polygon(points) -> Region:
    pts = np.asarray(points, float)
    c = pts.mean(axis=0)
    return Region("polygon", center=tuple(c), points=tuple(map(tuple, pts - c)))


EVERYWHERE = Region("everywhere")
