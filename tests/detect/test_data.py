"""Pre-rendering labeled points into fine sums with ramp instances."""

from __future__ import annotations

import numpy as np
import pyproj

from rampgis.detect.data import FineRaster, load_fine, prerender
from rampgis.io import PointTile


def _labeled_tile(rng) -> PointTile:
    n = 20_000
    xy = rng.uniform(0, 12, (n, 2))
    cls = np.full(n, 2, np.uint8)
    a = (np.abs(xy[:, 0] - 3) < 1) & (np.abs(xy[:, 1] - 3) < 0.8)
    b = (np.abs(xy[:, 0] - 9) < 1.2) & (np.abs(xy[:, 1] - 8) < 1)
    cls[a] = 120
    cls[b & (xy[:, 0] < 9)] = 122
    cls[b & (xy[:, 0] >= 9)] = 121
    z = rng.normal(0, 0.005, n)
    return PointTile(np.column_stack([xy, z]), rng.integers(500, 900, n).astype(np.uint16), cls,
                     pyproj.CRS("EPSG:32610"), np.array([500_000.0, 4_200_000.0, 0.0]),
                     source="toy.laz")


def test_prerender_instances_and_sums(tmp_path, rng):
    tile = _labeled_tile(rng)
    o = tile.origin[:2]
    outlines = [o + np.array([[2, 2], [4, 2], [4, 4], [2, 4]]),
                o + np.array([[7.5, 6.8], [10.5, 6.8], [10.5, 9.2], [7.5, 9.2]])]
    fine = prerender(tile, pixel_m=0.1, outlines_crs=outlines)
    assert fine.count.sum() == len(tile)  # all points are at street level
    assert fine.n_instances == 2
    for k, (cx, cy) in enumerate([(3, 3), (9, 8)], start=1):
        x, y = fine.instance_pixels(k)
        assert abs(x.mean() - cx) < 0.1 and abs(y.mean() - cy) < 0.1
    t_mean = fine.t_sum.sum() / fine.count.sum()
    assert 0.3 < t_mean < 0.7  # normalised by the 1st-99th percentile range
    back = load_fine(fine.save(tmp_path / "f.npz"))
    assert isinstance(back, FineRaster) and back.pixel_m == 0.1
    np.testing.assert_array_equal(back.inst, fine.inst)


def test_prerender_one_instance_without_outlines(rng):
    fine = prerender(_labeled_tile(rng), pixel_m=0.2)
    assert fine.n_instances == 1
