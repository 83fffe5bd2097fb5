"""``rampgis serve``: a live pygeoapi server on a free port, checked against the library."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import geopandas as gpd
import pytest
from shapely.geometry import box

pytest.importorskip("pygeoapi")

from rampgis.gis.query import query_file, select_ramps  # noqa: E402
from rampgis.gis.read import read_ramps  # noqa: E402

RAMPGIS = [sys.executable, "-m", "rampgis.cli.main"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _get(url: str, *, accept: str = "application/json", method: str = "GET",
         data: bytes | None = None):
    req = urllib.request.Request(url, headers={"Accept": accept}, method=method, data=data)
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, r.headers.get("Content-Type", ""), r.read()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.headers.get("Content-Type", ""), exc.read()


def _json(url: str) -> dict:
    status, _, body = _get(url)
    assert status == 200, body[:300]
    return json.loads(body)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def served(tmp_path_factory, city_gpkg_master):
    """``(base_url, gpkg)`` of a live server on a copy of the 60-ramp inventory."""
    d = tmp_path_factory.mktemp("serve")
    gpkg = d / "city.gpkg"
    shutil.copy(city_gpkg_master, gpkg)
    port = _free_port()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([*RAMPGIS, "serve", str(gpkg), "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 90
    while True:
        try:
            if _get(f"{base}/collections?f=json")[0] == 200:
                break
        except (urllib.error.URLError, ConnectionError, OSError):
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            out = proc.stdout.read().decode(errors="replace")
            pytest.fail(f"server did not start:\n{out[-3000:]}")
        time.sleep(0.3)
    yield base, gpkg
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()


def _all_items(base: str, collection: str, query: str = "", limit: int = 7) -> list[dict]:
    out, offset = [], 0
    while True:
        sep = "&" if query else ""
        page = _json(f"{base}/collections/{collection}/items?f=json&limit={limit}"
                     f"&offset={offset}{sep}{query}")
        out += page["features"]
        offset += limit
        if not page["features"] or offset >= page["numberMatched"]:
            return out


def test_collections_list_the_layers(served):
    base, gpkg = served
    ids = {c["id"] for c in _json(f"{base}/collections?f=json")["collections"]}
    assert ids == {"ramps", "corners", "measure_lines", "detections", "tiles"}
    landing = _json(f"{base}/?f=json")
    assert any(link["rel"] == "data" for link in landing["links"])


def test_status_filter_equals_rampgis_query(served):
    base, gpkg = served
    got = _all_items(base, "ramps", "status=non_compliant")
    want = query_file(gpkg, statuses=["non_compliant"])
    assert sorted(f["id"] for f in got) == sorted(want["ramp_id"])
    assert len(want) > 0
    assert all(f["properties"]["status"] == "non_compliant" for f in got)


def test_paging_returns_each_ramp_once(served):
    base, gpkg = served
    got = [f["id"] for f in _all_items(base, "ramps", limit=7)]
    assert len(got) == len(set(got)) == len(read_ramps(gpkg))
    page = _json(f"{base}/collections/ramps/items?f=json&limit=5&offset=55")
    assert page["numberMatched"] == 60 and page["numberReturned"] == 5


def test_bbox_agrees_with_the_library(served):
    base, gpkg = served
    ramps = read_ramps(gpkg)
    lon, lat = ramps["lon"], ramps["lat"]
    bbox = (lon.quantile(0.25), lat.quantile(0.2), lon.quantile(0.9), lat.quantile(0.7))
    got = _all_items(base, "ramps", "bbox=" + ",".join(f"{v:.7f}" for v in bbox))
    want = select_ramps(ramps, bbox_lonlat=tuple(round(v, 7) for v in bbox))
    assert sorted(f["id"] for f in got) == sorted(want["ramp_id"])
    assert 0 < len(want) < len(ramps)


def test_features_are_geojson_in_lon_lat_with_every_value(served):
    base, gpkg = served
    ramps = read_ramps(gpkg).set_index("ramp_id")
    rid = ramps.index[ramps.status == "non_compliant"][0]
    feat = _json(f"{base}/collections/ramps/items/{rid}?f=json")
    assert feat["id"] == rid and feat["geometry"]["type"] == "Polygon"
    x, y = feat["geometry"]["coordinates"][0][0]
    assert -122 < x < -121 and 38 < y < 39
    assert feat["properties"]["A2"] == pytest.approx(ramps.loc[rid, "A2"])
    assert feat["properties"]["failed_features"] == ramps.loc[rid, "failed_features"]


def test_unknown_collection_and_item_are_404_not_tracebacks(served):
    base, _ = served
    status, ctype, body = _get(f"{base}/collections/nope/items?f=json")
    assert status == 404 and "json" in ctype
    assert b"Traceback" not in body
    status, _, body = _get(f"{base}/collections/ramps/items/does-not-exist?f=json")
    assert status == 404 and b"Traceback" not in body


@pytest.mark.parametrize("method", ["POST", "PUT", "PATCH", "DELETE"])
def test_nothing_can_write_through_the_api(served, method):
    base, gpkg = served
    before = _sha(gpkg)
    feature = json.dumps({"type": "Feature", "geometry": None,
                          "properties": {"ramp_id": "x", "status": "compliant"}}).encode()
    for path in ("/collections/ramps/items", "/collections/ramps/items/x", "/"):
        status, _, _ = _get(f"{base}{path}", method=method, data=feature)
        assert status == 405, (method, path, status)
    assert _sha(gpkg) == before


def test_the_map_is_at_the_root_for_browsers(served):
    base, _ = served
    status, ctype, body = _get(f"{base}/", accept="text/html,application/xhtml+xml")
    assert status == 200 and ctype.startswith("text/html")
    assert b"<html" in body.lower() or b"<!doctype html" in body.lower()
    # an OGC client asking for JSON still gets the landing page
    assert "links" in _json(f"{base}/?f=json")


def test_not_a_rampgis_file_exits_2_with_one_line(tmp_path):
    other = tmp_path / "parcels.gpkg"
    gpd.GeoDataFrame({"apn": ["1"]}, geometry=[box(0, 0, 1, 1)], crs=32610).to_file(other)
    res = subprocess.run([*RAMPGIS, "serve", str(other), "--port", str(_free_port())],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert "layer 'ramps' missing" in res.stderr and "Traceback" not in res.stderr


def test_port_in_use_exits_2_with_one_line(city_gpkg):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        res = subprocess.run([*RAMPGIS, "serve", str(city_gpkg), "--port", str(port)],
                             capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert f"port {port}" in res.stderr and "in use" in res.stderr
    assert "Traceback" not in res.stderr
