"""Density: Voronoi measure weights, density, expected neighbourhood sizes."""

from proto_ref.density.measures import (count_for_neighbours, density, expected_neighbours,
                                        mit_weights, radius_for_neighbours)
from proto_ref.density.voronoi import voronoi_weights

__all__ = ["voronoi_weights", "density", "mit_weights", "expected_neighbours",
           "radius_for_neighbours", "count_for_neighbours"]
