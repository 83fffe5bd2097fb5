"""RasterGrid: exact pixel <-> map round trips and lattice-preserving windows."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.bev.grid import RasterGrid, accumulate

coords = st.floats(-1e7, 1e7, allow_nan=False)
sizes = st.floats(0.005, 10.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(x0=coords, y0=coords, ps=sizes, w=st.integers(1, 4000), h=st.integers(1, 4000),
       seed=st.integers(0, 2**31))
def test_pixel_map_pixel_round_trip_is_exact(x0, y0, ps, w, h, seed):
    grid = RasterGrid.from_bounds(x0, y0, x0 + w * ps, y0 + h * ps, pixel_size=ps)
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, grid.height, 50)
    cols = rng.integers(0, grid.width, 50)
    x, y = grid.pixel_to_map(cols, rows)
    r2, c2, inside = grid.pixel_index(x, y)
    assert inside.all()
    np.testing.assert_array_equal(r2, rows)
    np.testing.assert_array_equal(c2, cols)


@settings(max_examples=100, deadline=None)
@given(x0=coords, y0=coords, ps=sizes, seed=st.integers(0, 2**31))
def test_window_stays_on_the_lattice(x0, y0, ps, seed):
    grid = RasterGrid.from_bounds(x0, y0, x0 + 100 * ps, y0 + 80 * ps, pixel_size=ps)
    rng = np.random.default_rng(seed)
    c0, r0 = rng.integers(0, 50, 2)
    win = grid.window(x0 + c0 * ps, y0 + 10 * ps, x0 + (c0 + 20) * ps, y0 + (80 - r0) * ps)
    # a window pixel centre is a grid pixel centre
    x, y = win.pixel_to_map([0, win.width - 1], [0, win.height - 1])
    rows, cols, inside = grid.pixel_index(x, y)
    assert inside.all()
    np.testing.assert_allclose(grid.pixel_to_map(cols, rows), (x, y), rtol=0, atol=1e-6 * ps
                               + 1e-9 * abs(x0) + 1e-9 * abs(y0))


def test_accumulate_counts_each_point_once(rng):
    grid = RasterGrid.from_bounds(0, 0, 10, 10, pixel_size=0.5)
    xy = rng.uniform(-1, 11, (5000, 2))
    total, count = accumulate(grid, xy[:, 0], xy[:, 1], np.ones(len(xy)))
    inside = ((xy >= 0) & (xy < 10)).all(axis=1)
    assert count.sum() == inside.sum()
    np.testing.assert_array_equal(total, count)
