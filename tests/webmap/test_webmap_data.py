"""The data layer and the page text of ``rampgis map`` (no browser)."""

from __future__ import annotations

import json
import logging
import math
import re
import sqlite3

import numpy as np
import pytest

from rampgis.errors import GeoPackageError, OutputError
from rampgis.gis.figures import read_figures
from rampgis.gis.styles import STATUS_COLORS
from rampgis.rules import FEATURES, SUBFEATURES, load_rules
from rampgis.webmap import build_map, embed_json, map_data, render_page
from rampgis.webmap.data import report_href, visit_features
from rampgis.webmap.html import OSM_TILES

from .conftest import write_plan_gpkg


def _block(page: str, block_id: str):
    m = re.search(f'<script type="application/json" id="{block_id}">(.*?)</script>', page,
                  flags=re.S)
    assert m, block_id
    return json.loads(m.group(1))


def test_ramps_values_limits_colours(city_gpkg_master, city_ramps):
    md = map_data(city_gpkg_master)
    feats = md.data["ramps"]["features"]
    assert len(feats) == len(city_ramps) == md.data["meta"]["n_ramps"]
    assert md.data["subfeatures"] == list(SUBFEATURES)
    by_id = {f["properties"]["id"]: f for f in feats}
    for _, row in city_ramps.iterrows():
        p = by_id[row.ramp_id]["properties"]
        assert p["status"] == row.status
        assert p["failed"] == [x for x in row.failed_features.split(",") if x]
        assert p["qc"] is bool(row.qc_pass)
        for i, k in enumerate(SUBFEATURES):
            want = row[k]
            assert (p["v"][i] is None) if (want != want) else p["v"][i] == pytest.approx(want)
            se = row[f"{k}_se"]
            assert (p["se"][i] is None) if (se != se) else p["se"][i] == pytest.approx(se)
        for i, f in enumerate(FEATURES):
            want = row[f"{f}_pass"]
            assert p["pass"][i] == (None if want is None or want is pd_na() else int(want))
        # WGS84: the outline lies around the ramp's lon / lat (Davis, CA)
        coords = np.array(by_id[row.ramp_id]["geometry"]["coordinates"][0])
        assert np.allclose(coords.mean(axis=0), [row.lon, row.lat], atol=1e-4)
    rules = load_rules("caltrans")
    got = md.data["rules"]["caltrans"]
    assert got["tolerance_pct"] == rules.tolerance_pct
    for f, r in rules.features.items():
        assert got["features"][f]["limit"] == r.limit
        assert got["features"][f]["kind"] == ("max" if r.max is not None else "min")
    colours = {s["status"]: s["colour"] for s in md.data["statuses"]}
    for st, rgb in STATUS_COLORS.items():
        assert colours[st] == "#{:02x}{:02x}{:02x}".format(*rgb)
    counts = {s["status"]: s["count"] for s in md.data["statuses"]}
    assert counts == city_ramps.status.value_counts().to_dict()
    assert len(md.data["tiles"]["features"]) > 0
    (s, w), (n, e) = md.data["bounds"]
    assert -122 < w < e < -121.5 and 38.4 < s < n < 38.7


def _sql(gpkg, *statements) -> None:
    """Run attribute updates on a test copy (GDAL's R-tree triggers call spatial SQL
    functions plain sqlite3 lacks; the geometry is not touched, so drop them)."""
    con = sqlite3.connect(gpkg)
    for (name,) in con.execute("SELECT name FROM sqlite_master WHERE type = 'trigger' "
                               "AND tbl_name = 'ramps'").fetchall():
        con.execute(f'DROP TRIGGER "{name}"')
    for st in statements:
        con.execute(*st) if isinstance(st, tuple) else con.execute(st)
    con.commit()
    con.close()


def pd_na():
    import pandas as pd

    return pd.NA


def test_figures_embedded_with_wgs84_bounds(city_gpkg_master, city_ramps):
    md = map_data(city_gpkg_master)
    stored = read_figures(city_gpkg_master)
    assert set(md.figures) == set(stored) and stored
    for _, row in city_ramps.iterrows():
        fig = md.figures[row.ramp_id]
        assert fig["png"] == stored[row.ramp_id].base64
        (s, w), (n, e) = fig["bounds"]
        assert s < row.lat < n and w < row.lon < e
    assert all(f["properties"]["fig"] for f in md.data["ramps"]["features"])
    none = map_data(city_gpkg_master, figures=False)
    assert none.figures == {} and not none.data["meta"]["figures"]


def test_embed_json_cannot_close_the_script():
    obj = {"a": "</script><script>alert(1)</script><!-- & \u2028", "b": [1.5, None]}
    text = embed_json(obj)
    assert "<" not in text and ">" not in text and "&" not in text
    assert json.loads(text) == obj
    with pytest.raises(ValueError):
        embed_json({"x": math.nan})


def test_page_is_self_contained(city_map):
    page = city_map.read_text(encoding="utf-8")
    assert "Leaflet 1.9.4" in page
    assert not re.search(r"<script[^>]+src=", page)
    assert not re.search(r"<link[^>]+href=", page)
    assert "url(images/" not in page and "url(data:image/png;base64," in page
    assert "openstreetmap" not in page
    config = _block(page, "rampgis-config")
    assert config["basemap"] == "none"
    data = _block(page, "rampgis-data")
    assert len(data["ramps"]["features"]) == 60
    assert len(_block(page, "rampgis-figures")) == 60


def test_osm_basemap_and_bad_basemap(city_gpkg_master, tmp_path):
    out = build_map(city_gpkg_master, tmp_path / "osm.html", basemap="osm", figures=False)
    config = _block(out.read_text(), "rampgis-config")
    assert config["basemap"] == "osm" and config["osm"]["url"] == OSM_TILES
    with pytest.raises(ValueError):
        build_map(city_gpkg_master, tmp_path / "x.html", basemap="google")
    with pytest.raises(ValueError):
        render_page({}, {}, basemap="bing")


def test_hostile_text_is_escaped(city_gpkg, tmp_path):
    evil = "</script><script>window.pwned = 1</script><!-- <b>x</b> & y"
    con = sqlite3.connect(city_gpkg)
    rid = con.execute("SELECT ramp_id FROM ramps LIMIT 1").fetchone()[0]
    con.close()
    _sql(city_gpkg, ("UPDATE ramps SET qc_reasons = ? WHERE ramp_id = ?", (evil, rid)))
    out = build_map(city_gpkg, tmp_path / "evil.html", title="<i>t</i>")
    page = out.read_text()
    assert "window.pwned" in page and "<script>window.pwned" not in page
    assert "<title>&lt;i&gt;t&lt;/i&gt;</title>" in page
    data = _block(page, "rampgis-data")
    p = next(f["properties"] for f in data["ramps"]["features"] if f["properties"]["id"] == rid)
    assert p["reasons"] == [evil]


def test_report_links_only_when_the_file_exists(city_gpkg_master, city_ramps, tmp_path):
    ids = list(city_ramps.ramp_id)
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / f"{ids[0]}.pdf").write_bytes(b"%PDF-1.4\n")
    out = build_map(city_gpkg_master, tmp_path / "map.html", figures=False)
    data = _block(out.read_text(), "rampgis-data")
    links = {f["properties"]["id"]: f["properties"]["report"] for f in data["ramps"]["features"]}
    assert links[ids[0]] == f"reports/{ids[0]}.pdf"
    assert all(v is None for k, v in links.items() if k != ids[0])
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / f"{ids[1]}.pdf").write_bytes(b"%PDF-1.4\n")
    out2 = build_map(city_gpkg_master, tmp_path / "sub" / "map.html", reports_dir=other,
                     figures=False)
    data2 = _block(out2.read_text(), "rampgis-data")
    links2 = {f["properties"]["id"]: f["properties"]["report"]
              for f in data2["ramps"]["features"]}
    assert links2[ids[1]] == f"../elsewhere/{ids[1]}.pdf"
    assert sum(v is not None for v in links2.values()) == 1
    assert report_href("x", None, tmp_path) is None


def test_visits_by_day(plan_gpkg):
    visits, routes, days = visit_features(plan_gpkg)
    assert [d["day"] for d in days] == [1, 2]
    assert len(routes["features"]) == 2 and len(visits["features"]) == 8
    assert [f["properties"]["order"] for f in visits["features"]] == [1, 2, 3, 4] * 2
    assert all(d["n_ramps"] == 4 and d["colour"].startswith("#") for d in days)
    lon, lat = routes["features"][0]["geometry"]["coordinates"][0]
    assert -122 < lon < -121.5 and 38.4 < lat < 38.7


def test_visits_file_without_plan_layers(city_gpkg_master, tmp_path):
    # an inventory has an (empty) field_visits layer but no field_routes
    with pytest.raises(GeoPackageError, match="field_routes"):
        visit_features(city_gpkg_master)
    half = tmp_path / "half.gpkg"
    write_plan_gpkg(city_gpkg_master, half)
    import pyogrio

    df = pyogrio.read_dataframe(half, layer="field_routes").drop(columns=["duration_min"])
    pyogrio.write_dataframe(df, half, layer="field_routes", driver="GPKG",
                            layer_options={"OVERWRITE": "YES"})
    with pytest.raises(GeoPackageError, match="duration_min"):
        visit_features(half)


def test_not_an_inventory(plan_gpkg, tmp_path):
    with pytest.raises(GeoPackageError, match="ramps"):
        map_data(plan_gpkg)
    txt = tmp_path / "notes.gpkg"
    txt.write_text("hello")
    with pytest.raises(GeoPackageError, match="not a GeoPackage"):
        map_data(txt)


def test_output_errors(city_gpkg_master, tmp_path):
    with pytest.raises(OutputError, match="folder"):
        build_map(city_gpkg_master, tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError):
        build_map(city_gpkg_master, blocker / "map.html")


def test_unknown_rule_set_keeps_the_map(city_gpkg, tmp_path, caplog):
    _sql(city_gpkg, "UPDATE ramps SET rules = '/nowhere/mine.toml'")
    with caplog.at_level(logging.WARNING, logger="rampgis.webmap"):
        md = map_data(city_gpkg, figures=False)
    assert "error" in md.data["rules"]["/nowhere/mine.toml"]
    assert "limits" in caplog.text
    md2 = map_data(city_gpkg, figures=False, rules="ada2010")
    assert md2.data["rules"]["/nowhere/mine.toml"]["name"] == "ada2010"
