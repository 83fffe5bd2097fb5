"""Ramp image: adaptive dilation formula, point <-> pixel mapping, label masks."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.errors import InputDataError
from rampgis.segment.image import (
    _down2,
    _square_grid,
    _to_byte,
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


# --------------------------------------------------------------------------------------
# Exact expectations on tiny inputs
# --------------------------------------------------------------------------------------


def _reference_kernels(occ: np.ndarray, patch: int, kmax: int) -> np.ndarray:
    """Eq. 1 with integer arithmetic: ``min(P // (2 n), kmax)``, ``kmax`` for empty patches."""
    h, w = occ.shape
    out = np.empty((h // patch, w // patch), np.int64)
    for i in range(h // patch):
        for j in range(w // patch):
            n = int(occ[i * patch:(i + 1) * patch, j * patch:(j + 1) * patch].sum())
            out[i, j] = min(patch * patch // (2 * n), kmax) if n else kmax
    return out


def _window_max(src: np.ndarray, r: int, c: int, k: int) -> np.ndarray:
    """Max of *src* over the even/odd square kernel *k* at (r, c), clipped to the image.

    A kernel of side k covers ``(k - 1) // 2`` pixels up/left and ``k // 2`` down/right.
    """
    _, h, w = src.shape
    r0, r1 = max(0, r - (k - 1) // 2), min(h, r + k // 2 + 1)
    c0, c1 = max(0, c - (k - 1) // 2), min(w, c + k // 2 + 1)
    return src[:, r0:r1, c0:c1].max(axis=(1, 2))


def _reference_dilate(stack, occ, patch, kmax, global_px, fill_only):
    """Pixel-by-pixel adaptive + global dilation (no windows, no margins)."""
    kappa = _reference_kernels(occ, patch, kmax)
    _, h, w = stack.shape
    out = stack.copy()
    for r in range(h):
        for c in range(w):
            k = int(kappa[r // patch, c // patch])
            if k > 1 and not (fill_only and occ[r, c]):
                out[:, r, c] = _window_max(stack, r, c, k)
    if global_px > 1:
        src = out.copy()
        for r in range(h):
            for c in range(w):
                if not (fill_only and (src[:, r, c] > 0).any()):
                    out[:, r, c] = _window_max(src, r, c, global_px)
    return out, (out > 0).any(axis=0)


def test_kernel_sizes_defaults_dtype_and_empty_patches():
    occ = _occupancy_with_rho([[0, 1], [256, 1024]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")                   # 1 / 0 on the empty patch is silent
        k = adaptive_kernel_sizes(occ)
    assert k.dtype == np.int64 and k.tolist() == [[50, 50], [2, 0]]
    # non-bool occupancy (e.g. a value image) counts non-zero pixels
    assert adaptive_kernel_sizes(occ * 7.5, 32, 50).tolist() == [[50, 50], [2, 0]]
    # per-patch counts on a 2 x 3 layout of 4-pixel patches (16 pixels each)
    occ4 = _occupancy_with_rho([[0, 1, 2], [3, 4, 16]], patch=4)
    assert adaptive_kernel_sizes(occ4, 4, 7).tolist() == [[7, 7, 4], [2, 2, 0]]
    assert adaptive_kernel_sizes(occ4, 4, 3).tolist() == [[3, 3, 3], [2, 2, 0]]


@pytest.mark.parametrize("shape", [(32, 40), (40, 32), (8, 8)])
def test_kernel_sizes_reject_either_side_not_a_multiple(shape):
    with pytest.raises(ValueError, match=rf"{shape[0]} x {shape[1]} is not a multiple of the 32"):
        adaptive_kernel_sizes(np.zeros(shape, bool))


@pytest.mark.parametrize("kmax, filled_right", [(8, [8, 9, 10, 11]), (9, [8, 9, 10, 11])])
@pytest.mark.parametrize("transpose", [False, True])
def test_dilation_reaches_into_the_next_patch_below_or_right(kmax, filled_right, transpose):
    # empty 8-pixel patch (kappa = kmax) left of a dense one holding value = column;
    # a pixel looks kmax // 2 columns to the right, so col 7 gets col 7 + 4 = 11
    img = np.zeros((8, 16))
    img[:, 8:] = np.arange(8, 16)
    expected = np.zeros((8, 16))
    expected[:, 4:8] = filled_right
    expected[:, 8:] = np.arange(8, 16)
    if transpose:
        img, expected = img.T.copy(), expected.T
    out, filled = adaptive_dilate(img, patch_px=8, kappa_max=kmax, global_px=1)
    assert out.tolist() == expected.tolist()
    assert filled.tolist() == (expected > 0).tolist()


@pytest.mark.parametrize("kmax, filled_left", [(8, [11, 10, 9]), (9, [12, 11, 10, 9])])
@pytest.mark.parametrize("transpose", [False, True])
def test_dilation_reaches_into_the_next_patch_above_or_left(kmax, filled_left, transpose):
    # dense patch holding 16 - column, then an empty patch: a pixel looks (kmax - 1) // 2
    # columns to the left, so col 8 gets col 8 - 3 (value 11) for kmax 8, col 4 for kmax 9
    img = np.zeros((8, 16))
    img[:, :8] = 16 - np.arange(8)
    expected = img.copy()
    expected[:, 8:8 + len(filled_left)] = filled_left
    if transpose:
        img, expected = img.T.copy(), expected.T
    out, _ = adaptive_dilate(img, patch_px=8, kappa_max=kmax, global_px=1)
    assert out.tolist() == expected.tolist()


def test_kernel_two_patch_far_from_the_origin_is_dilated():
    # 2-pixel patches, all dense but patch (6, 6) holding one of its four pixels:
    # rho 1/4 -> kappa 2, a pixel takes the max of itself, right, below and below-right
    img = 1.0 + np.arange(256, dtype=float).reshape(16, 16)   # value = 1 + 16 r + c
    img[12, 13] = img[13, 12] = img[13, 13] = 0.0
    out, filled = adaptive_dilate(img, patch_px=2, kappa_max=50, global_px=1)
    assert (out[12, 13], out[13, 12], out[13, 13]) == (1 + 13 * 16 + 14, 1 + 14 * 16 + 13,
                                                       1 + 14 * 16 + 14)
    assert filled.all()
    untouched = np.ones((16, 16), bool)
    untouched[12:14, 12:14] = False
    assert (out[untouched] == img[untouched]).all() and out[12, 12] == img[12, 12]


def test_global_dilation_fills_from_right_and_below_only():
    img = np.array([[1.0, 2.0, 3.0, 4.0],
                    [5.0, 0.0, 0.5, 8.0],
                    [9.0, 1.0, 11.0, 12.0],
                    [13.0, 14.0, 15.0, 0.0]])
    occ = img > 0                                      # 14 / 16 -> kappa 0 (no adaptive step)
    out, filled = adaptive_dilate(img, patch_px=4, kappa_max=50, global_px=2)
    expected = img.copy()
    expected[1, 1] = 11.0                              # max of (1..2, 1..2)
    assert out.tolist() == expected.tolist()           # (3, 3) has nothing right or below
    assert filled.tolist() == (expected > 0).tolist() and not filled[3, 3]
    out_max, filled_max = adaptive_dilate(img, occ, patch_px=4, global_px=2, fill_only=False)
    assert out_max.tolist() == [[5.0, 3.0, 8.0, 8.0],
                                [9.0, 11.0, 12.0, 12.0],
                                [14.0, 15.0, 15.0, 12.0],
                                [14.0, 15.0, 15.0, 0.0]]
    assert filled_max.sum() == 15
    out3, _ = adaptive_dilate(img, patch_px=4, global_px=3)
    assert out3[3, 3] == 15.0 and out3[1, 1] == 11.0 and out3[1, 2] == 0.5


def test_global_dilation_is_per_channel():
    img = np.zeros((2, 4, 4))
    img[0] = 1.0
    img[1] = 9.0
    img[:, 0, 0] = 0.0
    img[1, 1, 1] = 20.0
    out, filled = adaptive_dilate(img, patch_px=4, global_px=2)
    assert out[:, 0, 0].tolist() == [1.0, 20.0] and filled.all()
    assert out[0].max() == 1.0


def test_explicit_occupancy_overrides_the_values():
    img = np.zeros((8, 8))
    img[0, 0] = 4.0
    # declared fully measured -> kappa 0 everywhere, only the global step fills
    out, _ = adaptive_dilate(img, np.ones((8, 8), np.uint8), patch_px=4, global_px=1)
    assert out.tolist() == img.tolist()
    # integer occupancy is read as bool
    occ = np.zeros((8, 8), np.int64)
    occ[0, 0] = 1
    a, fa = adaptive_dilate(img, occ, patch_px=4, kappa_max=3, global_px=1)
    b, fb = adaptive_dilate(img, occ.astype(bool), patch_px=4, kappa_max=3, global_px=1)
    assert a.tolist() == b.tolist() and fa.tolist() == fb.tolist()
    assert a[:2, :2].tolist() == [[4.0, 4.0], [4.0, 4.0]] and a[2, 2] == 0.0
    # so is a float (weight) image
    c, fc = adaptive_dilate(img, occ * 2.5, patch_px=4, kappa_max=3, global_px=1)
    assert c.tolist() == b.tolist() and fc.tolist() == fb.tolist()


def test_dilation_defaults():
    rng = np.random.default_rng(7)
    img = np.zeros((64, 64))
    img[rng.integers(0, 64, 12), rng.integers(0, 64, 12)] = rng.uniform(1, 5, 12)
    dense = rng.uniform(1, 2, (32, 32))
    dense[rng.uniform(size=(32, 32)) < 0.3] = 0.0
    img[:32, 32:] = dense
    out, filled = adaptive_dilate(img)
    ref, ref_filled = adaptive_dilate(img, None, patch_px=32, kappa_max=50, global_px=2,
                                      fill_only=True)
    assert out.tolist() == ref.tolist() and filled.tolist() == ref_filled.tolist()
    for other in ({"kappa_max": 51}, {"global_px": 3}, {"fill_only": False},
                  {"patch_px": 64}):
        assert adaptive_dilate(img, **other)[0].tolist() != out.tolist(), other


@pytest.mark.parametrize("patch, kmax", [(2, 50), (4, 3), (4, 4), (4, 7), (8, 5), (8, 50)])
@pytest.mark.parametrize("fill_only", [True, False])
def test_dilation_matches_pixelwise_reference(patch, kmax, fill_only):
    rng = np.random.default_rng(patch * 100 + kmax)
    h, w = 4 * patch, 6 * patch
    density = rng.choice([0.0, 0.02, 0.1, 0.2, 0.3, 0.6, 1.0], (h // patch, w // patch))
    occ = rng.uniform(size=(h, w)) < np.repeat(np.repeat(density, patch, 0), patch, 1)
    stack = np.where(occ, rng.integers(1, 20, (2, h, w)) / 4.0, 0.0)
    for global_px in (1, 2):
        expected, exp_filled = _reference_dilate(stack, occ, patch, kmax, global_px, fill_only)
        out, filled = adaptive_dilate(stack, occ, patch_px=patch, kappa_max=kmax,
                                      global_px=global_px, fill_only=fill_only)
        assert out.shape == stack.shape and out.dtype == stack.dtype
        assert np.array_equal(out, expected) and np.array_equal(filled, exp_filled)
        # one channel given as 2-D comes back 2-D
        out1, filled1 = adaptive_dilate(stack[1], occ, patch_px=patch, kappa_max=kmax,
                                        global_px=global_px, fill_only=fill_only)
        exp1, expf1 = _reference_dilate(stack[1:], occ, patch, kmax, global_px, fill_only)
        assert np.array_equal(out1, exp1[0]) and np.array_equal(filled1, expf1)


def test_removing_the_window_margin_loses_values_from_neighbour_patches():
    # the neighbours that feed an empty patch lie outside its own window
    img = np.zeros((64, 64))
    img[:32, :] = np.where(np.add.outer(np.arange(32), np.arange(64)) % 3 == 0, 2.0, 0.0)
    img[10, 40] = 0.0
    img[31, 20] = 6.0                                  # last row above the empty patches
    out, filled = adaptive_dilate(img, global_px=1)
    assert adaptive_kernel_sizes(img > 0).tolist() == [[1, 1], [50, 50]]
    # a pixel looks 24 rows up: rows 32..55 still see row 31
    assert out[32:56, 20].tolist() == [6.0] * 24 and out[32, 60] == 2.0
    assert filled[32:56].all() and not filled[56:].any()


# --------------------------------------------------------------------------------------
# Small private helpers, exactly
# --------------------------------------------------------------------------------------


def test_to_byte_maps_and_clips():
    v = np.array([-5.0, 0.0, 2.5, 5.0, 7.5, 10.0, 25.0])
    assert _to_byte(v, 0.0, 10.0).tolist() == [1.0, 1.0, 64.5, 128.0, 191.5, 255.0, 255.0]
    assert _to_byte(np.array([-3.0, 1.0]), -3.0, 1.0).tolist() == [1.0, 255.0]
    # degenerate range (lo == hi or hi < lo): unit span
    assert _to_byte(np.array([10.0, 10.5, 9.0, 12.0]), 10.0, 10.0).tolist() == [
        1.0, 128.0, 1.0, 255.0]
    assert _to_byte(np.array([4.25]), 4.0, 3.0).tolist() == [64.5]


def test_down2_averages_valid_pixels_only():
    stack = np.array([[[1.0, 3.0, 0.0, 8.0],
                       [5.0, 7.0, 0.0, 0.0],
                       [0.0, 0.0, 2.0, 2.0],
                       [0.0, 0.0, 6.0, 2.0]]])
    valid = (stack > 0)
    out = _down2(stack, valid)
    assert out.tolist() == [[[4.0, 8.0], [0.0, 3.0]]]
    two = _down2(np.stack([stack[0], 2 * stack[0]]), valid)
    assert two[1].tolist() == [[8.0, 16.0], [0.0, 6.0]]


def test_square_grid_is_centred_and_square():
    g = _square_grid(np.array([10.0, 14.0, 12.0]), np.array([100.0, 101.0, 100.5]), 8)
    side = 4.0 * (1 + 1e-6)
    assert g.shape == (8, 8)
    assert g.pixel_size == pytest.approx(side / 8, rel=1e-12)
    assert g.bounds == pytest.approx((12 - side / 2, 100.5 - side / 2,
                                      12 + side / 2, 100.5 + side / 2), rel=1e-12)
    # y wider than x
    g = _square_grid(np.array([3.0, 3.5]), np.array([-7.0, -1.0]), 4)
    assert g.bounds == pytest.approx((3.25 - 3 * (1 + 1e-6), -4 - 3 * (1 + 1e-6),
                                      3.25 + 3 * (1 + 1e-6), -4 + 3 * (1 + 1e-6)), rel=1e-12)
    # a single location gets the minimum 1 mm side
    g = _square_grid(np.array([5.0, 5.0]), np.array([6.0, 6.0]), 4)
    assert g.pixel_size == pytest.approx(1e-3 * (1 + 1e-6) / 4, rel=1e-12)
    assert g.bounds[0] == pytest.approx(5.0 - 5e-4 * (1 + 1e-6), rel=1e-12)


# --------------------------------------------------------------------------------------
# ramp_image on hand-placed points
# --------------------------------------------------------------------------------------


def _pixel_crop(pixels, side: int):
    """Points at the centres of *pixels* ``(row, col)`` of a *side*-pixel grid.

    Two corner points at map (0, 0) and (side, side) pin the grid: it then spans
    ``side * (1 + 1e-6)`` metres, so pixel (r, c) holds map ``(c + 0.5, side - 0.5 - r)``
    and the corners land in pixels (side - 1, 0) and (0, side - 1).
    """
    pts = [(c + 0.5, side - 0.5 - r, 0.0) for r, c in pixels]
    pts += [(0.0, 0.0, 0.0), (float(side), float(side), 0.0)]
    occ = np.zeros((side, side), bool)
    for r, c in pixels:
        occ[r, c] = True
    occ[side - 1, 0] = occ[0, side - 1] = True
    return np.array(pts), occ


SPARSE_PIXELS = [(1, 1), (2, 2), (2, 3), (5, 9), (6, 9), (9, 14), (10, 3), (12, 12),
                 (13, 12), (14, 13), (15, 15), (0, 0), (4, 4), (4, 5), (5, 4), (5, 5),
                 (7, 7), (8, 8)]


@pytest.mark.parametrize("patch, kmax, fill_only", [(4, 5, True), (4, 8, False), (8, 3, True)])
def test_ramp_image_on_known_pixels(patch, kmax, fill_only):
    xyz, occ = _pixel_crop(SPARSE_PIXELS, 16)
    img = ramp_image(xyz, None, image_px=16, patch_px=patch, kappa_max=kmax,
                     fill_only=fill_only)
    assert img.grid512.shape == (16, 16) and img.grid256.shape == (8, 8)
    assert all(type(n) is int for n in (*img.grid512.shape, *img.grid256.shape))
    assert img.grid512.pixel_size == pytest.approx(1 + 1e-6, rel=1e-12)
    assert img.grid256.pixel_size == pytest.approx(2 * (1 + 1e-6), rel=1e-12)
    assert img.grid256.bounds == pytest.approx(img.grid512.bounds, rel=1e-12)
    stack = np.where(occ, 128.0, 0.0)[None]
    _, exp_filled = _reference_dilate(stack, occ, patch, kmax, 2, fill_only)
    assert np.array_equal(img.filled512, exp_filled)
    # the parameters matter on this crop
    assert not np.array_equal(_reference_dilate(stack, occ, {4: 8, 8: 4}[patch],
                                                kmax, 2, fill_only)[1], exp_filled)
    assert not np.array_equal(_reference_dilate(stack, occ, patch, kmax + 1, 2,
                                                fill_only)[1], exp_filled)
    # flat crop without intensity: 128 on both value channels wherever the support is
    support = exp_filled.reshape(8, 2, 8, 2).any(axis=(1, 3))
    assert img.channels.dtype == np.float32 and img.channels.shape == (3, 8, 8)
    for ch in (0, 1):
        assert img.channels[ch].tolist() == np.where(support, np.float32(128 / 255),
                                                     0.0).tolist()
    assert img.channels[2].tolist() == occ.reshape(8, 2, 8, 2).mean(axis=(1, 3)).tolist()
    # every point keeps its 256-pixel: row // 2, col // 2
    rows = [r // 2 for r, _ in SPARSE_PIXELS] + [7, 0]
    cols = [c // 2 for _, c in SPARSE_PIXELS] + [0, 7]
    assert img.point_rows.dtype == np.int64 and img.point_cols.dtype == np.int64
    assert img.point_rows.tolist() == rows and img.point_cols.tolist() == cols
    assert img.rendered.all()
    # round trip: the pixel centres give the points back (to the 1e-6 stretch)
    x, y = img.grid512.pixel_to_map([c for _, c in SPARSE_PIXELS], [r for r, _ in SPARSE_PIXELS])
    assert np.allclose(x, xyz[:-2, 0], atol=1e-4) and np.allclose(y, xyz[:-2, 1], atol=1e-4)


def test_ramp_image_defaults():
    rng = np.random.default_rng(11)
    xy = rng.uniform(0, 5, (300, 2))
    z = 0.02 * xy[:, 0] + rng.normal(0, 0.01, 300)
    z[:5] += [0.25, 1.0, 1.5, -0.5, 0.6]
    xyz = np.column_stack([xy, z])
    inten = rng.uniform(100, 200, 300)
    img = ramp_image(xyz, inten)
    ref = ramp_image(xyz, inten, image_px=512, patch_px=32, kappa_max=50,
                     height_range_m=0.30, max_above_m=0.8, fill_only=True)
    assert np.array_equal(img.channels, ref.channels)
    assert img.rendered.tolist() == ref.rendered.tolist()
    assert img.rendered[:5].tolist() == [True, False, False, True, True]
    for other in ({"kappa_max": 51}, {"height_range_m": 1.3}, {"fill_only": False},
                  {"patch_px": 16}):
        assert not np.array_equal(ramp_image(xyz, inten, **other).channels, img.channels), other
    assert ramp_image(xyz, inten, max_above_m=1.8).rendered[:5].tolist() == [True] * 5


def _dense_crop(side: int = 10):
    """One point at every pixel centre of a *side* grid (extent ``side - 1``) + a duplicate."""
    r, c = np.divmod(np.arange(side * side), side)
    xyz = np.column_stack([c + 0.5, side - 0.5 - r, np.zeros(side * side)])
    xyz = np.vstack([xyz, xyz[:1]])                      # 2nd point in pixel (0, 0)
    return xyz, np.append(r, 0), np.append(c, 0)


def test_ramp_image_dense_values_are_exact():
    xyz, r, c = _dense_crop()
    n = len(xyz)                                         # 101 -> percentiles 2/98 = sorted[2]/[98]
    inten = 10.0 * np.arange(n)[::-1]                    # sorted[2] = 20, sorted[98] = 980
    dz = np.zeros(n)
    dz[[0, 100]] = [0.15, -0.15]                         # pixel (0, 0): mean of 2 points
    dz[[11, 22, 33, 44]] = [0.15, -0.45, 0.5, 0.8]      # clipped at +-0.30; 0.8 still drawn
    xyz[:, 2] = dz
    img = ramp_image(xyz, inten, image_px=10, patch_px=5)
    assert img.rendered.all()
    ib = 1.0 + 254.0 * np.clip((inten - 20.0) / 960.0, 0, 1)
    hb = 1.0 + 254.0 * np.clip((dz + 0.3) / 0.6, 0, 1)
    pix_i, pix_h = np.zeros((10, 10)), np.zeros((10, 10))
    cnt = np.zeros((10, 10))
    np.add.at(pix_i, (r, c), ib)
    np.add.at(pix_h, (r, c), hb)
    np.add.at(cnt, (r, c), 1)
    pix_i, pix_h = pix_i / cnt, pix_h / cnt
    assert pix_h[0, 0] == pytest.approx(128.0) and pix_h[1, 1] == pytest.approx(191.5)
    assert pix_h[2, 2] == 1.0 and pix_h[3, 3] == 255.0 and pix_h[4, 4] == 255.0
    exp_i = pix_i.reshape(5, 2, 5, 2).mean(axis=(1, 3)) / 255
    exp_h = pix_h.reshape(5, 2, 5, 2).mean(axis=(1, 3)) / 255
    assert np.allclose(img.channels[0], exp_i, atol=1e-6, rtol=0)
    assert np.allclose(img.channels[1], exp_h, atol=1e-6, rtol=0)
    assert img.channels[2].tolist() == np.ones((5, 5)).tolist()
    assert img.filled512.all()
    # plain max filter on the same dense crop: each pixel takes its forward 2 x 2 max
    mx = ramp_image(xyz, inten, image_px=10, patch_px=5, fill_only=False)
    pad = np.pad(pix_h, ((0, 1), (0, 1)), mode="edge")
    fwd = np.maximum.reduce([pad[:-1, :-1], pad[1:, :-1], pad[:-1, 1:], pad[1:, 1:]])
    assert np.allclose(mx.channels[1], fwd.reshape(5, 2, 5, 2).mean(axis=(1, 3)) / 255,
                       atol=1e-6, rtol=0)
    # the height range scales the bytes
    wide = ramp_image(xyz, inten, image_px=10, patch_px=5, height_range_m=0.6)
    # block (0, 0): pixel (0, 0) averages 159.75 and 96.25, pixel (1, 1) holds 159.75
    assert wide.channels[1][0, 0] * 255 == pytest.approx((3 * 128 + 159.75) / 4, abs=1e-4)


def test_ramp_image_tilted_plane_is_detrended():
    xyz, r, c = _dense_crop()
    xyz[:, 2] = 0.1 * xyz[:, 0] - 0.05 * xyz[:, 1] + 2.0
    xyz[55, 2] += 0.2                                    # pixel (5, 5)
    xyz[[56, 66, 65], 2] += 5.0                          # canopy over pixels (5,6), (6,6), (6,5)
    img = ramp_image(xyz, None, image_px=10, patch_px=5)
    assert img.rendered.tolist() == [i not in (56, 66, 65) for i in range(len(xyz))]
    # block (2, 2) = pixels (4..5, 4..5): three flat (128) and the +0.2 bump
    bump = 1.0 + 254.0 * 0.5 / 0.6
    assert img.channels[1][2, 2] * 255 == pytest.approx((3 * 128 + bump) / 4, abs=1e-4)
    assert img.channels[1][1, 1] * 255 == pytest.approx(128.0, abs=1e-4)
    # blocks (2, 3), (3, 2), (3, 3) each lost one measured pixel, refilled at 128
    assert [img.channels[2][i, j] for i, j in ((2, 3), (3, 2), (3, 3), (2, 2))] == [
        0.75, 0.75, 0.75, 1.0]
    assert img.channels[1][3, 3] * 255 == pytest.approx(128.0, abs=1e-4)
    assert img.filled512.all()


def test_points_exactly_at_the_height_limit_are_drawn():
    xyz, _, _ = _dense_crop()
    xyz[[10, 20, 30], 2] = [0.8, 0.8 + 1e-9, 0.5]
    img = ramp_image(xyz, None, image_px=10, patch_px=5)
    assert img.rendered[[10, 20, 30]].tolist() == [True, False, True]
    low = ramp_image(xyz, None, image_px=10, patch_px=5, max_above_m=0.4)
    assert low.rendered[[10, 20, 30]].tolist() == [False, False, False]
    assert low.rendered.sum() == len(xyz) - 3


def test_nothing_rendered_gives_an_empty_image():
    xyz, _, _ = _dense_crop()
    img = ramp_image(xyz, np.arange(len(xyz)), image_px=10, patch_px=5, max_above_m=-1.0)
    assert not img.rendered.any() and not img.filled512.any()
    assert img.channels.tolist() == np.zeros((3, 5, 5)).tolist()


@pytest.mark.parametrize("origin, rows, cols", [
    ((2153276.902, 8589195.577), [255, 0, 128], [0, 255, 128]),
    ((8693257.549, 6798319.526), [255, 0, 128], [0, 255, 128]),
])
def test_far_coordinates_with_a_tiny_extent_stay_inside_the_grid(origin, rows, cols):
    # rounding at ~1e6..1e7 m puts the far corner one pixel outside before clipping
    x0, y0 = origin
    xyz = np.array([[x0, y0, 0.0], [x0 + 1e-3, y0 + 1e-3, 0.0], [x0 + 5e-4, y0 + 5e-4, 0.0]])
    img = ramp_image(xyz, None)
    assert img.point_rows.tolist() == rows and img.point_cols.tolist() == cols


def test_float32_input_gives_the_float64_result():
    rng = np.random.default_rng(3)
    xyz = np.column_stack([rng.uniform(0, 3.3, 400), rng.uniform(0, 2.7, 400),
                           0.05 * rng.uniform(0, 1, 400)]).astype(np.float32)
    inten = (30000 + rng.uniform(0, 97, 400)).astype(np.float32)
    a = ramp_image(xyz, inten, image_px=64, patch_px=8)
    b = ramp_image(xyz.astype(np.float64), inten.astype(np.float64), image_px=64, patch_px=8)
    assert a.grid512.transform == b.grid512.transform
    assert np.array_equal(a.channels, b.channels)
    assert np.array_equal(robust_plane(xyz), robust_plane(xyz.astype(np.float64)))
    # the flat start (median height) is taken in float64 too
    two = np.array([[0.0, 0.0, 0.1], [1.0, 1.0, 0.2]], np.float32)
    assert robust_plane(two).tolist() == [0.0, 0.0, (np.float64(two[0, 2]) + two[1, 2]) / 2]
    # half-precision intensity is scaled in float64
    half = ramp_image(xyz, inten.astype(np.float16) - np.float16(29952), image_px=64, patch_px=8)
    ref = ramp_image(xyz, (inten.astype(np.float16) - np.float16(29952)).astype(np.float64),
                     image_px=64, patch_px=8)
    assert np.array_equal(half.channels, ref.channels)
    # a boolean intensity reads as 0 / 1
    flag = inten > np.median(inten)
    assert np.array_equal(ramp_image(xyz, flag, image_px=64, patch_px=8).channels,
                          ramp_image(xyz, flag.astype(float), image_px=64, patch_px=8).channels)


def test_ramp_image_input_checks():
    rng = np.random.default_rng(0)
    ok = ramp_image(rng.uniform(0, 1, (3, 3)), None, image_px=8, patch_px=4)
    assert ok.rendered.tolist() == [True] * 3
    with pytest.raises(InputDataError, match=r"at least 3 points \(n, 3\), got \(2, 3\)"):
        ramp_image(np.zeros((2, 3)), None)
    for bad in (np.zeros((5, 4)), np.zeros((5, 2)), np.zeros(9), np.zeros((3, 3, 1))):
        with pytest.raises(InputDataError, match="at least 3 points"):
            ramp_image(bad, None)
    for value in (np.nan, np.inf):
        xyz = rng.uniform(0, 1, (5, 3))
        xyz[2, 1] = value
        with pytest.raises(InputDataError, match="^a ramp image needs finite coordinates$"):
            ramp_image(xyz, None)
    with pytest.raises(InputDataError, match="^9 intensity values for 10 points$"):
        ramp_image(rng.uniform(0, 1, (10, 3)), np.ones(9))
    with pytest.raises(ValueError, match="^image_px must be a multiple of 64$"):
        ramp_image(rng.uniform(0, 1, (10, 3)), None, image_px=96)
    assert ramp_image(rng.uniform(0, 1, (10, 3)), None, image_px=64).channels.shape == (3, 32, 32)


# --------------------------------------------------------------------------------------
# robust plane
# --------------------------------------------------------------------------------------


def _trimmed_reference(xyz, iterations, n_keep):
    """Refit on the *n_keep* smallest absolute residuals, *iterations* times."""
    a = np.column_stack([xyz[:, 0], xyz[:, 1], np.ones(len(xyz))])
    idx = np.arange(len(xyz))
    coef = None
    for _ in range(iterations):
        coef = np.linalg.lstsq(a[idx], xyz[idx, 2], rcond=None)[0]
        idx = np.argsort(np.abs(xyz[:, 2] - a @ coef))[:n_keep]
    return coef


def test_robust_plane_trims_the_largest_residuals():
    rng = np.random.default_rng(13)
    xyz = np.column_stack([rng.uniform(0, 4, (21, 2)), rng.standard_cauchy(21)])
    # 21 points, keep 0.7 -> the 0.7 quantile is the 15th smallest residual, kept
    for it in (1, 2, 4, 5):
        assert robust_plane(xyz, iterations=it) == pytest.approx(
            _trimmed_reference(xyz, it, 15), abs=1e-12)
    assert np.abs(_trimmed_reference(xyz, 4, 15) - _trimmed_reference(xyz, 5, 15)).max() > 1e-3
    assert np.array_equal(robust_plane(xyz), robust_plane(xyz, iterations=4, keep=0.7))
    assert robust_plane(xyz, keep=0.5) == pytest.approx(_trimmed_reference(xyz, 4, 11),
                                                        abs=1e-12)


def test_robust_plane_small_inputs():
    # three points: the exact plane through them
    xyz = np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 2.0], [0.0, 4.0, -1.0]])
    assert robust_plane(xyz) == pytest.approx([0.5, -0.5, 1.0], abs=1e-12)
    # four points: the three kept after the first fit define the plane
    xyz4 = np.vstack([xyz, [[1.0, 1.0, 3.0]]])
    assert robust_plane(xyz4) == pytest.approx(_trimmed_reference(xyz4, 4, 3), abs=1e-12)
    assert robust_plane(xyz4) != pytest.approx(_trimmed_reference(xyz4, 1, 3), abs=1e-6)
    # fewer than three points or no iteration: flat at the median height
    assert robust_plane(xyz[:2]).tolist() == [0.0, 0.0, 1.5]
    assert robust_plane(xyz4, iterations=0).tolist() == [0.0, 0.0, 1.5]


def test_robust_plane_ignores_pits_below():
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 6, (500, 2))
    z = 0.02 * xy[:, 0] - 0.05 * xy[:, 1] + 10.0 + rng.normal(0, 0.003, 500)
    z[:100] -= rng.uniform(2, 6, 100)
    a, b, c = robust_plane(np.column_stack([xy, z]))
    assert abs(a - 0.02) < 2e-3 and abs(b + 0.05) < 2e-3 and abs(c - 10.0) < 0.01


def test_robust_plane_subsample_is_seeded():
    rng = np.random.default_rng(21)
    xyz = np.column_stack([rng.uniform(0, 4, (60, 2)), rng.normal(0, 1, 60)])
    for seed in (0, 1):
        pick = np.random.default_rng(seed).choice(60, 25, replace=False)
        assert np.array_equal(robust_plane(xyz, max_points=25, seed=seed),
                              robust_plane(xyz[pick], max_points=1000))
    assert not np.array_equal(robust_plane(xyz, max_points=25),
                              robust_plane(xyz, max_points=25, seed=1))
    assert not np.array_equal(robust_plane(xyz, max_points=25), robust_plane(xyz[:25]))
    # exactly max_points points: no subsample (bit-identical to a larger limit)
    assert np.array_equal(robust_plane(xyz, max_points=60), robust_plane(xyz, max_points=61))
    assert np.array_equal(robust_plane(xyz, max_points=60), robust_plane(xyz, max_points=10**6))


def test_robust_plane_default_limit_is_20000():
    rng = np.random.default_rng(5)
    xyz = np.column_stack([rng.uniform(0, 4, (20001, 2)), rng.normal(0, 1, 20001)])
    limited = robust_plane(xyz)
    assert np.array_equal(limited, robust_plane(xyz, max_points=20000, seed=0))
    assert not np.array_equal(limited, robust_plane(xyz, max_points=20001))


# --------------------------------------------------------------------------------------
# labels
# --------------------------------------------------------------------------------------


def test_codes_to_index_over_all_codes():
    codes = np.arange(256)
    expected = np.zeros(256, np.uint8)
    expected[120:126] = [1, 2, 3, 4, 5, 6]
    out = codes_to_index(codes)
    assert out.dtype == np.uint8 and out.tolist() == expected.tolist()
    assert codes_to_index(np.array([2.0, 125.0, 121.0])).tolist() == [0, 6, 2]


def test_label_mask_dense_majorities():
    # 8 x 8 dense crop: per-pixel majority (ties -> lower class), then 2 x 2 majority
    r, c = np.divmod(np.arange(64), 8)
    xyz = np.column_stack([c + 0.5, 7.5 - r, np.zeros(64)])
    cls = np.zeros((8, 8), int)
    cls[0:2, 0:2] = [[1, 1], [2, 0]]                     # -> 1
    cls[0:2, 2:4] = [[5, 5], [6, 6]]                     # tie -> 5
    cls[0:2, 6:8] = [[6, 6], [6, 0]]                     # -> 6
    cls[2:4, 0:2] = [[2, 1], [3, 3]]                     # -> 3
    cls[6:8, 2:4] = [[2, 2], [1, 0]]                     # -> 2 (see the unrendered point)
    cls[6:8, 6:8] = [[4, 4], [0, 0]]                     # tie -> 0
    codes = np.where(cls.ravel() > 0, 119 + cls.ravel(), 2)
    extra = np.array([[4.5, 3.5, 0.0], [4.5, 3.5, 0.0], [4.5, 3.5, 0.0],   # pixel (4, 4)
                      [6.5, 3.5, 0.0], [6.5, 3.5, 0.0],                    # pixel (4, 6)
                      [2.5, 1.5, 5.0]])                                   # pixel (6, 2)
    xyz = np.vstack([xyz, extra])
    codes = np.append(codes, [122, 122, 2, 121, 122, 120]).astype(np.uint8)
    # pixel (4, 4): 0 + 122 + 122 + 2 -> class 0 (2 votes) vs 3 (2 votes): tie -> 0
    # pixel (4, 6): 0 + 121 + 122 -> three-way tie -> 0
    # pixel (6, 2): the 120 point 5 m up is not drawn and does not vote -> stays 2
    img = ramp_image(xyz, None, image_px=8, patch_px=4)
    assert img.rendered.tolist() == [True] * 69 + [False]
    mask = label_mask(img, xyz, codes)
    expected = np.zeros((4, 4), np.uint8)
    expected[0, 0], expected[0, 1], expected[0, 3], expected[1, 0], expected[3, 1] = 1, 5, 6, 3, 2
    assert mask.dtype == np.uint8 and mask.tolist() == expected.tolist()


def test_label_mask_fills_the_support_from_the_nearest_point():
    # kappa_max 1: only the global step, a point fills itself and the pixels up/left of it
    pix = [(3, 3), (4, 5), (1, 7)]
    xyz, _ = _pixel_crop(pix, 8)
    codes = np.array([120, 122, 125, 2, 125], np.uint8)   # corners: (7, 0) bg, (0, 7) 125
    img = ramp_image(xyz, None, image_px=8, patch_px=4, kappa_max=1)
    mask = label_mask(img, xyz, codes)
    # block (1, 1): all four pixels support of (3, 3) -> 1
    # block (1, 2): (3, 4) nearest (3, 3) -> 1, (3, 5) nearest (4, 5) -> 3, row 2 empty -> 0
    # block (2, 2): (4, 4), (4, 5) -> 3, row 5 outside the support -> tie 0
    # block (0, 3): (0, 6), (0, 7), (1, 6), (1, 7) -> 6
    expected = np.zeros((4, 4), np.uint8)
    expected[1, 1], expected[0, 3] = 1, 6
    assert mask.tolist() == expected.tolist()
    assert img.filled512[2:4, 2:4].all() and not img.filled512[5, 4:6].any()


def test_reduce_image_exact_blocks():
    ch = np.zeros((3, 6, 6), np.float32)
    ch[0, :3, :3] = [[0.2, 0.4, 0.0], [0.6, 0.0, 0.0], [0.0, 0.0, 0.0]]
    ch[1, :3, :3] = [[0.1, 0.3, 0.9], [0.5, 0.7, 0.0], [0.0, 0.0, 0.0]]   # validity from ch 0
    ch[0, 3:, 3:] = 0.5
    ch[1, 3:, 3:] = 0.25
    ch[2, :3, :3] = 1.0
    ch[2, 0, 5] = 0.5
    out = reduce_image(ch, 2)
    assert out.dtype == np.float32 and out.shape == (3, 2, 2)
    assert out[0].tolist() == pytest.approx(np.array([[0.4, 0.0], [0.0, 0.5]]), abs=1e-7)
    assert out[1].tolist() == pytest.approx(np.array([[0.3, 0.0], [0.0, 0.25]]), abs=1e-7)
    assert out[2].tolist() == pytest.approx(np.array([[1.0, 0.5 / 9], [0.0, 0.0]]), abs=1e-7)
    assert reduce_image(ch, 6) is ch
    with pytest.raises(ValueError, match="^cannot reduce a 6-pixel image to 4$"):
        reduce_image(ch, 4)


def test_reduce_labels_majority_and_dtype():
    m = np.array([[6, 6, 5, 5, 0, 1],
                  [6, 0, 5, 0, 2, 2],
                  [0, 0, 3, 3, 4, 4],
                  [1, 2, 3, 3, 4, 0]])
    assert reduce_labels(np.vstack([m, m[:2]]), 3).tolist() == [[6, 5, 2], [0, 3, 4],
                                                                [6, 5, 2]]
    same = reduce_labels(np.array([[1, 2], [3, 4]], np.int64), 2)
    assert same.dtype == np.uint8 and same.tolist() == [[1, 2], [3, 4]]
    assert reduce_labels(np.full((4, 4), 6), 2).dtype == np.uint8
    # only class indices 0..6 vote
    assert reduce_labels(np.array([[7, 7], [7, 1]]), 1).tolist() == [[1]]
    with pytest.raises(ValueError):
        reduce_labels(np.zeros((4, 2), int), 2)
