"""Queries on an inventory: each filter equals an independent direct filter."""

from __future__ import annotations

import json

import geopandas as gpd
import numpy as np
import pandas as pd
import pyogrio
import pyproj
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box
from typer.testing import CliRunner

from rampgis.cli.query import register
from rampgis.errors import QueryError
from rampgis.gis.query import (
    STATUSES,
    parse_bbox,
    parse_features,
    parse_lonlat,
    parse_radius_m,
    parse_statuses,
    query_file,
    select_ramps,
)
from rampgis.gis.read import read_ramps
from rampgis.gis.schema import RAMP_FIELDS
from rampgis.rules import FEATURES

GEOD = pyproj.Geod(ellps="WGS84")


@pytest.fixture(scope="module")
def ramps(city_gpkg_master) -> gpd.GeoDataFrame:
    return read_ramps(city_gpkg_master)


def _failed(df) -> pd.Series:
    return df["failed_features"].fillna("").map(lambda s: set(filter(None, s.split(","))))


def _ids(df) -> list[str]:
    return sorted(df["ramp_id"])


# ------------------------------------------------------------------ each filter alone


@pytest.mark.parametrize("statuses", [["non_compliant"], ["review", "qc_failed"],
                                      ["compliant"], list(STATUSES)])
def test_status(ramps, statuses):
    got = select_ramps(ramps, statuses=statuses)
    assert _ids(got) == _ids(ramps[ramps.status.isin(statuses)])
    assert len(got) > 0


@pytest.mark.parametrize("features", [["A"], ["E"], ["C", "L"], ["F", "G", "B"]])
def test_feature_any_and_all(ramps, features):
    fails = _failed(ramps)
    any_ = ramps[fails.map(lambda s: bool(s & set(features)))]
    all_ = ramps[fails.map(lambda s: set(features) <= s)]
    assert _ids(select_ramps(ramps, features=features)) == _ids(any_)
    assert _ids(select_ramps(ramps, features=features, all_features=True)) == _ids(all_)
    assert len(any_) > 0


def test_feature_is_a_letter_of_failed_features_not_a_substring(ramps):
    # "C" must not match a ramp whose only failure is, e.g., "CK" spelled as one token
    fake = ramps.iloc[:3].copy()
    fake["failed_features"] = ["CK", "C,K", ""]
    assert list(select_ramps(fake, features=["C"]).ramp_id) == [fake.ramp_id.iloc[1]]


@pytest.mark.parametrize("flag", [True, False])
def test_qc_pass(ramps, flag):
    got = select_ramps(ramps, qc_pass=flag)
    assert _ids(got) == _ids(ramps[ramps.qc_pass == flag])
    assert len(got) > 0


def test_no_filter_keeps_everything_with_every_field(ramps):
    got = select_ramps(ramps)
    assert _ids(got) == _ids(ramps)
    assert list(got.columns) == list(ramps.columns)
    assert set(RAMP_FIELDS) <= set(got.columns)


def test_bbox_equals_lon_lat_comparison(ramps):
    lon, lat = ramps["lon"], ramps["lat"]
    bbox = (lon.quantile(0.2), lat.quantile(0.3), lon.quantile(0.8), lat.quantile(0.9))
    direct = ramps[lon.between(bbox[0], bbox[2]) & lat.between(bbox[1], bbox[3])]
    got = select_ramps(ramps, bbox_lonlat=bbox)
    assert _ids(got) == _ids(direct)
    assert 0 < len(got) < len(ramps)


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.floats(0, 1), st.floats(0, 1), st.floats(0, 1), st.floats(0, 1))
def test_any_bbox_equals_lon_lat_comparison(ramps, a, b, c, d):
    lon, lat = ramps["lon"], ramps["lat"]
    lo = lon.min() - 1e-4 + (lon.max() - lon.min() + 2e-4) * np.array(sorted([a, c]))
    la = lat.min() - 1e-4 + (lat.max() - lat.min() + 2e-4) * np.array(sorted([b, d]))
    bbox = (lo[0], la[0], lo[1], la[1])
    inside = lon.between(lo[0], lo[1]) & lat.between(la[0], la[1])
    # ramps within 2 cm of an edge are left out of the comparison (float round-off)
    near_edge = np.minimum.reduce([
        np.abs(lon - lo[0]), np.abs(lon - lo[1])]) * 111e3 * np.cos(np.radians(38.5)) < 0.02
    near_edge |= np.minimum(np.abs(lat - la[0]), np.abs(lat - la[1])) * 111e3 < 0.02
    got = set(select_ramps(ramps, bbox_lonlat=bbox).ramp_id)
    assert got - set(ramps.ramp_id[near_edge]) == set(ramps.ramp_id[inside & ~near_edge])


def test_bbox_is_transformed_not_compared_on_its_corners(ramps):
    """A lon/lat box edge is a curve in UTM: a ramp between the curve and the chord of its
    corners is decided by the curve (true lon/lat), which corner-only transforms miss."""
    r = ramps.iloc[0]
    # a tall box whose west edge runs 3 cm west of the ramp at the ramp's latitude
    dlon = 0.03 / (111320 * np.cos(np.radians(r.lat)))
    bbox = (r.lon - dlon, r.lat - 0.5, r.lon + 0.01, r.lat + 0.5)
    assert r.ramp_id in set(select_ramps(ramps, bbox_lonlat=bbox).ramp_id)
    bbox = (r.lon + dlon, r.lat - 0.5, r.lon + 0.01, r.lat + 0.5)
    assert r.ramp_id not in set(select_ramps(ramps, bbox_lonlat=bbox).ramp_id)
    # the chord of a 1° tall box sags by metres in UTM zone 10 at this longitude
    tr = pyproj.Transformer.from_crs(4326, ramps.crs, always_xy=True)
    (x0, x1), _ = tr.transform([r.lon - dlon] * 2, [r.lat - 0.5, r.lat + 0.5])
    xm, _ = tr.transform(r.lon - dlon, r.lat)
    assert abs(xm - (x0 + x1) / 2) > 1.0


@pytest.mark.parametrize("radius_m", [60.0, 150.0, 400.0])
def test_near_equals_geodesic_distance(ramps, radius_m):
    lon0, lat0 = float(ramps.lon.median()), float(ramps.lat.median())
    _, _, dist = GEOD.inv(np.full(len(ramps), lon0), np.full(len(ramps), lat0),
                          ramps.lon.to_numpy(), ramps.lat.to_numpy())
    got = set(select_ramps(ramps, near_lonlat=(lon0, lat0), radius_m=radius_m).ramp_id)
    # UTM scale at this place is within 0.04 % of true: leave out ramps that close
    sure = np.abs(dist - radius_m) > 0.001 * radius_m
    assert got & set(ramps.ramp_id[sure]) == set(ramps.ramp_id[sure & (dist <= radius_m)])
    assert len(got) > 0


def test_near_in_a_feet_crs_converts_the_unit(ramps):
    ft = ramps.to_crs("EPSG:2226")  # NAD83 California zone 2, US survey feet
    lon0, lat0 = float(ramps.lon.median()), float(ramps.lat.median())
    a = set(select_ramps(ramps, near_lonlat=(lon0, lat0), radius_m=200.0).ramp_id)
    b = set(select_ramps(ft, near_lonlat=(lon0, lat0), radius_m=200.0).ramp_id)
    assert a == b and len(a) > 0


def test_within_an_area_in_another_crs(ramps, tmp_path):
    lon, lat = ramps["lon"], ramps["lat"]
    lo0, lo1 = lon.quantile([0.1, 0.6])
    la0, la1 = lat.quantile([0.2, 0.7])
    tri = Polygon([(lo0, la0), (lo1, la0), (lo0, la1)])
    area = gpd.GeoDataFrame({"name": ["district 1"]}, geometry=[tri], crs=4326)
    path = tmp_path / "district.geojson"
    area.to_file(path, driver="GeoJSON")
    pts = gpd.GeoSeries(gpd.points_from_xy(lon, lat), crs=4326)
    direct = ramps[pts.within(tri).to_numpy()]
    got = query_file_ramps(ramps, area)
    assert _ids(got) == _ids(direct) and len(direct) > 0
    # the district as a GeoPackage in the ramps' CRS gives the same
    gpkg = tmp_path / "district.gpkg"
    area.to_crs(ramps.crs).to_file(gpkg, driver="GPKG")
    assert _ids(select_ramps(ramps, within=gpd.read_file(gpkg))) == _ids(direct)


def query_file_ramps(ramps, area):
    return select_ramps(ramps, within=area)


def test_two_districts_split_the_ramps(ramps):
    minx, miny, maxx, maxy = ramps.total_bounds
    mid = (minx + maxx) / 2
    west = box(minx - 10, miny - 10, mid, maxy + 10)
    east = box(mid, miny - 10, maxx + 10, maxy + 10)
    a = set(select_ramps(ramps, within=west).ramp_id)
    b = set(select_ramps(ramps, within=east).ramp_id)
    assert a | b == set(ramps.ramp_id)
    assert not a & b


# ------------------------------------------------------------------ combinations


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.one_of(st.none(), st.lists(st.sampled_from(STATUSES), min_size=1, unique=True)),
       st.one_of(st.none(), st.lists(st.sampled_from("ABCEFGKLM"), min_size=1, max_size=3,
                                     unique=True)),
       st.booleans(), st.one_of(st.none(), st.booleans()),
       st.one_of(st.none(), st.floats(50, 500)))
def test_combinations_are_and(ramps, statuses, features, all_features, qc, radius_m):
    lon0, lat0 = float(ramps.lon.mean()), float(ramps.lat.mean())
    kw = {"statuses": statuses, "features": features, "all_features": all_features,
          "qc_pass": qc}
    if radius_m is not None:
        kw |= {"near_lonlat": (lon0, lat0), "radius_m": radius_m}
    got = set(select_ramps(ramps, **kw).ramp_id)
    keep = np.ones(len(ramps), dtype=bool)
    if statuses is not None:
        keep &= ramps.status.isin(statuses).to_numpy()
    if features is not None:
        fails = _failed(ramps)
        op = (lambda s: set(features) <= s) if all_features else (
            lambda s: bool(s & set(features)))
        keep &= fails.map(op).to_numpy(dtype=bool)
    if qc is not None:
        keep &= (ramps.qc_pass == qc).to_numpy()
    unsure = np.zeros(len(ramps), dtype=bool)
    if radius_m is not None:
        _, _, dist = GEOD.inv(np.full(len(ramps), lon0), np.full(len(ramps), lat0),
                              ramps.lon.to_numpy(), ramps.lat.to_numpy())
        keep &= dist <= radius_m
        unsure = np.abs(dist - radius_m) < 0.001 * radius_m
    ids = ramps.ramp_id.to_numpy()
    assert got - set(ids[unsure]) == set(ids[keep & ~unsure])


# ------------------------------------------------------------------ parsing


def test_parsers():
    assert parse_statuses(None) is None and parse_statuses("") is None
    assert parse_statuses(["review", "qc_failed"]) == ["review", "qc_failed"]
    assert parse_features("a, M") == ["A", "M"]
    assert parse_lonlat(" -121.7 , 38.5 ") == (-121.7, 38.5)
    assert parse_bbox("-1,-2,1,2") == (-1.0, -2.0, 1.0, 2.0)
    assert parse_bbox("0,0,0,0") == (0.0, 0.0, 0.0, 0.0)  # min == max is allowed
    assert parse_radius_m("500m") == 500.0 and parse_radius_m("2 km") == 2000.0
    assert parse_radius_m("1mi") == 1609.344 and parse_radius_m("10") == 10.0
    for bad, call in [("nope", parse_statuses), ("Z", parse_features), ("AB", parse_features),
                      ("1,2,3", parse_bbox), ("2,0,1,1", parse_bbox), ("0,2,1,1", parse_bbox),
                      ("0,0,200,1", parse_bbox), ("38.5,-121.7", parse_lonlat),
                      ("x,y", parse_lonlat), ("5 parsecs", parse_radius_m),
                      ("0m", parse_radius_m), ("-3m", parse_radius_m), ("m", parse_radius_m)]:
        with pytest.raises(QueryError):
            call(bad)


def test_select_errors(ramps):
    with pytest.raises(QueryError, match="together"):
        select_ramps(ramps, near_lonlat=(0.0, 0.0))
    with pytest.raises(QueryError, match="together"):
        select_ramps(ramps, radius_m=10.0)
    with pytest.raises(QueryError, match="minimum"):
        select_ramps(ramps, bbox_lonlat=(1.0, 0.0, 0.0, 1.0))
    with pytest.raises(QueryError, match="unknown status"):
        select_ramps(ramps, statuses=["broken"])
    with pytest.raises(QueryError, match="geographic"):
        select_ramps(ramps.to_crs(4326), near_lonlat=(0.0, 0.0), radius_m=5.0)
    assert set(FEATURES) >= {"A", "N"}


# ------------------------------------------------------------------ the command


@pytest.fixture
def runner():
    return CliRunner()


@pytest.fixture
def app(cli_app):
    return cli_app(register)


def test_cli_outputs_keep_every_field(app, runner, city_gpkg, ramps, tmp_path):
    want = _ids(ramps[ramps.status == "non_compliant"])
    for suffix in (".gpkg", ".geojson", ".csv"):
        out = tmp_path / f"sel{suffix}"
        res = runner.invoke(app, ["query", str(city_gpkg), "--status", "non_compliant",
                                  "-o", str(out)])
        assert res.exit_code == 0, res.output
        assert f"{len(want)} ramps" in res.output
        if suffix == ".csv":
            df = pd.read_csv(out)
            assert set(RAMP_FIELDS) <= set(df.columns) and "wkt" in df.columns
        else:
            df = pyogrio.read_dataframe(out, layer="ramps")
            assert set(RAMP_FIELDS) <= set(df.columns)
        assert sorted(df.ramp_id) == want
        # values survive the trip
        a = df.set_index("ramp_id").loc[want, "A2"].to_numpy(dtype=float)
        b = ramps.set_index("ramp_id").loc[want, "A2"].to_numpy(dtype=float)
        assert np.allclose(a, b, equal_nan=True)
    geo = json.loads((tmp_path / "sel.geojson").read_text())
    x, y = geo["features"][0]["geometry"]["coordinates"][0][0]
    assert -122 < x < -121 and 38 < y < 39, "GeoJSON must be WGS84"
    gp = tmp_path / "sel.gpkg"
    assert pyogrio.read_info(gp, layer="ramps")["crs"] == "EPSG:32610"
    from rampgis.gis.styles import read_styles

    assert "ramps" in read_styles(gp)


def test_cli_prints_a_table(app, runner, city_gpkg, ramps):
    res = runner.invoke(app, ["query", str(city_gpkg), "--feature", "E", "--qc-pass"])
    assert res.exit_code == 0, res.output
    want = ramps[_failed(ramps).map(lambda s: "E" in s) & ramps.qc_pass]
    assert f"{len(want)} ramps" in res.output
    for rid in want.ramp_id:
        assert rid in res.output


def test_cli_empty_result_says_so_and_exits_0(app, runner, city_gpkg, tmp_path):
    res = runner.invoke(app, ["query", str(city_gpkg), "--status", "compliant",
                              "--feature", "A"])
    assert res.exit_code == 0 and "no ramp" in res.output
    out = tmp_path / "none.gpkg"
    res = runner.invoke(app, ["query", str(city_gpkg), "--near", "0,0", "--radius", "1km",
                              "-o", str(out)])
    assert res.exit_code == 0 and "no ramp" in res.output
    assert len(pyogrio.read_dataframe(out, layer="ramps")) == 0


@pytest.mark.parametrize("args, message", [
    (["--status", "broken"], "unknown status 'broken'"),
    (["--feature", "Q"], "unknown feature 'Q'"),
    (["--bbox", "-121.7,38.6,-121.8,38.5"], "minimum exceeds the maximum"),
    (["--bbox", "1,2"], "4 comma-separated numbers"),
    (["--near", "38.5,-121.7", "--radius", "5m"], "not a longitude,latitude"),
    (["--near", "-121.7,38.5", "--radius", "5 leagues"], "unknown unit"),
    (["--within", "nowhere.geojson"], "no such file"),
    (["-o", "out.shp"], "unknown output format"),
])
def test_cli_bad_filters_exit_2_with_one_line(app, runner, city_gpkg, args, message):
    res = runner.invoke(app, ["query", str(city_gpkg), *args])
    assert res.exit_code == 2, res.output
    assert message in res.output
    assert "Traceback" not in res.output


def test_cli_near_without_radius_is_a_usage_error(app, runner, city_gpkg):
    res = runner.invoke(app, ["query", str(city_gpkg), "--near", "-121.7,38.5"])
    assert res.exit_code == 2 and "together" in res.output


def test_cli_not_a_rampgis_file(app, runner, tmp_path):
    other = tmp_path / "parcels.gpkg"
    gpd.GeoDataFrame({"apn": ["1"]}, geometry=[box(0, 0, 1, 1)], crs=32610).to_file(other)
    res = runner.invoke(app, ["query", str(other)])
    assert res.exit_code == 2 and "layer 'ramps' missing" in res.output
    junk = tmp_path / "junk.gpkg"
    junk.write_bytes(b"not a database at all")
    res = runner.invoke(app, ["query", str(junk)])
    assert res.exit_code == 2 and "not a GeoPackage" in res.output


def test_within_without_crs_is_refused(tmp_path, city_gpkg):
    area = tmp_path / "area.geojson"
    area.write_text(json.dumps({"type": "FeatureCollection", "features": []}))
    with pytest.raises(QueryError):
        query_file(city_gpkg, within_path=area)
