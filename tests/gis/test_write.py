"""The inventory GeoPackage holds the whole contract, with the records' values."""

from __future__ import annotations

import math
import shutil
import sqlite3
import subprocess

import numpy as np
import pandas as pd
import pyogrio
import pyproj
import pytest
from shapely.geometry import Point

from rampgis.gis.read import read_layer, read_ramps, validate
from rampgis.gis.rows import outline_polygon
from rampgis.gis.schema import GEOMETRY_TYPES, LAYER_FIELDS, LAYERS, PASS_FIELDS, SE_FIELDS
from rampgis.gis.write import InventoryWriter
from rampgis.measure.frame import CORNER_NAMES
from rampgis.rules import SUBFEATURES


@pytest.fixture
def inventory(fast_dir, ramp_results, tile_maker, crs, run_meta):
    path = fast_dir / "inventory.gpkg"
    with InventoryWriter(path, crs=crs, run_meta=run_meta) as w:
        w.write_tile(tile_maker("a.laz", ramp_results))
        w.write_tile(tile_maker("b.laz", [], status="failed", error="LasReadError: truncated"))
        w.write_tile(tile_maker("c.laz", ramp_results[:1]))
    return path


def test_new_file_has_every_layer_empty(fast_dir, crs, run_meta):
    path = fast_dir / "empty.gpkg"
    with InventoryWriter(path, crs=crs, run_meta=run_meta) as w:
        assert w.finished_sources() == {}
    assert validate(path) == {layer: 0 for layer in LAYERS}
    layers = dict(pyogrio.list_layers(path))
    for layer in LAYERS:
        assert layers[layer] == GEOMETRY_TYPES[layer]
        info = pyogrio.read_info(path, layer=layer)
        assert tuple(info["fields"]) == LAYER_FIELDS[layer]
        if GEOMETRY_TYPES[layer] is None:  # an attribute table: no CRS, no geometry
            assert info["crs"] is None and info["geometry_type"] is None
        else:
            assert pyproj.CRS(info["crs"]) == pyproj.CRS(crs)
    assert not list(fast_dir.glob(".*tmp*")), "temporary file left behind"


def test_contract_layers_fields_and_version(inventory):
    counts = validate(inventory)
    assert counts["ramps"] == 4 and counts["tiles"] == 3 and counts["detections"] == 4
    con = sqlite3.connect(inventory)
    assert con.execute("PRAGMA application_id").fetchone()[0] == 0x47504B47
    assert con.execute("PRAGMA user_version").fetchone()[0] == 10300
    types = {r[1]: r[2] for r in con.execute('PRAGMA table_info("ramps")')}
    con.close()
    for name in (*SUBFEATURES, *SE_FIELDS, "lon", "lat", "detection_score"):
        assert types[name] == "REAL", name
    for name in PASS_FIELDS:
        assert types[name] in ("INTEGER", "MEDIUMINT"), name
    info = pyogrio.read_info(inventory, layer="ramps")
    assert info["geometry_type"] == "Polygon"
    assert set(LAYER_FIELDS["ramps"]) <= set(info["fields"])


@pytest.mark.skipif(shutil.which("ogrinfo") is None, reason="no ogrinfo binary")
def test_ogrinfo_lists_the_contract(inventory):
    out = subprocess.run(["ogrinfo", "-ro", "-so", "-al", str(inventory)],
                         capture_output=True, text=True, check=True).stdout
    for layer in LAYERS:
        assert f"Layer name: {layer}" in out
    for name in LAYER_FIELDS["ramps"]:
        assert f"{name}:" in out


def test_ramp_values_equal_the_records(inventory, ramp_results):
    df = read_ramps(inventory).set_index("ramp_id")
    assert sorted(df.index) == ["a.laz/0", "a.laz/1", "a.laz/2", "c.laz/0"]
    for i, res in enumerate(ramp_results):
        rec = res.record
        row = df.loc[f"a.laz/{i}"]
        assert row["source"] == "a.laz"
        assert row["status"] == rec["status"]
        assert bool(row["qc_pass"]) == rec["qc"]["passed"]
        assert row["qc_reasons"] == "; ".join(rec["qc"]["reasons"])
        assert row["failed_features"] == ",".join(rec["failed_features"])
        assert row["rules"] == rec["rules"] == "caltrans"
        assert row["rampgis_version"] == rec["rampgis_version"]
        assert row["detection_score"] == pytest.approx(0.5 + 0.1 * i)
        dens = rec["qc"]["density_pts_m2"]
        assert (pd.isna(row["density_pts_m2"]) if dens is None
                else row["density_pts_m2"] == pytest.approx(dens))
        for k in SUBFEATURES:
            v = rec["measurements"][k]
            assert (pd.isna(row[k]) if v is None else row[k] == pytest.approx(v)), k
            se = rec["standard_errors"].get(k)
            assert (pd.isna(row[f"{k}_se"]) if se is None
                    else row[f"{k}_se"] == pytest.approx(se)), k
        if rec["status"] != "qc_failed":
            assert sum(se is not None for se in rec["standard_errors"].values()) > 10
        for p in PASS_FIELDS:
            v = rec["pass"][p[0]]
            assert (pd.isna(row[p]) if v is None else row[p] == int(v)), p
        assert row["processed_at"].endswith("Z")
        pd.Timestamp(row["processed_at"])  # ISO 8601
        expect = outline_polygon(rec["corners"])
        if expect is None:
            assert row.geometry is None
        else:
            assert row.geometry.equals_exact(expect, 1e-6)
    qc_failed = df.loc["a.laz/2"]
    assert qc_failed["status"] == "qc_failed" and not qc_failed["qc_pass"]
    assert all(pd.isna(qc_failed[k]) for k in SUBFEATURES)


def test_outline_order_and_lonlat(inventory, ramp_results, crs):
    df = read_ramps(inventory).set_index("ramp_id")
    rec = ramp_results[0].record
    poly = df.loc["a.laz/0"].geometry
    ring = list(poly.exterior.coords)[:-1]
    names = [n for n in ("P5", "P4", "P3", "P6", "P2", "P1") if rec["corners"][n]]
    assert np.allclose(ring, [rec["corners"][n][:2] for n in names], atol=1e-6)
    back = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    for _, row in df.iterrows():
        assert -122.0 < row["lon"] < -121.5 and 38.3 < row["lat"] < 38.8
        if row.geometry is not None:
            x, y = back.transform(row["lon"], row["lat"])
            c = row.geometry.centroid
            assert math.hypot(x - c.x, y - c.y) < 1e-4


def test_corners_lines_detections_tiles(inventory, ramp_results):
    corners = read_layer(inventory, "corners")
    lines = read_layer(inventory, "measure_lines")
    dets = read_layer(inventory, "detections")
    tiles = read_layer(inventory, "tiles").set_index("source")
    rec = ramp_results[0].record
    mine = corners[corners.ramp_id == "a.laz/0"].set_index("name")
    assert sorted(mine.index) == sorted(n for n in CORNER_NAMES if rec["corners"][n])
    for name, row in mine.iterrows():
        assert row.geometry.has_z and row["source"] == "a.laz"
        assert list(row.geometry.coords[0]) == pytest.approx(rec["corners"][name])
    ml = lines[lines.ramp_id == "a.laz/0"].set_index("feature")
    assert sorted(ml.index) == sorted(rec["lines"])
    for feat, row in ml.iterrows():
        assert row.geometry.has_z
        assert np.allclose(np.asarray(row.geometry.coords), rec["lines"][feat], atol=1e-6)
        assert row["unit"] == ("inch" if feat[0] in "CKLMN" else "percent")
        assert row["value"] == pytest.approx(rec["measurements"][feat])
        p = rec["pass"][feat[0]]
        assert pd.isna(row["pass"]) if p is None else row["pass"] == int(p)
    assert set(lines.source) == {"a.laz", "c.laz"}
    assert sorted(dets.det_id) == ["a.laz/d0", "a.laz/d1", "a.laz/d2", "c.laz/d0"]
    assert dets.set_index("det_id").loc["a.laz/d1", "ramp_id"] == "a.laz/1"
    assert dets.set_index("det_id").loc["a.laz/d1", "score"] == pytest.approx(0.6)
    assert tiles.loc["b.laz", "status"] == "failed"
    assert tiles.loc["b.laz", "error"] == "LasReadError: truncated"
    assert tiles.loc["a.laz", "n_points"] == 4000 and pd.isna(tiles.loc["a.laz", "error"])
    assert tiles.loc["a.laz", "elapsed_s"] == pytest.approx(1.25)
    assert tiles.loc["a.laz"].geometry.contains(Point(609000.0, 4266000.0))


def test_finished_sources_and_retry_replaces(inventory, ramp_results, tile_maker, crs,
                                             run_meta):
    w = InventoryWriter(inventory, crs=crs, run_meta=run_meta)
    assert w.finished_sources() == {"a.laz": "done", "b.laz": "failed", "c.laz": "done"}
    assert w.recovered == {}
    w.write_tile(tile_maker("b.laz", ramp_results[1:2]))   # the failed tile, retried
    w.write_tile(tile_maker("c.laz", ramp_results[1:2]))   # a done tile written again
    w.close()
    assert w.finished_sources()["b.laz"] == "done"
    df = read_ramps(inventory)
    assert df.ramp_id.value_counts().max() == 1
    assert sorted(df.ramp_id) == ["a.laz/0", "a.laz/1", "a.laz/2", "b.laz/0", "c.laz/0"]
    assert read_layer(inventory, "tiles").source.value_counts().max() == 1
    c0 = df.set_index("ramp_id").loc["c.laz/0"]
    assert c0["A1"] == pytest.approx(ramp_results[1].record["measurements"]["A1"])
    assert validate(inventory)["tiles"] == 3
    with pytest.raises(Exception, match="closed"):
        w.write_tile(tile_maker("d.laz", []))


def test_bad_tile_status_refused(fast_dir, tile_maker, crs, run_meta):
    with InventoryWriter(fast_dir / "x.gpkg", crs=crs, run_meta=run_meta) as w:
        with pytest.raises(ValueError, match="status"):
            w.write_tile(tile_maker("a.laz", [], status="running"))
        assert w.finished_sources() == {}
