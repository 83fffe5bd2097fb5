"""Fixtures of the web-map tests: a small field-visit plan GeoPackage (the layers of
``rampgis plan``, built here so the tests do not depend on the solver), maps built from
the shared inventory, and a headless Chromium (skipped when absent)."""

from __future__ import annotations

from pathlib import Path

import geopandas as gpd
import pytest
from shapely.geometry import LineString, Point

from rampgis.gis.read import read_ramps
from rampgis.webmap import build_map
from rampgis.webmap.browser import browser_available, chromium_driver


def write_plan_gpkg(ramps_gpkg: Path, out: Path, *, days: int = 2,
                    per_day: int = 4) -> Path:
    """A plan like ``rampgis plan`` writes: the first ``days * per_day`` non-compliant or
    review ramps, *per_day* a day, routes start -> ramps -> start (run CRS)."""
    ramps = read_ramps(ramps_gpkg)
    todo = ramps[ramps.status.isin(["non_compliant", "review"])].head(days * per_day)
    start = ramps.geometry.union_all().centroid
    visits, routes = [], []
    for d in range(days):
        chunk = todo.iloc[d * per_day:(d + 1) * per_day]
        pts = [g.centroid for g in chunk.geometry]
        for k, (rid, ff, pt) in enumerate(zip(chunk.ramp_id, chunk.failed_features, pts,
                                              strict=True)):
            visits.append({"ramp_id": rid, "visit_order": k + 1, "day": d + 1,
                           "features_to_check": ff or "all", "geometry": Point(pt.x, pt.y)})
        line = LineString([start, *pts, start])
        routes.append({"day": d + 1, "n_ramps": len(pts), "length_m": line.length,
                       "duration_min": 30.0 + 20.0 * len(pts), "geometry": line})
    gpd.GeoDataFrame(visits, crs=ramps.crs).to_file(out, layer="field_visits", driver="GPKG")
    gpd.GeoDataFrame(routes, crs=ramps.crs).to_file(out, layer="field_routes", driver="GPKG")
    return out


@pytest.fixture(scope="session")
def plan_gpkg(city_gpkg_master, tmp_path_factory) -> Path:
    """A two-day plan (4 visits a day) of the shared inventory."""
    return write_plan_gpkg(city_gpkg_master, tmp_path_factory.mktemp("plan") / "visits.gpkg")


@pytest.fixture(scope="session")
def city_ramps(city_gpkg_master):
    return read_ramps(city_gpkg_master)


@pytest.fixture(scope="session")
def city_map(city_gpkg_master, tmp_path_factory) -> Path:
    """The shared inventory's map (no visits, offline)."""
    return build_map(city_gpkg_master, tmp_path_factory.mktemp("map") / "map.html")


@pytest.fixture(scope="session")
def visits_map(city_gpkg_master, plan_gpkg, tmp_path_factory) -> Path:
    return build_map(city_gpkg_master, tmp_path_factory.mktemp("vmap") / "map.html",
                     visits=plan_gpkg)


@pytest.fixture(scope="session")
def browser():
    """One headless Chromium for the session (skips when it cannot be started)."""
    why = browser_available()
    if why:
        pytest.skip(why)
    driver = chromium_driver(1280, 800)
    yield driver
    driver.quit()
