"""Writing a plan: GeoPackage layers (contract, CRS), into the inventory, GPX, CSV, PNG."""

from __future__ import annotations

import csv

import gpxpy
import pyogrio
import pytest

from rampgis.errors import GeoPackageError, OutputError
from rampgis.gis.read import gpkg_version, read_layer, read_ramps, validate
from rampgis.plan import (
    CSV_FIELDS,
    ROUTE_FIELDS,
    VISIT_FIELDS,
    draw_plan,
    plan_file,
    plan_visits,
    write_csv,
    write_gpx,
    write_plan,
)


def test_plan_gpkg_holds_the_contract_layer(plan60, city_ramps, tmp_path):
    out = write_plan(plan60, tmp_path / "visits.gpkg")
    assert gpkg_version(out) == 10300
    assert validate(out, layers=("field_visits",)) == {"field_visits": plan60.n_visits}
    layers = dict(pyogrio.list_layers(out))
    assert layers == {"field_visits": "Point", "field_routes": "LineString"}
    visits = read_layer(out, "field_visits")
    routes = read_layer(out, "field_routes")
    assert visits.crs.equals(city_ramps.crs) and routes.crs.equals(city_ramps.crs)
    assert [c for c in visits.columns if c != "geometry"] == list(VISIT_FIELDS)
    assert [c for c in routes.columns if c != "geometry"] == list(ROUTE_FIELDS)
    assert visits["ramp_id"].tolist() == plan60.visits["ramp_id"].tolist()
    assert visits["visit_order"].tolist() == plan60.visits["visit_order"].tolist()
    assert visits["features_to_check"].tolist() == plan60.visits["features_to_check"].tolist()
    assert routes["length_m"].sum() == pytest.approx(plan60.total_length_m)
    assert visits.geometry.geom_equals_exact(plan60.visits.geometry, 1e-6).all()


def test_rewriting_a_plan_replaces_it(plan60, tmp_path, city_ramps, start_lonlat):
    out = write_plan(plan60, tmp_path / "visits.gpkg")
    small = plan_visits(city_ramps, start_lonlat, statuses="qc_failed", time_limit_s=0.5)
    write_plan(small, out)
    assert len(read_layer(out, "field_visits")) == small.n_visits < plan60.n_visits
    assert not list(tmp_path.glob(".*tmp*"))


def test_plan_into_the_input_inventory(city_gpkg, start_lonlat):
    n_ramps = len(read_ramps(city_gpkg))
    res = plan_file(city_gpkg, start_lonlat, city_gpkg, time_limit_s=0.5)
    counts = validate(city_gpkg, layers=("ramps", "tiles", "field_visits"))
    assert counts["field_visits"] == res.n_visits > 0
    assert counts["ramps"] == n_ramps
    assert len(read_layer(city_gpkg, "field_routes")) == res.n_days


def test_another_inventory_is_never_overwritten(plan60, city_gpkg):
    before = city_gpkg.read_bytes()
    with pytest.raises(OutputError, match="is a rampgis inventory"):
        write_plan(plan60, city_gpkg)
    assert city_gpkg.read_bytes() == before


def test_into_inventory_needs_an_inventory(plan60, tmp_path):
    other = write_plan(plan60, tmp_path / "visits.gpkg")
    with pytest.raises(GeoPackageError, match="not a rampgis inventory"):
        write_plan(plan60, other, into_inventory=True)


def test_plan_file_refuses_a_non_inventory(tmp_path, start_lonlat):
    bad = tmp_path / "notes.gpkg"
    bad.write_text("not a geopackage\n")
    with pytest.raises(GeoPackageError, match="not a GeoPackage"):
        plan_file(bad, start_lonlat, tmp_path / "v.gpkg")


def test_gpx_parses_back(plan60, tmp_path):
    path = write_gpx(plan60, tmp_path / "visits.gpx")
    gpx = gpxpy.parse(path.read_text())
    assert gpx.version == "1.1"
    assert [r.name for r in gpx.routes] == [f"Day {d}" for d in plan60.routes["day"]]
    assert [w.name for w in gpx.waypoints] == plan60.visits["ramp_id"].tolist()
    assert [w.description for w in gpx.waypoints] == [
        f or "-" for f in plan60.visits["features_to_check"]]
    for rte, (_, day) in zip(gpx.routes, plan60.visits.groupby("day"), strict=True):
        names = [p.name for p in rte.points]
        assert names == ["Start", *day["ramp_id"], "Start"]
        assert rte.points[0].longitude == pytest.approx(plan60.start_lonlat[0])
    w = gpx.waypoints[0]
    v = plan60.visits.iloc[0]
    assert (w.longitude, w.latitude) == pytest.approx((v.lon, v.lat))


def test_csv_rows(plan60, tmp_path):
    path = write_csv(plan60, tmp_path / "visits.csv")
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == plan60.n_visits
    assert list(rows[0]) == list(CSV_FIELDS)
    assert [r["ramp_id"] for r in rows] == plan60.visits["ramp_id"].tolist()
    assert [int(r["day"]) for r in rows] == plan60.visits["day"].tolist()
    assert [r["features_to_check"] for r in rows] == plan60.visits["features_to_check"].tolist()


def test_empty_plan_writes_empty_outputs(city_ramps, start_lonlat, tmp_path):
    res = plan_visits(city_ramps[city_ramps["status"] == "compliant"], start_lonlat)
    out = write_plan(res, tmp_path / "empty.gpkg")
    assert validate(out, layers=("field_visits",)) == {"field_visits": 0}
    assert len(read_layer(out, "field_routes")) == 0
    gpx = gpxpy.parse(write_gpx(res, tmp_path / "e.gpx").read_text())
    assert not gpx.routes and not gpx.waypoints
    assert write_csv(res, tmp_path / "e.csv").read_text().strip() == ",".join(CSV_FIELDS)


def test_draw_plan_png(plan60, city_ramps, tmp_path):
    path = draw_plan(plan60, tmp_path / "plan.png", ramps=city_ramps)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
