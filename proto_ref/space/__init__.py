"""Space: manifolds (1D/2D/3D, holes, obstacles) and placements.

``physics.py`` (point-robot motion) and ``sensors.py`` live here too.
"""

from proto_ref.space.manifold import (Ball, Box, Disk, Interval, Manifold, Obstructed, Polygon,
                                      Union, with_obstacles)
from proto_ref.space.placement import (DEFAULT_RANGE, default_arena, fixed, from_file, grid,
                                       hex_grid, jittered_grid, place, uniform)

__all__ = ["Manifold", "Interval", "Box", "Disk", "Polygon", "Ball", "Union", "Obstructed",
           "with_obstacles", "uniform", "grid", "jittered_grid", "hex_grid", "fixed",
           "from_file", "place", "default_arena", "DEFAULT_RANGE"]
