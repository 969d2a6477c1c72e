"""Exact volumes of 3D Voronoi cells that lie inside their half-range ball.

In a fine mesh almost every cell is a small convex polyhedron well inside
the ball of radius r/2 around its site, so cell ∩ ball = cell and its
volume is exact: V_i = Σ_j (1/3) · (|x_j − x_i| / 2) · A_ij over the
Delaunay neighbours j, where A_ij is the area of the Voronoi facet dual to
the Delaunay edge (i, j) — the polygon of the circumcentres of the
tetrahedra around that edge, in angular order about it. Everything is
vectorised over tetrahedra and edges.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

_EDGES = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])


class Triangulation3D:
    """Delaunay tetrahedra of the sites plus far guard sites, with circumcentres."""

    def __init__(self, pts: np.ndarray, r: float):
        n = pts.shape[0]
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        far = 10.0 * (float(np.max(hi - lo)) + r) + 1.0
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
        self.n = n
        self.points = np.vstack([pts, 0.5 * (lo + hi) + far * corners])
        tri = Delaunay(self.points)
        self.degenerate = bool(tri.coplanar.shape[0])
        self.simplices = tri.simplices
        self.centres = _circumcentres(self.points, self.simplices)

    def edges(self) -> np.ndarray:
        """Unique Delaunay edges between real sites, as (m, 2) with i < j."""
        e = np.sort(self.simplices[:, _EDGES].reshape(-1, 2), axis=1)
        e = e[e[:, 1] < self.n]
        return np.unique(e, axis=0)

    def inner_cells(self, r: float, manifold=None) -> np.ndarray:
        """(n,) bool: cells whose every vertex is within r/2 of the site (and in M)."""
        site = self.simplices.ravel()
        tet = np.repeat(np.arange(self.simplices.shape[0]), 4)
        real = site < self.n
        site, tet = site[real], tet[real]
        d2 = np.einsum("ij,ij->i", self.centres[tet] - self.points[site],
                       self.centres[tet] - self.points[site])
        far = np.zeros(self.n)
        np.maximum.at(far, site, d2)
        ok = far <= (0.5 * r) ** 2 * (1.0 - 1e-12)
        if manifold is not None:
            outside = ~manifold.contains(self.centres)
            bad = np.zeros(self.n, dtype=bool)
            bad[site[outside[tet]]] = True
            ok &= ~bad
        return ok

    def cell_volumes(self, which: np.ndarray) -> np.ndarray:
        """Exact volumes of the cells of the sites marked in ``which`` (others 0)."""
        n, pts, cc = self.n, self.points, self.centres
        if not which.any():
            return np.zeros(n)
        e = np.sort(self.simplices[:, _EDGES].reshape(-1, 2), axis=1)
        tet = np.repeat(np.arange(self.simplices.shape[0]), 6)
        keep = (e[:, 0] < n) & which[np.minimum(e[:, 0], n - 1)] | \
               (e[:, 1] < n) & which[np.minimum(e[:, 1], n - 1)]
        e, tet = e[keep], tet[keep]
        key = e[:, 0].astype(np.int64) * pts.shape[0] + e[:, 1]
        axis = pts[e[:, 1]] - pts[e[:, 0]]
        # Group the facet vertices by edge, then order them by angle about
        # the facet's centroid (inside the convex facet; the edge midpoint
        # need not be).
        order = np.argsort(key, kind="stable")
        key, tet, axis, e = key[order], tet[order], axis[order], e[order]
        start = np.r_[True, key[1:] != key[:-1]]
        group = np.cumsum(start) - 1
        c = cc[tet]
        size = np.bincount(group)
        centroid = np.stack([np.bincount(group, weights=c[:, k]) for k in range(3)], axis=1)
        centroid /= size[:, None]
        u, v = _basis(axis)
        rel0 = c - centroid[group]
        angle = np.arctan2(np.einsum("ij,ij->i", rel0, v), np.einsum("ij,ij->i", rel0, u))
        order = np.lexsort((angle, group))
        group, c, axis, e = group[order], c[order], axis[order], e[order]
        start = np.r_[True, group[1:] != group[:-1]]
        first = np.flatnonzero(start)
        # Fan from each facet's first vertex: vector area = ½ Σ (c_k − c_0) × (c_k+1 − c_0).
        c0 = c[first][group]
        rel = c - c0
        nxt = np.arange(c.shape[0]) + 1
        last = np.r_[start[1:], True]
        nxt[last] = first[group[last]]
        vec = 0.5 * np.cross(rel, rel[nxt])
        area_vec = np.zeros((first.shape[0], 3))
        np.add.at(area_vec, group, vec)
        area = np.linalg.norm(area_vec, axis=1)
        length = np.linalg.norm(axis[first], axis=1)
        piece = area * length / 6.0          # (1/3)·area·(|x_j − x_i| / 2)
        vol = np.zeros(pts.shape[0])
        np.add.at(vol, e[first, 0], piece)
        np.add.at(vol, e[first, 1], piece)
        return np.where(which, vol[:n], 0.0)


def _circumcentres(points: np.ndarray, simplices: np.ndarray) -> np.ndarray:
    a = points[simplices[:, 0]]
    m = points[simplices[:, 1:]] - a[:, None, :]            # (T, 3, 3)
    rhs = 0.5 * np.einsum("tkd,tkd->tk", m, m)
    # Flat tetrahedra (qhull keeps none, but guard anyway) get the centroid.
    det = np.linalg.det(m)
    safe = np.abs(det) > 1e-300
    out = np.empty_like(a)
    out[safe] = a[safe] + np.linalg.solve(m[safe], rhs[safe][..., None])[..., 0]
    out[~safe] = points[simplices[~safe]].mean(axis=1)
    return out


def _basis(axis: np.ndarray):
    """Two unit vectors orthogonal to each axis (and to each other)."""
    t = np.where(np.abs(axis[:, :1]) < 0.9 * np.linalg.norm(axis, axis=1, keepdims=True),
                 np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    u = np.cross(axis, t)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(axis, u)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return u, v
