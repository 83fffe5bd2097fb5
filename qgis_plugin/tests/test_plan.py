"""Plan field visits: the plugin's plan is ``rampgis plan``'s, and its layers load."""

from __future__ import annotations

import sqlite3
import subprocess
from pathlib import Path

import pytest
from conftest import RAMPGIS_EXE, START_LONLAT


@pytest.fixture
def use_plan_exe() -> str:
    """The executable the plugin runs (``RAMPGIS_EXE``), for the direct comparison run."""
    return RAMPGIS_EXE


def _visits(path: Path) -> list[tuple]:
    con = sqlite3.connect(path)
    try:
        return con.execute("SELECT day, visit_order, ramp_id, features_to_check "
                           "FROM field_visits ORDER BY day, visit_order").fetchall()
    finally:
        con.close()


def _per_day(visits: list[tuple]) -> dict[int, int]:
    out: dict[int, int] = {}
    for day, *_ in visits:
        out[day] = out.get(day, 0) + 1
    return out


def test_plan_equals_rampgis_plan_and_loads(data, provider, project, use_plan_exe, tmp_path):
    import processing
    from rampgis_qgis.logic.commands import format_lonlat

    out = tmp_path / "visits.gpkg"
    gpx = tmp_path / "visits.gpx"
    lon, lat = START_LONLAT
    res = processing.run("rampgis:planvisits", {
        "INPUT": str(data.inventory), "START": f"{lon},{lat} [EPSG:4326]", "PER_DAY": 5,
        "STATUS": [1, 2, 3], "TIME_LIMIT_S": 0.2, "OUTPUT": str(out), "GPX": str(gpx)})
    assert res["OUTPUT"] == str(out) and res["GPX"] == str(gpx)
    assert gpx.read_text().lstrip().startswith("<?xml")
    direct = tmp_path / "direct.gpkg"
    subprocess.run([use_plan_exe, "plan", str(data.inventory), "--start",
                    format_lonlat(lon, lat), "--per-day", "5", "--status",
                    "non_compliant,review,qc_failed", "--time-limit-s", "0.2", "-o",
                    str(direct)], check=True, capture_output=True)
    ours, theirs = _visits(out), _visits(direct)
    # the same ramps with the same features to check, in as many days; the order within
    # the days is the routing solver's, whose time-limited search may end on another of
    # equally good tours between two runs
    assert ours and sorted(v[2:] for v in ours) == sorted(v[2:] for v in theirs)
    assert {d for d, *_ in ours} == {d for d, *_ in theirs}
    assert all(n <= 5 for n in _per_day(ours).values())
    assert max(day for day, *_ in ours) >= 2  # 5 a day: several days
    group = project.layerTreeRoot().findGroup("visits (field visits)")
    assert group is not None
    names = {n.layer().name(): n.layer() for n in group.findLayers()}
    assert set(names) == {"field_visits", "field_routes"}
    assert names["field_visits"].featureCount() == len(ours)


def test_start_in_another_crs_is_the_same_start(data, provider, project, use_plan_exe,
                                                tmp_path):
    import processing
    from qgis.core import (
        QgsCoordinateReferenceSystem,
        QgsCoordinateTransform,
        QgsPointXY,
        QgsProject,
    )

    xform = QgsCoordinateTransform(QgsCoordinateReferenceSystem("EPSG:4326"),
                                   QgsCoordinateReferenceSystem("EPSG:3857"),
                                   QgsProject.instance())
    p = xform.transform(QgsPointXY(*START_LONLAT))
    common = {"INPUT": str(data.inventory), "PER_DAY": 8, "TIME_LIMIT_S": 0.2, "LOAD": False}
    a = processing.run("rampgis:planvisits", {**common, "START": f"{p.x()},{p.y()} [EPSG:3857]",
                                              "OUTPUT": str(tmp_path / "a.gpkg")})
    b = processing.run("rampgis:planvisits", {
        **common, "START": f"{START_LONLAT[0]},{START_LONLAT[1]} [EPSG:4326]",
        "OUTPUT": str(tmp_path / "b.gpkg")})
    assert _visits(Path(a["OUTPUT"])) == _visits(Path(b["OUTPUT"]))
    assert project.layerTreeRoot().findGroup("a (field visits)") is None
