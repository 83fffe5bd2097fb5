"""Ramp image: adaptive dilation formula, point <-> pixel mapping, label masks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.errors import InputDataError
from rampgis.segment.image import (
    adaptive_dilate,
    adaptive_kernel_sizes,
    codes_to_index,
    label_mask,
    ramp_image,
    reduce_image,
    reduce_labels,
    robust_plane,
)


def _occupancy_with_rho(counts: list[list[int]], patch: int = 32) -> np.ndarray:
    """Patches holding exactly ``counts[i][j]`` occupied pixels (first pixels in raster order)."""
    rows, cols = len(counts), len(counts[0])
    occ = np.zeros((rows * patch, cols * patch), bool)
    for i in range(rows):
        for j in range(cols):
            flat = np.zeros(patch * patch, bool)
            flat[: counts[i][j]] = True
            occ[i * patch:(i + 1) * patch, j * patch:(j + 1) * patch] = flat.reshape(patch, patch)
    return occ


def test_kernel_sizes_follow_the_formula():
    # rho = n / 1024 -> kappa = min(floor(512 / n), 50); empty -> kappa_max
    occ = _occupancy_with_rho([[1024, 512, 100], [11, 1, 0]])
    k = adaptive_kernel_sizes(occ, patch_px=32, kappa_max=50)
    assert k.tolist() == [[0, 1, 5], [46, 50, 50]]
    assert adaptive_kernel_sizes(occ, kappa_max=20).tolist() == [[0, 1, 5], [20, 20, 20]]


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 1024), st.integers(5, 60))
def test_kernel_size_matches_formula_for_any_count(n, kmax):
    occ = _occupancy_with_rho([[n]])
    assert adaptive_kernel_sizes(occ, kappa_max=kmax)[0, 0] == min(int(512 // n), kmax)


def test_kernel_sizes_reject_partial_patches():
    with pytest.raises(ValueError, match="multiple"):
        adaptive_kernel_sizes(np.zeros((40, 64), bool))


def test_dilation_fills_the_kernel_extent_of_a_sparse_patch():
    img = np.zeros((64, 64))
    img[8, 8] = 3.0  # top-left patch: rho = 1/1024 -> kappa 50; the others are empty
    img[40, 40] = 7.0
    out, filled = adaptive_dilate(img, global_px=1)
    # a 50-pixel square kernel centred on the pixel reaches 25 pixels up/left, 24 down/right
    assert filled[:33, :33].all()
    assert out[0, 0] == 3.0 and out[63, 63] == 7.0
    assert out[8, 8] == 3.0 and out[40, 40] == 7.0


def test_dense_patch_is_untouched_and_global_dilation_fills_pinholes():
    img = np.ones((32, 32))
    img[10, 10] = 0.0
    img[20, 20] = 5.0
    out, filled = adaptive_dilate(img, global_px=1)   # rho ~ 1 -> kappa 0
    assert out[10, 10] == 0.0 and not filled[10, 10]
    out, filled = adaptive_dilate(img, global_px=2)
    assert filled.all() and out[10, 10] == 1.0 and out[20, 20] == 5.0


def test_fill_only_false_is_a_max_filter():
    img = np.zeros((32, 32))
    img[::8, ::8] = 1.0
    img[0, 0] = 9.0                                   # rho = 16/1024 -> kappa 32
    out, _ = adaptive_dilate(img, global_px=1, fill_only=False)
    assert out[8, 8] == 9.0                           # measured pixel overwritten by the max
    out, _ = adaptive_dilate(img, global_px=1, fill_only=True)
    assert out[8, 8] == 1.0


def test_far_patches_stay_empty():
    img = np.zeros((128, 128))
    img[0, 0] = 1.0
    _, filled = adaptive_dilate(img, global_px=2)
    assert not filled[64:, 64:].any()


def _plane_crop(rng, n=20000, side=6.0):
    xy = rng.uniform(0, side, (n, 2))
    z = 0.02 * xy[:, 0] - 0.05 * xy[:, 1] + 10.0 + rng.normal(0, 0.003, n)
    labels = np.where(xy[:, 0] < side / 2, 120, 2).astype(np.uint8)
    inten = np.where(xy[:, 1] < side / 2, 30000, 10000).astype(np.uint16)
    return np.column_stack([xy, z]), inten, labels


def test_robust_plane_ignores_canopy(rng):
    xyz, _, _ = _plane_crop(rng)
    xyz[:4000, 2] += rng.uniform(2, 6, 4000)           # 20 % tree points above
    a, b, c = robust_plane(xyz)
    assert abs(a - 0.02) < 2e-3 and abs(b + 0.05) < 2e-3 and abs(c - 10.0) < 0.01


def test_ramp_image_channels_and_point_pixels_agree(rng):
    xyz, inten, labels = _plane_crop(rng)
    img = ramp_image(xyz, inten)
    assert img.channels.shape == (3, 256, 256) and img.channels.dtype == np.float32
    assert img.grid512.shape == (512, 512) and img.grid256.shape == (256, 256)
    # every point's pixel centre is within half a pixel of the point
    x, y = img.grid256.pixel_to_map(img.point_cols, img.point_rows)
    half = img.grid256.pixel_size / 2 + 1e-9
    assert np.all(np.abs(x - xyz[:, 0]) <= half) and np.all(np.abs(y - xyz[:, 1]) <= half)
    # dense uniform crop: full support, detrended height near mid-range (flat after detrend)
    inten_ch, height_ch, cover = img.channels
    assert (inten_ch > 0).mean() > 0.99
    assert abs(np.median(height_ch[height_ch > 0]) - 128 / 255) < 0.02
    assert 0 < cover.mean() <= 1
    # bright half (y < 3: bottom rows) brighter than the dark half
    assert inten_ch[200:, :].mean() > inten_ch[:56, :].mean() + 0.3


def test_points_above_the_plane_are_not_rendered(rng):
    xyz, inten, _ = _plane_crop(rng)
    xyz[:100, 2] += 3.0
    img = ramp_image(xyz, inten)
    assert not img.rendered[:100].any() and img.rendered[100:].all()


def test_label_mask_matches_point_labels(rng):
    xyz, inten, labels = _plane_crop(rng)
    img = ramp_image(xyz, inten)
    mask = label_mask(img, xyz, labels)
    assert mask.shape == (256, 256) and set(np.unique(mask)) <= {0, 1}
    per_point = mask[img.point_rows, img.point_cols]
    assert (per_point == codes_to_index(labels)).mean() > 0.98


def test_reduce_keeps_valid_means():
    ch = np.zeros((3, 4, 4), np.float32)
    ch[0, 0, 0], ch[1, 0, 0], ch[2, 0, 0] = 0.8, 0.4, 1.0
    out = reduce_image(ch, 2)
    assert out[0, 0, 0] == pytest.approx(0.8) and out[1, 0, 0] == pytest.approx(0.4)
    assert out[2, 0, 0] == pytest.approx(0.25)
    assert reduce_labels(np.full((4, 4), 3), 1).tolist() == [[3]]


def test_bad_input_is_a_clear_error():
    with pytest.raises(InputDataError):
        ramp_image(np.zeros((2, 3)), None)
    with pytest.raises(InputDataError):
        ramp_image(np.array([[0, 0, 0], [1, 1, np.nan], [2, 0, 1.0]]), None)
    with pytest.raises(InputDataError, match="intensity"):
        ramp_image(np.random.default_rng(0).uniform(0, 1, (10, 3)), np.ones(9))
