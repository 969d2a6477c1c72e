"""Point-robot physics: bodies that move where ``mov`` asks, within limits.

A body is a point with a radius. Each step a body's requested velocity is
perturbed by the platform's actuation error (relative, per axis), capped
at its maximum speed, and integrated over the step; then

* walls: a ``hard`` wall stops a body — it advances along its step only as
  far as stays inside the manifold (the same rule as the reference's
  ``Motion``, so an ideal platform moves exactly as the reference does); a
  ``slide`` wall stops the step the same way and then lets the rest of it
  go on axis by axis, so a body pressed against a wall slides along it
  instead of sticking where it hit (MIT Proto's simulator walls, with -w,
  only add a restoring velocity along their normal, leaving the step's
  component along the wall as it was); a ``repel`` wall
  stops it as ``hard`` does and then pushes a body within one radius of the
  wall half a radius away from it;
* bump skirt: bodies never overlap. Overlapping pairs (found with a
  cKDTree) are pushed apart along their line of centres, a few relaxation
  passes per step, so robots slide past each other instead of passing
  through; a push that would leave the manifold is dropped;
* floor (3D): z never goes below 0.

Works in 1, 2 and 3 dimensions. Vectorised over bodies; the only loops are
a fixed number of relaxation passes.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

_WALL_BISECTIONS = 12
_RELAX_PASSES = 64   # relaxation passes at most; a pass with no overlap ends it


def velocity_columns(value, dim: int, n: int) -> np.ndarray:
    """A ``mov`` value as an (n, dim) array: missing elements zero, extra ignored."""
    cols = value if isinstance(value, tuple) else (value,)
    v = np.zeros((n, dim))
    for j, c in enumerate(cols[:dim]):
        if isinstance(c, tuple):
            raise ValueError("a velocity element must be a scalar")
        v[:, j] = np.asarray(c, dtype=float)
    return np.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0)


def cap_speed(v: np.ndarray, max_speed: float) -> np.ndarray:
    if not np.isfinite(max_speed):
        return v
    speed = np.sqrt(np.einsum("ij,ij->i", v, v))
    scale = np.where(speed > max_speed, max_speed / np.maximum(speed, 1e-300), 1.0)
    return v * scale[:, None]


def keep_inside(manifold, start: np.ndarray, step: np.ndarray) -> np.ndarray:
    """``start + s * step`` with the largest s in [0, 1] (to 2^-12) inside the manifold."""
    end = start + step
    if manifold is None or len(start) == 0:
        return end
    inside = np.asarray(manifold.contains(end), dtype=bool)
    if inside.all():
        return end
    lo = np.zeros(len(start))
    hi = np.ones(len(start))
    lo[inside] = 1.0
    out = ~inside
    for _ in range(_WALL_BISECTIONS):
        mid = 0.5 * (lo[out] + hi[out])
        ok = np.asarray(manifold.contains(start[out] + mid[:, None] * step[out]), dtype=bool)
        lo_o, hi_o = lo[out], hi[out]
        lo_o[ok] = mid[ok]
        hi_o[~ok] = mid[~ok]
        lo[out], hi[out] = lo_o, hi_o
    return start + lo[:, None] * step


def slide_inside(manifold, start: np.ndarray, step: np.ndarray) -> np.ndarray:
    """``keep_inside``, then what the wall stopped of each step is taken one
    axis at a time, each as far as stays inside: the step's component along
    a wall goes on, the one into it does not (an axis-aligned box: the end
    clipped to the box)."""
    end = keep_inside(manifold, start, step)
    if manifold is None or len(start) == 0:
        return end
    rest = start + step - end
    hit = np.flatnonzero(np.any(rest != 0, axis=1))
    for axis in range(start.shape[1]):
        if hit.size == 0:
            break
        along = np.zeros((hit.size, start.shape[1]))
        along[:, axis] = rest[hit, axis]
        end[hit] = keep_inside(manifold, end[hit], along)
    return end


class Physics:
    """Moves bodies under a platform's ``Body`` figures in a manifold.

    Args:
        body: a ``platforms.platform.Body`` (radius, max_speed, walls,
            actuation_error, bump, floor).
        manifold: anything with ``contains(points)`` (and ``distance`` for
            repelling walls); None means unbounded space.
        rng: the generator actuation error draws from.
    """

    def __init__(self, body, manifold=None, rng: np.random.Generator | None = None):
        self.body = body
        self.manifold = manifold if body.walls != "none" else None
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.bumps = 0   # overlaps resolved (a counter for reports)
        self.bumped = None   # (n,) bool: stopped by a wall or a body in the last step

    def velocity(self, requested: np.ndarray) -> np.ndarray:
        """The velocity bodies achieve: actuation error, then the speed cap."""
        v = requested
        err = self.body.actuation_error
        if err > 0 and v.size:
            v = v * (1.0 + self.rng.normal(0.0, err, v.shape))
        return cap_speed(v, self.body.max_speed)

    def step(self, positions: np.ndarray, velocity: np.ndarray, dt: float,
             moving: np.ndarray | None = None) -> np.ndarray:
        """Positions after ``dt`` seconds at ``velocity`` (already achieved, (n, d))."""
        if dt <= 0 or not velocity.any():
            return positions
        pos = positions.astype(float, copy=True)
        sel = np.flatnonzero(np.any(velocity != 0, axis=1)) if moving is None else np.flatnonzero(moving)
        start = pos[sel]
        wanted = start + velocity[sel] * dt
        inside = slide_inside if self.body.walls == "slide" else keep_inside
        new = inside(self.manifold, start, velocity[sel] * dt)
        if self.body.walls == "repel" and self.manifold is not None:
            new = self._repel(new, start)
        pos[sel] = new
        if self.body.floor and pos.shape[1] == 3:
            pos[:, 2] = np.maximum(pos[:, 2], 0.0)
        if self.body.bump and self.body.radius > 0:
            pos = self.separate(pos)
        # a body that ended short of where it drove has bumped into something
        self.bumped = np.zeros(len(pos), dtype=bool)
        self.bumped[sel] = np.linalg.norm(pos[sel] - wanted, axis=1) > 1e-9 + 1e-6 * self.body.radius
        return pos

    def _repel(self, new: np.ndarray, start: np.ndarray) -> np.ndarray:
        """Push bodies closer than one radius to a wall away from it.

        The wall is found by probing one radius along each axis direction;
        each probe that lands outside pushes the body half a radius the
        other way (staying inside), so a body bounces off instead of
        resting against the wall.
        """
        r = max(self.body.radius, 1e-9)
        d = new.shape[1]
        push = np.zeros_like(new)
        for e in np.vstack([np.eye(d), -np.eye(d)]):
            outside = ~np.asarray(self.manifold.contains(new + r * e), dtype=bool)
            push[outside] -= 0.5 * r * e
        near = np.any(push != 0, axis=1)
        if near.any():
            new[near] = keep_inside(self.manifold, new[near], push[near])
        return new

    def separate(self, pos: np.ndarray, alive: np.ndarray | None = None) -> np.ndarray:
        """Resolve overlaps between bodies (the bump skirt): bodies slide apart."""
        gap = 2.0 * self.body.radius
        idx = np.arange(len(pos)) if alive is None else np.flatnonzero(alive)
        for _ in range(_RELAX_PASSES):
            p = pos[idx]
            pairs = cKDTree(p).query_pairs(gap * (1 - 1e-6), output_type="ndarray")
            if len(pairs) == 0:
                break
            self.bumps += len(pairs)
            a, b = pairs[:, 0], pairs[:, 1]
            delta = p[b] - p[a]
            dist = np.sqrt(np.einsum("ij,ij->i", delta, delta))
            # coincident bodies: separate along a fixed axis (deterministic)
            unit = np.divide(delta, dist[:, None], out=np.zeros_like(delta), where=dist[:, None] > 0)
            unit[dist == 0, 0] = 1.0
            push = 0.5 * (gap - dist)[:, None] * unit
            shift = np.zeros_like(p)
            np.add.at(shift, a, -push)
            np.add.at(shift, b, push)
            moved = keep_inside(self.manifold, p, shift)
            pos[idx] = moved
        return pos


def prune_out_of_range(receiver_pos: np.ndarray, sender_pos: np.ndarray, radius: float) -> np.ndarray:
    """Mask of table entries whose neighbour has moved beyond the range."""
    d = receiver_pos - sender_pos
    return np.einsum("ij,ij->i", d, d) > radius * radius
