"""Targets from constructed masks; decoders recover planted boxes; map conversion."""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.bev.grid import RasterGrid
from rampgis.detect.decode import (
    boxes_from_centres,
    boxes_from_mask,
    find_peaks,
    pixel_boxes_to_map,
)
from rampgis.detect.targets import instance_boxes, make_targets


def test_instance_boxes_from_constructed_mask():
    lab = np.zeros((40, 50), np.int32)
    lab[5:12, 3:20] = 1
    lab[30:38, 40:48] = 3
    lab[11, 25] = 1  # a stray pixel widens instance 1
    np.testing.assert_array_equal(instance_boxes(lab), [[3, 5, 26, 12], [40, 30, 48, 38]])
    assert instance_boxes(np.zeros((4, 4), int)).shape == (0, 4)


def test_make_targets_peak_size_and_mask():
    mask = np.zeros((64, 64))
    mask[10:30, 20:60] = 1
    box = np.array([[20, 10, 60, 30]], float)
    t = make_targets(mask, box, out_stride=2, pixel_size_m=0.2)
    assert t["heat"].shape == (32, 32)
    r, c = np.unravel_index(np.argmax(t["heat"]), t["heat"].shape)
    assert (r, c) == (10, 20) and t["heat"][r, c] == pytest.approx(1.0)
    assert np.exp(t["size"][0, r, c]) == pytest.approx(40 * 0.2)
    assert np.exp(t["size"][1, r, c]) == pytest.approx(20 * 0.2)
    assert t["size_weight"].sum() == 9
    assert t["mask"].sum() == pytest.approx(mask.sum() / 4)
    with pytest.raises(ValueError):
        make_targets(np.zeros((63, 64)), box, out_stride=2, pixel_size_m=0.2)


def test_target_centre_outside_patch_has_no_peak():
    t = make_targets(np.zeros((32, 32)), np.array([[-20.0, 0, -2, 10]]), out_stride=2,
                     pixel_size_m=0.2)
    assert t["heat"].max() == 0 and t["size_weight"].sum() == 0


def _planted(rng, box, shape=(80, 80)):
    c0, r0, c1, r1 = box
    mask = rng.uniform(0, 0.2, shape)
    mask[r0:r1, c0:c1] = rng.uniform(0.7, 1.0, (r1 - r0, c1 - c0))
    heat = np.zeros(shape)
    rows, cols = np.mgrid[: shape[0], : shape[1]]
    cy, cx = (r0 + r1) / 2, (c0 + c1) / 2
    heat = np.exp(-((rows + 0.5 - cy) ** 2 + (cols + 0.5 - cx) ** 2) / 8)
    return mask, heat


def test_mask_decoder_recovers_planted_box(rng):
    mask, heat = _planted(rng, (12, 20, 40, 36))
    boxes, scores = boxes_from_mask(mask, heat)
    np.testing.assert_array_equal(boxes, [[12, 20, 40, 36]])
    assert scores[0] > 0.9


def test_mask_decoder_splits_touching_ramps_by_peaks(rng):
    m1, h1 = _planted(rng, (10, 10, 30, 30))
    m2, h2 = _planted(rng, (30, 10, 50, 30))
    boxes, _ = boxes_from_mask(np.maximum(m1, m2), np.maximum(h1, h2))
    got = sorted(boxes.tolist())
    assert len(got) == 2
    np.testing.assert_allclose(got, [[10, 10, 30, 30], [30, 10, 50, 30]], atol=1)


def test_centre_decoder_recovers_planted_peak():
    heat = np.zeros((50, 50))
    heat[20, 30] = 0.95
    heat[21, 30] = 0.5  # a shoulder, not a peak
    size = np.stack([np.full((50, 50), np.log(3.0)), np.full((50, 50), np.log(2.0))])
    rows, cols, vals = find_peaks(heat)
    assert rows.tolist() == [20] and cols.tolist() == [30]
    boxes, scores = boxes_from_centres(heat, size, pixel_size_m=0.2)
    np.testing.assert_allclose(boxes, [[30.5 - 7.5, 20.5 - 5, 30.5 + 7.5, 20.5 + 5]])
    assert scores.tolist() == [0.95]


def test_pixel_boxes_to_map_in_feet_grid():
    g = RasterGrid.from_bounds(6000.0, 2000.0, 6100.0, 2100.0, pixel_size=0.5)
    mb = pixel_boxes_to_map(np.array([[10, 20, 14, 26]]), g)
    np.testing.assert_allclose(mb, [[6005.0, 2087.0, 6007.0, 2090.0]])


def test_relative_level_cuts_faint_and_confident_ramps_alike(rng):
    boxes = []
    for scale in (1.0, 0.45):
        mask = np.zeros((60, 60))
        rows, cols = np.mgrid[:60, :60]
        mask = scale * np.exp(-(((rows - 30) / 8.0) ** 2 + ((cols - 30) / 12.0) ** 2) ** 2)
        heat = np.exp(-((rows - 30) ** 2 + (cols - 30) ** 2) / 8.0)
        b, _ = boxes_from_mask(mask, heat, mask_threshold=0.1, relative=0.5)
        boxes.append(b[0])
    np.testing.assert_allclose(boxes[0], boxes[1], atol=1)
