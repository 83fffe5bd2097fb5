"""A ramp seen by two overlapping patches merges into one map box."""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.bev.grid import RasterGrid
from rampgis.detect.decode import boxes_from_mask, pixel_boxes_to_map
from rampgis.detect.merge import Mosaic, border_taper, nms


def _maps_for(window: RasterGrid, ramp_xy, rng):
    """Mask and heat maps of one patch that sees the ramp box (map coords) in it."""
    xmin, ymin, xmax, ymax = ramp_xy
    cols = np.arange(window.width)
    rows = np.arange(window.height)
    x, y = window.pixel_to_map(cols[None, :], rows[:, None])
    inside = (x > xmin) & (x < xmax) & (y > ymin) & (y < ymax)
    mask = np.where(inside, rng.uniform(0.7, 1, window.shape), rng.uniform(0, 0.1, window.shape))
    cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
    heat = np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * 0.3**2))
    return {"mask": mask, "heat": heat}


def test_two_overlapping_patches_give_one_box(rng):
    tile = RasterGrid.from_bounds(1000.0, 500.0, 1040.0, 520.0, pixel_size=0.2)
    a = tile.window(1000.0, 500.0, 1025.6, 520.0)
    b = tile.window(1019.2, 500.0, 1040.0, 520.0)  # 6.4 m overlap with a
    ramp = (1020.0, 505.0, 1024.0, 508.0)  # inside the overlap: seen by both
    mosaic = Mosaic(tile, {"mask": 1, "heat": 1})
    for w in (a, b):
        mosaic.add(w, _maps_for(w, ramp, rng), border_taper(w.shape, 16))
    maps = mosaic.result()
    boxes_px, scores = boxes_from_mask(maps["mask"], maps["heat"])
    assert len(boxes_px) == 1
    np.testing.assert_allclose(pixel_boxes_to_map(boxes_px, tile)[0], ramp, atol=0.21)
    # each patch alone also finds it: without merging there would be two boxes
    per_patch = [boxes_from_mask(**_maps_for(w, ramp, rng))[0] for w in (a, b)]
    assert [len(p) for p in per_patch] == [1, 1]


def test_mosaic_rejects_off_lattice_patch():
    tile = RasterGrid.from_bounds(0.0, 0.0, 10.0, 10.0, pixel_size=1.0)
    off = RasterGrid.from_bounds(0.5, 0.0, 5.5, 5.0, pixel_size=1.0)
    with pytest.raises(ValueError):
        Mosaic(tile, {"p": 1}).add(off, {"p": np.zeros(off.shape)})


def test_mosaic_multichannel_and_clipping():
    tile = RasterGrid.from_bounds(0.0, 0.0, 4.0, 4.0, pixel_size=1.0)
    big = RasterGrid.from_bounds(-2.0, -2.0, 6.0, 6.0, pixel_size=1.0)  # larger than tile
    m = Mosaic(tile, {"s": 2})
    m.add(big, {"s": np.ones((2, 8, 8)) * np.array([1.0, 3.0])[:, None, None]})
    out = m.result()["s"]
    assert out.shape == (2, 4, 4)
    np.testing.assert_allclose(out[1], 3.0)


def test_nms_keeps_best_of_overlapping():
    boxes = np.array([[0, 0, 10, 10], [1, 1, 10, 10], [20, 20, 30, 30]], float)
    assert sorted(nms(boxes, np.array([0.6, 0.9, 0.5])).tolist()) == [1, 2]
