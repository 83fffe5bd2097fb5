"""Augmentations: flips swap the flare labels, caches are reproducible."""

from __future__ import annotations

import numpy as np

from rampgis.evaluate.splits import real_split_paths
from rampgis.ramp import Component
from rampgis.segment.dataset import (
    CropSource,
    augment_batch,
    augment_points,
    build_cache,
    crop_usable,
    swap_flares,
)


def _source(rng, n=6000):
    xy = rng.uniform(-3, 3, (n, 2))
    z = rng.normal(0, 0.003, n)
    lab = np.full(n, 2, np.uint8)
    lab[(xy[:, 0] < -1) & (np.abs(xy[:, 1]) < 1)] = Component.LEFT_FLARE
    lab[(xy[:, 0] > 1) & (np.abs(xy[:, 1]) < 1)] = Component.RIGHT_FLARE
    lab[(np.abs(xy[:, 0]) <= 1) & (np.abs(xy[:, 1]) < 1)] = Component.CENTER
    inten = rng.integers(10000, 30000, n).astype(np.uint16)
    return CropSource("toy", np.column_stack([xy, z]), inten, lab)


def test_swap_flares_is_an_involution():
    lab = np.array([122, 123, 120, 2, 125, 123], np.uint8)
    assert swap_flares(lab).tolist() == [123, 122, 120, 2, 125, 122]
    assert swap_flares(swap_flares(lab)).tolist() == lab.tolist()


def test_point_flip_mirrors_and_swaps(rng):
    src = _source(rng)
    xyz, _, lab = augment_points(src, rng, rotate=False, flip_p=1.0, keep=(1.0, 1.0),
                                 occluders=0)
    np.testing.assert_allclose(xyz[:, 0], -src.xyz_m[:, 0])
    # the mirrored right flare now lies on the left (-x) and is labeled left, and back
    left, right = lab == Component.LEFT_FLARE, lab == Component.RIGHT_FLARE
    assert np.all(src.labels[left] == Component.RIGHT_FLARE)
    assert np.all(src.labels[right] == Component.LEFT_FLARE)
    assert np.all(xyz[left, 0] < -1) and np.all(xyz[right, 0] > 1)


def test_rotation_dropout_and_occluders_keep_labels_with_points(rng):
    src = _source(rng)
    xyz, inten, lab = augment_points(src, rng, keep=(0.5, 0.5), occluders=2)
    assert len(xyz) == len(lab) == len(inten) < len(src.xyz_m) * 0.6
    r_before = np.hypot(*src.xyz_m[:, :2].T)
    r_after = np.hypot(*xyz[:, :2].T)
    assert r_after.max() <= r_before.max() + 1e-9      # a rotation about the centre
    assert inten.dtype == np.uint16


def test_image_flip_swaps_flare_classes(rng):
    images = rng.integers(0, 255, (16, 3, 8, 8), dtype=np.uint8)
    targets = np.zeros((16, 8, 8), np.uint8)
    targets[:, :, :4] = 3   # left flare (index of 122) on the left half
    out_i, out_t = augment_batch(images, targets, rng)
    for n in range(16):
        left = np.argwhere(out_t[n] == 3)
        right = np.argwhere(out_t[n] == 4)
        assert len(left) + len(right) == 32
        # each output is a dihedral image of the input; it swapped iff it was mirrored
        mirrored = any(np.array_equal(out_i[n], np.rot90(images[n], k, axes=(1, 2))[:, :, ::-1])
                       for k in range(4))
        assert (len(right) == 32) == mirrored


def test_cache_is_reproducible_and_labels_present(rng):
    src = _source(rng)
    a_img, a_t, names = build_cache([src], [2], seed=3, net_px=64)
    b_img, b_t, _ = build_cache([src], [2], seed=3, net_px=64)
    assert a_img.shape == (2, 3, 64, 64) and a_t.shape == (2, 64, 64) and names == ["toy"] * 2
    np.testing.assert_array_equal(a_img, b_img)
    np.testing.assert_array_equal(a_t, b_t)
    assert {1, 3, 4} <= set(np.unique(a_t))
    assert not np.array_equal(a_img[0], a_img[1])      # different augmentations
    assert crop_usable(src)


def test_real_train_paths_never_return_heldout(tmp_path):
    names = [f"crop_{i:02d}.las" for i in range(9)]
    for n in names:
        (tmp_path / n).write_bytes(b"")
    got = [p.name for p in real_split_paths(tmp_path)[0]]
    assert len(got) == 6 and not {"crop_00.las", "crop_03.las", "crop_06.las"} & set(got)
