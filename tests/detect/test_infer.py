"""detect_tile on in-memory and file tiles, the detections GeoPackage, crop helpers."""

from __future__ import annotations

import sqlite3

import numpy as np
import pyproj
import pytest

from rampgis.detect import (
    DETECTION_COLUMNS,
    Detector,
    crop_detection,
    detect_tile,
    detections_frame,
    grow_box,
    read_detections,
    write_detections,
)
from rampgis.detect.metrics import box_iou
from rampgis.errors import OutputError
from rampgis.io import PointTile, write_tile

from .conftest import BRIGHT_CONFIG, bright_net

FT = 0.3048006096012192
ORIGIN = np.array([6_000_000.0, 2_000_000.0, 0.0])

#: Bright patches of :func:`marked_tile`: local box (metres) and base intensity. Their
#: edges lie on the 0.2 m pixel lattice that the tile's extent (0..30 m) centres.
MARKS = (((10.4, 14.0, 14.4, 16.4), 3000), ((20.0, 4.0, 22.0, 8.4), 2200))


def street_tile(rng, n=40_000, size_m=30.0) -> PointTile:
    """A flat street in EPSG:2226 (US feet) with a raised bright patch."""
    xy = rng.uniform(0, size_m, (n, 2))
    z = rng.normal(0, 0.01, n)
    ramp = (np.abs(xy[:, 0] - 12) < 1.5) & (np.abs(xy[:, 1] - 15) < 1.0)
    z[ramp] += 0.1
    inten = np.where(ramp, 3000, 1000) + rng.integers(0, 200, n)
    return PointTile(
        xyz_m=np.column_stack([xy, z]),
        intensity=inten.astype(np.uint16),
        classification=np.full(n, 2, np.uint8),
        crs=pyproj.CRS("EPSG:2226"),
        origin=np.array([6_000_000.0, 2_000_000.0, 0.0]),
        horizontal_unit_m=FT,
        vertical_unit_m=FT,
        source="street.laz",
    )


def marked_tile(rng, n=40_000, size_m=30.0) -> PointTile:
    """A flat street in EPSG:2226 with the bright, raised patches :data:`MARKS`.

    Points closer than 2 cm to a patch edge are dropped (the LAS scale must not move a
    point across a pixel edge) and two points pin the extent to ``0..size_m`` per axis.
    """
    xy = rng.uniform(0, size_m, (n, 2))
    z = rng.normal(0, 0.01, n)
    inten = 1000 + rng.integers(0, 200, n)
    keep = np.ones(n, bool)
    for (x0, y0, x1, y1), base in MARKS:
        def within(d, x0=x0, y0=y0, x1=x1, y1=y1):
            return ((xy[:, 0] > x0 - d) & (xy[:, 0] < x1 + d)
                    & (xy[:, 1] > y0 - d) & (xy[:, 1] < y1 + d))
        keep &= within(-0.02) | ~within(0.02)
        inside = within(0.0)
        inten[inside] = base + rng.integers(0, 200, int(inside.sum()))
        z[inside] += 0.1
    xy, z, inten = xy[keep], z[keep], inten[keep]
    xy[:2] = [[0.0, 0.0], [size_m, size_m]]
    return PointTile(
        xyz_m=np.column_stack([xy, z]),
        intensity=inten.astype(np.uint16),
        classification=np.full(len(z), 2, np.uint8),
        crs=pyproj.CRS("EPSG:2226"),
        origin=ORIGIN.copy(),
        horizontal_unit_m=FT,
        vertical_unit_m=FT,
        source="street.laz",
    )


def mark_boxes_crs() -> np.ndarray:
    """The :data:`MARKS` boxes in EPSG:2226 feet."""
    local = np.array([box for box, _ in MARKS])
    return np.tile(ORIGIN[:2], 2) + local / FT


def test_grow_box_and_errors():
    assert grow_box((0, 0, 10, 20), 0.1) == (-1.0, -2.0, 11.0, 22.0)
    with pytest.raises(ValueError):
        grow_box((1, 0, 0, 1))


def test_detect_tile_in_memory_contract(rng):
    det = Detector(bright_net(), dict(BRIGHT_CONFIG))
    gdf = detect_tile(marked_tile(rng), weights=det, score_threshold=0.0)
    assert list(gdf.columns) == [*DETECTION_COLUMNS, "geometry"]
    assert gdf.crs.to_epsg() == 2226
    # one box per patch, on its pixel-aligned edges, the brighter patch first
    assert len(gdf) == 2, gdf
    np.testing.assert_allclose([g.bounds for g in gdf.geometry], mark_boxes_crs(), atol=1e-3)
    scores = gdf["score"].to_numpy()
    assert ((scores > 0) & (scores < 1)).all() and scores[0] > scores[1], scores
    assert list(gdf["det_id"]) == ["street:6000041:2000050", "street:6000069:2000020"]
    assert (gdf["source"] == "street.laz").all() and gdf["ramp_id"].isna().all()
    # a threshold between the two scores keeps the brighter box only
    top = detect_tile(marked_tile(np.random.default_rng(1)), weights=det,
                      score_threshold=float(scores.mean()))
    assert len(top) == 1
    np.testing.assert_allclose(top.total_bounds, mark_boxes_crs()[0], atol=1e-3)


def test_detect_tile_from_file_matches_frame_contract(tmp_path, rng, bright_weights):
    tile = marked_tile(rng)
    path = tmp_path / "street.laz"
    write_tile(tile, path)
    gdf = detect_tile(path, weights=bright_weights, score_threshold=0.0)
    assert gdf.crs.to_epsg() == 2226
    assert list(gdf.columns) == [*DETECTION_COLUMNS, "geometry"]
    assert (gdf["source"] == str(path)).all()
    np.testing.assert_allclose([g.bounds for g in gdf.geometry], mark_boxes_crs(), atol=1e-3)
    mem = detect_tile(tile, weights=Detector.load(bright_weights), score_threshold=0.0)
    np.testing.assert_allclose(gdf["score"], mem["score"], rtol=1e-6)


def test_shipped_detector_boxes_a_synthetic_ramp():
    """The shipped detector on one seeded synthetic crop in US feet: one box on the ramp."""
    from rampgis.synth.crop import sample_ramp_crop

    ramp, truth = sample_ramp_crop(seed=5, density_pts_m2=300.0, margin_m=4.0,
                                   crs="EPSG:2226", origin=tuple(ORIGIN))
    gdf = detect_tile(ramp.tile)
    assert gdf.crs.to_epsg() == 2226
    want = np.r_[truth.outline_xy.min(axis=0), truth.outline_xy.max(axis=0)]
    want = np.tile(ORIGIN[:2], 2) + want / FT
    assert len(gdf) == 1, gdf
    got = np.array(gdf.geometry.iloc[0].bounds)
    # measured: IoU 0.81, centre 0.29 m off, score 0.61
    assert box_iou(got[None], want[None])[0, 0] > 0.7
    centre_m = np.hypot(*((got[:2] + got[2:]) - (want[:2] + want[2:])) / 2) * FT
    assert centre_m < 0.4, centre_m
    assert 0.3 <= gdf["score"].iloc[0] <= 1.0


def test_write_detections_gpkg13(tmp_path):
    boxes = np.array([[6_000_010.0, 2_000_010.0, 6_000_020.0, 2_000_018.0]])
    gdf = detections_frame(boxes, [0.87], source="a.laz", crs="EPSG:2226")
    out = write_detections(gdf, tmp_path / "d.gpkg")
    back = read_detections(out)
    assert list(back.columns) == [*DETECTION_COLUMNS, "geometry"]
    assert back.crs.to_epsg() == 2226
    assert back.loc[0, "det_id"] == "a:6000015:2000014"
    assert back.loc[0, "score"] == pytest.approx(0.87)
    assert back.loc[0, "ramp_id"] is None
    np.testing.assert_allclose(back.total_bounds, boxes[0])
    with sqlite3.connect(out) as con:
        assert con.execute("PRAGMA user_version").fetchone()[0] == 10300
        geom = con.execute(
            "SELECT geometry_type_name FROM gpkg_geometry_columns WHERE table_name='detections'"
        ).fetchone()[0]
    assert geom == "POLYGON"
    empty = write_detections(gdf.iloc[:0], tmp_path / "e.gpkg")
    assert len(read_detections(empty)) == 0
    with pytest.raises(OutputError):
        write_detections(gdf.drop(columns="score"), tmp_path / "x.gpkg")


def test_crop_detection_reads_grown_box(tmp_path, rng):
    tile = street_tile(rng)
    path = tmp_path / "t.laz"
    write_tile(tile, path)
    x0, y0 = 6_000_000.0 + 10 / FT, 2_000_000.0 + 10 / FT
    box = (x0, y0, x0 + 5 / FT, y0 + 5 / FT)
    crop = crop_detection(path, box, min_margin_m=0.0)
    xy = crop.to_crs_coords(crop.xyz_m)[:, :2]
    grown = grow_box(box, 0.10)
    assert (xy[:, 0] >= grown[0] - 1e-6).all() and (xy[:, 0] <= grown[2] + 1e-6).all()
    assert xy[:, 0].min() < box[0]  # the 10 % margin is included
    # the default keeps at least 1.5 m per side (in feet here), for the landing
    wide = crop_detection(path, box)
    xy = wide.to_crs_coords(wide.xyz_m)[:, :2]
    assert xy[:, 0].min() < box[0] - 1.4 / FT and xy[:, 1].max() > box[3] + 1.4 / FT
    assert xy[:, 0].min() >= box[0] - 1.5 / FT - 1e-6


def test_tta_prediction_is_rotation_equivariant(rng, tiny_weights):
    det = Detector.load(tiny_weights)
    img = rng.integers(0, 256, (1, 3, 32, 32), dtype=np.uint8)
    a = det.predict(img, tta=8)
    b = det.predict(np.ascontiguousarray(np.rot90(img, 1, axes=(2, 3))), tta=8)
    np.testing.assert_allclose(np.rot90(a["mask"], 1, axes=(1, 2)), b["mask"], atol=1e-5)
    np.testing.assert_allclose(np.rot90(a["heat"], 1, axes=(1, 2)), b["heat"], atol=1e-5)
    swapped = np.rot90(a["size"], 1, axes=(2, 3))[:, ::-1]
    np.testing.assert_allclose(swapped, b["size"], atol=1e-5)
    with pytest.raises(ValueError):
        det.predict(img, tta=3)
