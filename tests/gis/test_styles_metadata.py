"""QGIS styles and run metadata in the GeoPackage; a file of another run is refused."""

from __future__ import annotations

import sqlite3
import xml.etree.ElementTree as ET

import pyogrio
import pytest

from rampgis.errors import OutputError, RunMismatchError
from rampgis.gis.metadata import RUN_META_URI, read_run_meta, run_mismatch, write_run_meta
from rampgis.gis.read import read_ramps
from rampgis.gis.styles import STATUS_COLORS, layer_qml, layer_sld, read_styles
from rampgis.gis.write import InventoryWriter

STYLED = ("ramps", "measure_lines", "corners", "detections", "tiles")


@pytest.fixture
def inventory(fast_dir, ramp_results, tile_maker, crs, run_meta):
    path = fast_dir / "inventory.gpkg"
    with InventoryWriter(path, crs=crs, run_meta=run_meta) as w:
        w.write_tile(tile_maker("a.laz", ramp_results[:2]))
    return path


def test_layer_styles_table_is_qgis_shaped(inventory):
    con = sqlite3.connect(inventory)
    cols = [r[1] for r in con.execute('PRAGMA table_info("layer_styles")')]
    rows = con.execute("SELECT f_table_name, f_geometry_column, useAsDefault, styleSLD "
                       "FROM layer_styles").fetchall()
    kind = con.execute("SELECT data_type FROM gpkg_contents WHERE table_name = "
                       "'layer_styles'").fetchone()
    con.close()
    assert cols == ["id", "f_table_catalog", "f_table_schema", "f_table_name",
                    "f_geometry_column", "styleName", "styleQML", "styleSLD", "useAsDefault",
                    "description", "owner", "ui", "update_time"]
    assert sorted(r[0] for r in rows) == sorted(STYLED)
    assert all(r[1] == "geom" and r[2] == 1 for r in rows)
    for r in rows:
        ET.fromstring(r[3])  # the SLD parses
    assert kind == ("attributes",)
    assert "layer_styles" in {str(n) for n, _ in pyogrio.list_layers(inventory)}


def test_qml_parses_with_the_right_categories(inventory):
    styles = read_styles(inventory)
    assert set(styles) == set(STYLED)
    trees = {k: ET.fromstring(v.split("\n", 1)[1]) for k, v in styles.items()}
    ramps = trees["ramps"]
    r = ramps.find("renderer-v2")
    assert r.get("type") == "categorizedSymbol" and r.get("attr") == "status"
    cats = {c.get("value"): c.get("symbol") for c in r.iter("category")}
    assert set(cats) == set(STATUS_COLORS)
    colors = {}
    for sym in r.find("symbols"):
        opts = {o.get("name"): o.get("value") for o in sym.iter("Option") if o.get("name")}
        colors[sym.get("name")] = tuple(int(v) for v in opts["color"].split(",")[:3])
    for status, rgb in STATUS_COLORS.items():
        assert colors[cats[status]] == rgb
    g, rd = STATUS_COLORS["compliant"], STATUS_COLORS["non_compliant"]
    assert g[1] > g[0] and rd[0] > rd[1]                      # green and red
    assert ramps.find("labeling/settings/text-style").get("fieldName") == "failed_features"
    assert ramps.get("labelsEnabled") == "1"
    lines = trees["measure_lines"].find("renderer-v2")
    assert lines.get("attr") == "pass"
    assert {c.get("value") for c in lines.iter("category")} == {"1", "0", ""}
    assert trees["tiles"].find("renderer-v2").get("attr") == "status"
    assert trees["detections"].find("renderer-v2").get("type") == "singleSymbol"
    assert trees["corners"].find("layerGeometryType").text == "0"
    for layer in STYLED:
        assert layer_qml(layer) == styles[layer]
        ET.fromstring(layer_sld(layer).split("\n", 1)[1])


def test_run_meta_round_trip(inventory, run_meta):
    assert read_run_meta(inventory) == run_meta
    con = sqlite3.connect(inventory)
    md = con.execute("SELECT md_scope, mime_type, md_standard_uri FROM gpkg_metadata "
                     "WHERE md_standard_uri = ?", (RUN_META_URI,)).fetchall()
    ref = con.execute("SELECT reference_scope, table_name FROM gpkg_metadata_reference"
                      ).fetchall()
    ext = {r[0] for r in con.execute("SELECT table_name FROM gpkg_extensions WHERE "
                                     "extension_name = 'gpkg_metadata'")}
    con.close()
    assert md == [("dataset", "application/json", RUN_META_URI)]
    assert ("geopackage", None) in ref
    assert ext == {"gpkg_metadata", "gpkg_metadata_reference"}
    write_run_meta(inventory, {**run_meta, "rules": "ada2010"})
    assert read_run_meta(inventory)["rules"] == "ada2010"
    con = sqlite3.connect(inventory)
    assert con.execute("SELECT count(*) FROM gpkg_metadata WHERE md_standard_uri = ?",
                       (RUN_META_URI,)).fetchone()[0] == 1
    con.close()


@pytest.mark.parametrize("key,value", [("rules", "ada2010"), ("detector_sha256", "e" * 64),
                                       ("segmenter_sha256", "f" * 64)])
def test_other_run_refused_and_overwrite_replaces(inventory, crs, run_meta, key, value):
    other = {**run_meta, key: value}
    assert run_mismatch(run_meta, other)
    with pytest.raises(RunMismatchError) as err:
        InventoryWriter(inventory, crs=crs, run_meta=other)
    msg = str(err.value)
    assert str(inventory) in msg and "--overwrite" in msg and key in msg
    assert isinstance(err.value, OutputError) and isinstance(err.value, ValueError)
    assert len(read_ramps(inventory)) == 2            # refused: the file is untouched
    with InventoryWriter(inventory, crs=crs, run_meta=other, overwrite=True) as w:
        assert w.finished_sources() == {}
    assert len(read_ramps(inventory)) == 0
    assert read_run_meta(inventory)[key] == value


def test_other_crs_refused(inventory, run_meta):
    with pytest.raises(RunMismatchError, match="crs"):
        InventoryWriter(inventory, crs="EPSG:2226", run_meta=run_meta)


def test_same_run_resumes_with_other_parameters(inventory, crs, run_meta, caplog):
    meta = {**run_meta, "parameters": {"score_threshold": 0.7}}
    with caplog.at_level("WARNING", logger="rampgis.gis.write"):
        with InventoryWriter(inventory, crs=crs, run_meta=meta) as w:
            assert w.finished_sources() == {"a.laz": "done"}
    assert "parameters" in caplog.text
