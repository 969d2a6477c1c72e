"""Generated point sets: the weights always tile the covered space."""

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from proto_ref.density import voronoi_weights
from proto_ref.space import Box, Interval

coords = st.floats(0.0, 10.0, allow_nan=False, width=32)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(coords, coords), min_size=1, max_size=40), st.floats(0.3, 6.0))
def test_2d_weights_tile_the_covered_area(points, r):
    pts = np.array(points, dtype=float)
    box = Box([0, 0], [10, 10])
    w = voronoi_weights(pts, r, box)
    disks = shapely.union_all(shapely.buffer(shapely.points(pts), r / 2, quad_segs=256))
    covered = disks.intersection(box.shape()).area
    assert np.all(w >= 0)
    assert abs(w.sum() - covered) <= 1e-4 * covered + 1e-9
    assert np.all(w <= np.pi * r * r / 4 * (1 + 1e-9))


@settings(max_examples=25, deadline=None)
@given(st.lists(coords, min_size=1, max_size=30), st.floats(0.3, 6.0))
def test_1d_weights_tile_the_covered_length(xs, r):
    x = np.array(xs, dtype=float)
    w = voronoi_weights(x[:, None], r, Interval(0, 10))
    spans = sorted((max(a - r / 2, 0.0), min(a + r / 2, 10.0)) for a in x)
    total, end = 0.0, -np.inf
    for lo, hi in spans:
        lo = max(lo, end)
        if hi > lo:
            total += hi - lo
        end = max(end, hi)
    assert abs(w.sum() - total) <= 1e-9 * (1 + total)
