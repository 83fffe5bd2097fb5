"""Select ramps selects exactly what ``rampgis query`` selects (library run as a subprocess)."""

from __future__ import annotations

import csv
import json
import statistics
from pathlib import Path

import pytest
from conftest import HERE, run_lib

STATUSES = ("compliant", "non_compliant", "review", "qc_failed")
FEATURES = tuple("ABCDEFGHIJKLMN")


def _ramps_layer(path: Path):
    from qgis.core import QgsVectorLayer

    layer = QgsVectorLayer(f"{path}|layername=ramps", "ramps", "ogr")
    assert layer.isValid()
    return layer


def _box_geojson(path: Path, lon0, lat0, lon1, lat1) -> Path:
    ring = [[lon0, lat0], [lon1, lat0], [lon1, lat1], [lon0, lat1], [lon0, lat0]]
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "area"},
         "geometry": {"type": "Polygon", "coordinates": [ring]}}]}))
    return path


@pytest.fixture(scope="module")
def cases(data, qgis_app, tmp_path_factory):
    """Each case: the plugin's parameters and the ramp_ids ``rampgis query`` returns."""
    base = tmp_path_factory.mktemp("select")
    layer = _ramps_layer(data.inventory)
    lons = [f["lon"] for f in layer.getFeatures()]
    lats = [f["lat"] for f in layer.getFeatures()]
    lon_mid, lat_mid = statistics.median(lons), statistics.median(lats)
    pad = 0.001
    west = _box_geojson(base / "west.geojson", min(lons) - pad, min(lats) - pad, lon_mid,
                        max(lats) + pad)
    south = (min(lons) - pad, min(lats) - pad, max(lons) + pad, lat_mid)
    bbox = ",".join(repr(v) for v in south)
    extent = f"{south[0]!r},{south[2]!r},{south[1]!r},{south[3]!r} [EPSG:4326]"
    table = {
        "status_and_feature": (["--status", "non_compliant", "--feature", "A"],
                               {"STATUS": [1], "FEATURES": [0]}),
        "features_any": (["--feature", "C,K"], {"FEATURES": [2, 10]}),
        "features_all": (["--feature", "A,E", "--all-features"],
                         {"FEATURES": [0, 4], "ALL_FEATURES": True}),
        "statuses": (["--status", "review,qc_failed"], {"STATUS": [2, 3]}),
        "within": (["--within", str(west)], {"WITHIN": str(west)}),
        "bbox": (["--bbox", bbox], {"EXTENT": extent}),
        "all_filters": (["--status", "non_compliant,review", "--feature", "A,B,E",
                         "--within", str(west), "--bbox", bbox],
                        {"STATUS": [1, 2], "FEATURES": [0, 1, 4], "WITHIN": str(west),
                         "EXTENT": extent}),
        "none": ([], {}),
    }
    runs = {name: ["query", str(data.inventory), *args, "-o", str(base / f"{name}.csv")]
            for name, (args, _) in table.items()}
    (base / "cases.json").write_text(json.dumps(runs))
    run_lib(str(HERE / "lib_queries.py"), str(base / "cases.json"))
    out = {}
    for name, (_, params) in table.items():
        with open(base / f"{name}.csv", newline="", encoding="utf-8") as fh:
            out[name] = (params, [row["ramp_id"] for row in csv.DictReader(fh)])
    return out


CASES = ["status_and_feature", "features_any", "features_all", "statuses", "within", "bbox",
         "all_filters", "none"]


@pytest.mark.parametrize("name", CASES)
def test_selection_equals_rampgis_query(name, cases, data, provider, project):
    import processing

    params, expected = cases[name]
    layer = _ramps_layer(data.inventory)
    project.addMapLayer(layer)
    res = processing.run("rampgis:selectramps", {"INPUT": layer, **params,
                                                  "SELECT_ON_INPUT": True,
                                                  "OUTPUT": "memory:"})
    out = res["OUTPUT"]
    got = [f["ramp_id"] for f in out.getFeatures()]
    assert sorted(got) == sorted(expected), name
    assert res["COUNT"] == len(expected)
    selected = sorted(f["ramp_id"] for f in layer.selectedFeatures())
    assert selected == sorted(expected)
    assert out.fields().names() == layer.fields().names()


def test_cases_are_not_trivial(cases, data):
    n = _ramps_layer(data.inventory).featureCount()
    sizes = {name: len(ids) for name, (_, ids) in cases.items()}
    assert sizes["none"] == n
    for name in ("status_and_feature", "features_any", "statuses", "within", "bbox"):
        assert 0 < sizes[name] < n, sizes


def test_a_layer_that_is_not_ramps_is_refused(data, provider, project):
    import processing
    from qgis.core import QgsProcessingException, QgsVectorLayer

    tiles = QgsVectorLayer(f"{data.inventory}|layername=tiles", "tiles", "ogr")
    project.addMapLayer(tiles)  # owned by the project, not by the traceback pytest keeps
    with pytest.raises(QgsProcessingException):
        processing.run("rampgis:selectramps", {"INPUT": tiles, "OUTPUT": "memory:"})



def test_loaded_output_is_styled_like_the_input(data, provider, project):
    import processing
    from rampgis_qgis.loading import load_inventory

    ramps = next(x for x in load_inventory(data.inventory, project) if x.name() == "ramps")
    res = processing.runAndLoadResults("rampgis:selectramps", {
        "INPUT": ramps, "STATUS": [1], "OUTPUT": "TEMPORARY_OUTPUT"})
    out = project.mapLayer(res["OUTPUT"])
    assert out is not None and out.featureCount() == res["COUNT"] > 0
    assert out.renderer().type() == "categorizedSymbol"
    assert out.renderer().classAttribute() == "status"
