"""The one-read detection path of files against the two-pass reference, and its edge cases."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from rampgis.bev.onepass import render_lattice
from rampgis.bev.patches import iter_patches
from rampgis.detect import DETECTION_COLUMNS, Detector, detect_patches, detect_tile
from rampgis.io import PointTile, write_tile

from .conftest import BRIGHT_CONFIG, bright_net
from .test_infer import FT, ORIGIN, mark_boxes_crs, marked_tile


def _with_clutter(tile: PointTile, rng, *, n=3000) -> PointTile:
    """*tile* plus a car body (0.6-1.5 m up, class 1) and a tree crown (3-6 m, class 5)."""
    lo, hi = tile.xyz_m.min(axis=0), tile.xyz_m.max(axis=0)
    mid = 0.5 * (lo + hi)
    car = rng.uniform(mid + [-3.0, -2.0, 0.6], mid + [-0.5, -0.5, 1.5], (n, 3))
    tree = rng.uniform(mid + [1.0, 1.0, 3.0], mid + [3.0, 3.0, 6.0], (n, 3))
    cls = np.r_[tile.classification, np.full(n, 1), np.full(n, 5)].astype(np.uint8)
    inten = np.r_[tile.intensity, rng.integers(1000, 60000, 2 * n)].astype(np.uint16)
    return PointTile(np.r_[tile.xyz_m, car, tree], inten, cls, tile.crs, tile.origin,
                     tile.horizontal_unit_m, tile.vertical_unit_m, tile.source)


def reference_detect(path, det: Detector, *, score_threshold: float = 0.3):
    """The previous file path of ``detect_tile``: two-pass streamed patches + the network."""
    patches = list(iter_patches(path, patch_size_m=det.patch_m, overlap_m=det.overlap_m(),
                                canvas_px=det.patch_px, bands=det.bands))
    boxes, scores, _ = detect_patches(patches, det, score_threshold=score_threshold)
    return patches, boxes, scores


@pytest.fixture(scope="module")
def ramp_file(tmp_path_factory):
    """A seeded synthetic ramp crop in US feet with clutter, as LAZ."""
    from rampgis.synth.crop import sample_ramp_crop

    ramp, _ = sample_ramp_crop(seed=5, density_pts_m2=300.0, margin_m=4.0, crs="EPSG:2226",
                               origin=tuple(ORIGIN))
    path = tmp_path_factory.mktemp("onepass") / "ramp.laz"
    write_tile(_with_clutter(ramp.tile, np.random.default_rng(3)), path)
    return path


def test_one_read_path_matches_the_two_pass_reference(ramp_file):
    det = Detector.load()
    ref_patches, ref_boxes, ref_scores = reference_detect(ramp_file, det)
    gdf = detect_tile(ramp_file, weights=det)
    assert len(ref_boxes) >= 1
    boxes = np.array([g.bounds for g in gdf.geometry]).reshape(-1, 4)
    assert boxes.shape == ref_boxes.shape, (boxes, ref_boxes)
    pixel_crs = det.pixel_size_m / FT
    assert np.abs(boxes - ref_boxes).max() <= pixel_crs
    assert np.abs(gdf["score"].to_numpy() - ref_scores).max() <= 1e-3
    # the rasters themselves: same grids, same uint8 values (float rounding at most)
    render = render_lattice(ramp_file, patch_size_m=det.patch_m, overlap_m=det.overlap_m(),
                            canvas_px=det.patch_px, bands=det.bands)
    new = render.patches()
    assert [p.grid for p in new] == [p.grid for p in ref_patches]
    for a, b in zip(new, ref_patches, strict=True):
        diff = np.abs(a.bands.astype(int) - b.bands.astype(int))
        assert diff.max() <= 1 and (diff > 0).mean() < 1e-3
        assert a.meta["intensity_lo"] == b.meta["intensity_lo"]
        assert a.meta["intensity_hi"] == b.meta["intensity_hi"]
        assert a.meta["n_points"] == b.meta["n_points"]


def test_blocks_and_the_intensity_sample_match_the_streamer(ramp_file):
    """Small chunks and a sample smaller than the tile: the same seeded sample and sums."""
    kw = {"patch_size_m": 6.4, "overlap_m": 1.6, "canvas_px": 64, "chunk_points": 7001,
          "sample_points": 5000, "seed": 4}
    ref = list(iter_patches(ramp_file, **kw))
    new = render_lattice(ramp_file, **kw).patches()
    assert len(new) == len(ref) > 1
    for a, b in zip(new, ref, strict=True):
        assert a.grid == b.grid and a.meta["patch"] == b.meta["patch"]
        assert a.meta["intensity_lo"] == b.meta["intensity_lo"]
        assert a.meta["intensity_hi"] == b.meta["intensity_hi"]
        np.testing.assert_array_equal(a.bands, b.bands)


def test_bright_marks_from_a_file_match_the_reference(tmp_path, rng, bright_weights):
    path = tmp_path / "street.laz"
    write_tile(marked_tile(rng), path)
    det = Detector.load(bright_weights)
    _, ref_boxes, ref_scores = reference_detect(path, det, score_threshold=0.0)
    gdf = detect_tile(path, weights=det, score_threshold=0.0)
    np.testing.assert_allclose([g.bounds for g in gdf.geometry], mark_boxes_crs(), atol=1e-3)
    np.testing.assert_allclose([g.bounds for g in gdf.geometry], ref_boxes, atol=1e-6)
    np.testing.assert_allclose(gdf["score"], ref_scores, atol=1e-6)


def test_no_intensity_detects_from_height_and_density(tmp_path, rng, caplog):
    tile = marked_tile(rng)
    tile.intensity = np.zeros(len(tile), np.uint16)
    path = tmp_path / "noint.laz"
    write_tile(tile, path)
    det = Detector(bright_net(), dict(BRIGHT_CONFIG))
    with caplog.at_level(logging.WARNING, logger="rampgis"):
        gdf = detect_tile(path, weights=det, score_threshold=0.0)
    assert "noint.laz: no intensity: detecting from height and density only" in caplog.text
    assert list(gdf.columns) == [*DETECTION_COLUMNS, "geometry"]
    # the intensity band repeats the height band, as in the reference path
    _, ref_boxes, ref_scores = reference_detect(path, det, score_threshold=0.0)
    np.testing.assert_allclose(np.array([g.bounds for g in gdf.geometry]).reshape(-1, 4),
                               ref_boxes, atol=1e-6)
    np.testing.assert_allclose(gdf["score"], ref_scores, atol=1e-6)
    render = render_lattice(path, patch_size_m=det.patch_m, overlap_m=det.overlap_m(),
                            canvas_px=det.patch_px, bands=det.bands)
    img = render.patches()[0]
    assert img.meta["intensity_source"] == "height" and not render.has_intensity
    np.testing.assert_array_equal(img.band("intensity"), img.band("height"))
    # in memory too
    caplog.clear()
    tile.source = "noint-mem"
    with caplog.at_level(logging.WARNING, logger="rampgis"):
        detect_tile(tile, weights=det, score_threshold=0.0)
    assert "noint-mem: no intensity: detecting from height and density only" in caplog.text


def test_vegetation_and_buildings_only_give_no_detection(tmp_path, rng, caplog):
    n = 20_000
    xyz = np.column_stack([rng.uniform(0, 30, (n, 2)), rng.uniform(2.0, 9.0, n)])
    cls = np.where(rng.random(n) < 0.5, 5, 6).astype(np.uint8)
    tile = PointTile(xyz, rng.integers(1, 4000, n).astype(np.uint16), cls,
                     marked_tile(rng).crs, ORIGIN.copy(), FT, FT, "trees.laz")
    path = tmp_path / "trees.laz"
    write_tile(tile, path)
    det = Detector.load()
    with caplog.at_level(logging.WARNING, logger="rampgis"):
        gdf = detect_tile(path, weights=det)
        mem = detect_tile(tile, weights=det)
    assert len(gdf) == 0 and len(mem) == 0
    assert list(gdf.columns) == [*DETECTION_COLUMNS, "geometry"]
    assert gdf.crs.to_epsg() == 2226
    assert "trees.laz: only vegetation, building or noise" in caplog.text
