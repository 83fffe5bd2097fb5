"""Ground model, exact values: cell placement for any cell size, bilinear interpolation
between cell centres, the street band's inclusive edges, and every refused parameter."""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.bev.grid import RasterGrid
from rampgis.bev.ground import (
    STREET_ABOVE_M,
    STREET_BELOW_M,
    GroundAccumulator,
    GroundModel,
    ground_from_minima,
    street_level_mask,
)
from rampgis.errors import InputDataError
from rampgis.io import PointTile, parse_crs


def _cell_points(cell_m: float, cols: int, rows: int, z_of, *, c0: int = 3, r0: int = -2):
    """One point at the centre of every cell ``(c0 .. c0+cols-1, r0 .. r0+rows-1)`` with
    height ``z_of(i, j)`` (column, row offsets)."""
    i, j = np.meshgrid(np.arange(cols), np.arange(rows), indexing="ij")
    x = (c0 + i + 0.5) * cell_m
    y = (r0 + j + 0.5) * cell_m
    return np.column_stack([x.ravel(), y.ravel(), z_of(i, j).ravel().astype(float)])


@pytest.mark.parametrize("cell_m", [0.5, 1.0, 2.0])
def test_the_grid_covers_exactly_the_occupied_cells(cell_m):
    pts = _cell_points(cell_m, 4, 3, lambda i, j: 10.0 * i + j, c0=3, r0=-2)
    acc = GroundAccumulator(cell_m=cell_m, window_cells=1)
    acc.update(pts)
    g = acc.finish()
    assert g.grid.shape == (3, 4)
    assert g.grid.bounds == pytest.approx((3 * cell_m, -2 * cell_m, 7 * cell_m, 1 * cell_m))
    assert g.cell_m == cell_m
    # row 0 is north: the cell of the largest y
    np.testing.assert_array_equal(g.heights_m[0], [2.0, 12.0, 22.0, 32.0])
    np.testing.assert_array_equal(g.heights_m[:, 0], [2.0, 1.0, 0.0])
    # at every cell centre the model gives that cell's minimum exactly
    np.testing.assert_allclose(g.height_at(pts[:, 0], pts[:, 1]), pts[:, 2], atol=1e-12)


@pytest.mark.parametrize("cell_m", [0.5, 1.0])
def test_heights_between_cell_centres_are_bilinear(cell_m):
    """Between centres the height is bilinear in the four around: a quadratic field's
    value at a quarter of the way is the linear blend of its centre values (a spline of
    higher order would bend towards the quadratic)."""
    pts = _cell_points(cell_m, 6, 5, lambda i, j: i.astype(float) ** 2 + 3.0 * j, c0=0, r0=0)
    acc = GroundAccumulator(cell_m=cell_m, window_cells=1)
    acc.update(pts)
    g = acc.finish()
    # a quarter cell east and half a cell north of the centre of cell (2, 1)
    x, y = (2 + 0.5 + 0.25) * cell_m, (1 + 0.5 + 0.5) * cell_m
    want_x = 4.0 + 0.25 * (9.0 - 4.0)  # between i = 2 (4) and i = 3 (9)
    want = want_x + 3.0 * 1.5
    assert g.height_at(np.array([x]), np.array([y]))[0] == pytest.approx(want, abs=1e-12)
    # shapes follow the query
    q = g.height_at(np.full((2, 3), x), np.full((2, 3), y))
    assert q.shape == (2, 3) and np.allclose(q, want)
    # outside the raster the nearest edge value is held
    far = g.height_at(np.array([-50.0 * cell_m]), np.array([(0 + 0.5) * cell_m]))
    assert far[0] == pytest.approx(0.0, abs=1e-12)
    z = np.array([[x, y, want + 0.2]])
    assert g.height_above(z)[0] == pytest.approx(0.2, abs=1e-12)


def test_ground_from_minima_places_rows_and_columns():
    raw = np.array([[5.0, np.nan], [1.0, 2.0]])  # row 0 north
    g = ground_from_minima(raw, c0=-1, r1=4, cell_m=2.0, window_cells=1, percentile=50.0)
    assert g.grid.bounds == pytest.approx((-2.0, 6.0, 2.0, 10.0))
    np.testing.assert_array_equal(g.heights_m, [[5.0, 5.0], [1.0, 2.0]])  # nearest filled
    # the centre of the north-west cell (x -1, y 9) holds its value
    assert g.height_at(np.array([-1.0]), np.array([9.0]))[0] == pytest.approx(5.0)
    assert g.height_at(np.array([1.0]), np.array([7.0]))[0] == pytest.approx(2.0)
    # window 3: the median of each 3 x 3 neighbourhood (edges repeated)
    raw3 = np.arange(9.0).reshape(3, 3)
    g3 = ground_from_minima(raw3, c0=0, r1=2, cell_m=1.0, window_cells=3, percentile=50.0)
    assert g3.heights_m[1, 1] == 4.0 and g3.heights_m[0, 0] == 1.0


def test_street_band_edges_are_inclusive():
    h = np.array([-STREET_BELOW_M - 1e-9, -STREET_BELOW_M, 0.0, STREET_ABOVE_M,
                  STREET_ABOVE_M + 1e-9])
    assert street_level_mask(h).tolist() == [False, True, True, True, False]
    assert street_level_mask(np.array([0.0, 0.1]), 0.0, 0.0).tolist() == [True, False]
    assert street_level_mask([-0.1, 0.0], 0.1, 0.0).tolist() == [True, True]
    for below, above in ((-0.1, 0.5), (0.3, -0.1)):
        with pytest.raises(InputDataError, match="street band must be non-negative"):
            street_level_mask(h, below, above)


def test_accumulator_limits_are_named():
    GroundAccumulator(window_cells=1, percentile=0.0)  # both ends allowed
    GroundAccumulator(percentile=100.0)
    assert GroundAccumulator().percentile == 50.0 and GroundAccumulator().window_cells == 5
    for kwargs, match in (({"cell_m": 0.0}, "cell_m must be positive"),
                          ({"window_cells": 0}, "window_cells must be odd"),
                          ({"window_cells": 4}, "window_cells must be odd"),
                          ({"percentile": -0.5}, r"percentile must be in \[0, 100\]"),
                          ({"percentile": 100.5}, r"percentile must be in \[0, 100\]")):
        with pytest.raises(InputDataError, match=match):
            GroundAccumulator(**kwargs)
    acc = GroundAccumulator()
    with pytest.raises(InputDataError, match=r"<memory>: points must be \(n, 3\)"):
        acc.update(np.zeros((4, 2)))
    hint = r"drop them first \(e.g. pdal translate with a filters.range on X, Y, Z\)$"
    with pytest.raises(InputDataError, match=r"<memory>: some coordinates are NaN.*" + hint):
        acc.update(np.array([[0.0, 0.0, np.nan]]))
    with pytest.raises(InputDataError, match="<memory>: no points"):
        acc.finish()
    grid = RasterGrid.from_bounds(0.0, 0.0, 2.0, 2.0, pixel_size=1.0)
    with pytest.raises(InputDataError, match=r"ground heights \(3, 3\) do not match"):
        GroundModel(grid, np.zeros((3, 3)))


def test_a_point_tile_is_taken_for_its_points(rng):
    pts = np.column_stack([rng.uniform(0, 20, (3000, 2)), rng.normal(5.0, 0.01, 3000)])
    tile = PointTile(xyz_m=pts, intensity=None, classification=np.full(3000, 2, np.uint8),
                     crs=parse_crs("EPSG:32610"), origin=np.zeros(3))
    a = GroundModel.from_points(tile)
    b = GroundModel.from_points(pts)
    acc = GroundAccumulator()
    acc.update(tile)
    np.testing.assert_array_equal(a.heights_m, b.heights_m)
    np.testing.assert_array_equal(acc.finish().heights_m, b.heights_m)


def test_later_updates_merge_the_earlier_cells_in_place():
    """Updates that widen the occupied cells in x and y differently (the dense grid's
    corner moves) keep every earlier cell's minimum in its own cell."""
    rng = np.random.default_rng(5)
    parts = [np.column_stack([rng.uniform(x0, x1, 500), rng.uniform(y0, y1, 500),
                              rng.normal(z, 0.01, 500)])
             for (x0, x1, y0, y1, z) in ((10.0, 14.0, -3.0, 1.0, 1.0),
                                         (4.0, 9.0, 6.0, 9.0, 2.0),
                                         (16.0, 19.0, -9.0, -6.0, 3.0))]
    acc = GroundAccumulator(window_cells=1)
    for p in parts:
        acc.update(p)
    one = GroundAccumulator(window_cells=1)
    one.update(np.concatenate(parts))
    a, b = acc.finish(), one.finish()
    assert a.grid == b.grid
    np.testing.assert_array_equal(a.heights_m, b.heights_m)
    # the middle of each part holds that part's height
    for p in parts:
        mid = p.mean(axis=0)
        assert a.height_at(mid[:1], mid[1:2])[0] == pytest.approx(mid[2], abs=0.05)
