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

# The same motion rules as the robots' physics: the matter of the reference
# and the bodies of the swarm move alike (speed cap, stop at a wall).
from ..space.physics import cap_speed, keep_inside, velocity_columns  # noqa: F401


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
