"""Motion on the reference side: the mesh points are matter.

When a program drives ``mov`` the points of the medium move with the
requested velocity for one period, as the bodies of a swarm would: the
velocity's missing elements count as zero and extra ones are ignored; its
magnitude is capped at ``max_speed``; a point never leaves the manifold
(walls and obstacles stop it: it advances along its step only as far as
stays inside). The medium is then rebuilt at the new positions
(``medium.moved``), so measure weights — and with them density — and
neighbourhoods follow the matter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Halvings of the step when a point would leave the manifold: 2^-12 of a
# step is far below any mesh spacing.
_WALL_BISECTIONS = 12


def velocity_columns(value, dim: int, n: int) -> np.ndarray:
    """A ``mov`` value as an (n, dim) array: missing zero, extra ignored."""
    cols = value if isinstance(value, tuple) else (value,)
    v = np.zeros((n, dim))
    for j, c in enumerate(cols[:dim]):
        if isinstance(c, tuple):
            raise ValueError("a velocity element must be a scalar")
        v[:, j] = np.asarray(c, dtype=float)
    return np.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0)


def cap_speed(v: np.ndarray, max_speed: float) -> np.ndarray:
    """Scale every velocity longer than ``max_speed`` down to it."""
    if not np.isfinite(max_speed):
        return v
    speed = np.sqrt(np.einsum("ij,ij->i", v, v))
    scale = np.where(speed > max_speed, max_speed / np.maximum(speed, 1e-300), 1.0)
    return v * scale[:, None]


def keep_inside(manifold, start: np.ndarray, step: np.ndarray) -> np.ndarray:
    """``start + s·step`` with the largest s in [0, 1] (to 2^-12) inside.

    A point already outside (it cannot be, for a mesh of the manifold)
    stays where it is.
    """
    end = start + step
    if manifold is None:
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


@dataclass(frozen=True)
class Motion:
    """How points move when ``mov`` is actuated.

    Args:
        manifold: the space the points live in (walls, obstacles); anything
            with ``contains(points) -> bool array``; None means unbounded.
        max_speed: speed cap in m/s (inf: none).
    """

    manifold: object = None
    max_speed: float = float("inf")

    def apply(self, medium, value, driven: np.ndarray, period: float):
        """The medium after one period of motion under ``mov`` = ``value``.

        Points where ``mov`` was not driven this round stand still.
        """
        positions = np.asarray(medium.positions, dtype=float)
        n, dim = positions.shape
        v = velocity_columns(value, dim, n)
        v[~np.asarray(driven, dtype=bool)] = 0.0
        v = cap_speed(v, self.max_speed)
        if not v.any():
            return medium
        new = keep_inside(self.manifold, positions, v * period)
        return medium.moved(new)
