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
from rampgis.errors import OutputError
from rampgis.io import PointTile, write_tile

FT = 0.3048006096012192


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


def test_grow_box_and_errors():
    assert grow_box((0, 0, 10, 20), 0.1) == (-1.0, -2.0, 11.0, 22.0)
    with pytest.raises(ValueError):
        grow_box((1, 0, 0, 1))


def test_detect_tile_in_memory_contract(rng, tiny_weights):
    det = Detector.load(tiny_weights)
    gdf = detect_tile(street_tile(rng), weights=det, score_threshold=0.0)
    assert list(gdf.columns) == [*DETECTION_COLUMNS, "geometry"]
    assert gdf.crs.to_epsg() == 2226
    assert (np.diff(gdf["score"].to_numpy()) <= 0).all()
    if len(gdf):  # boxes lie on the tile (CRS feet, near the origin)
        b = gdf.total_bounds
        assert b[0] > 6_000_000 - 50 and b[2] < 6_000_000 + 150


def test_detect_tile_from_file_matches_frame_contract(tmp_path, rng, tiny_weights):
    path = tmp_path / "street.laz"
    write_tile(street_tile(rng), path)
    gdf = detect_tile(path, weights=tiny_weights, score_threshold=0.0)
    assert gdf.crs.to_epsg() == 2226
    assert set(DETECTION_COLUMNS) <= set(gdf.columns)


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
