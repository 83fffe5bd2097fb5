"""The pygeoapi provider alone: filters, sorting, hits, identifiers, read-only."""

from __future__ import annotations

import pytest

pytest.importorskip("pygeoapi")

from pygeoapi.provider.base import (  # noqa: E402
    ProviderInvalidQueryError,
    ProviderItemNotFoundError,
)

from rampgis.gis.read import read_layer, read_ramps  # noqa: E402
from rampgis.serve.config import pygeoapi_config  # noqa: E402
from rampgis.serve.provider import InventoryProvider  # noqa: E402


def _provider(gpkg, table="ramps"):
    return InventoryProvider({"type": "feature", "name": "x", "data": str(gpkg),
                              "table": table})


def test_fields_and_types(city_gpkg_master):
    fields = _provider(city_gpkg_master).get_fields()
    assert fields["status"]["type"] == "string"
    assert fields["A1"]["type"] == "number"
    assert fields["qc_pass"]["type"] == "boolean"
    assert fields["A_pass"]["type"] == "integer"


def test_property_filters(city_gpkg_master):
    p = _provider(city_gpkg_master)
    ramps = read_ramps(city_gpkg_master)
    for value, want in (("true", ramps.qc_pass), ("0", ~ramps.qc_pass)):
        got = p.query(limit=1000, properties=[("qc_pass", value)])
        assert sorted(f["id"] for f in got["features"]) == sorted(ramps.ramp_id[want])
    a2 = float(ramps.A2.dropna().iloc[0])
    got = p.query(limit=1000, properties=[("A2", repr(a2))])
    assert sorted(f["id"] for f in got["features"]) == sorted(ramps.ramp_id[ramps.A2 == a2])
    both = p.query(limit=1000, properties=[("status", "non_compliant"), ("E_pass", "0")])
    want = ramps[(ramps.status == "non_compliant") & (ramps.E_pass == 0)]
    assert sorted(f["id"] for f in both["features"]) == sorted(want.ramp_id)
    with pytest.raises(ProviderInvalidQueryError):
        p.query(properties=[("qc_pass", "maybe")])
    with pytest.raises(ProviderInvalidQueryError):
        p.query(properties=[("A2", "steep")])


def test_sort_hits_and_get(city_gpkg_master):
    p = _provider(city_gpkg_master)
    got = p.query(limit=1000, sortby=[{"property": "C2", "order": "-"}])
    vals = [f["properties"]["C2"] for f in got["features"] if f["properties"]["C2"] is not None]
    assert vals == sorted(vals, reverse=True)
    hits = p.query(resulttype="hits", properties=[("status", "review")])
    assert hits["numberMatched"] == (read_ramps(city_gpkg_master).status == "review").sum()
    assert hits["features"] == []
    rid = got["features"][0]["id"]
    assert p.get(rid)["properties"]["ramp_id"] == rid
    with pytest.raises(ProviderItemNotFoundError):
        p.get("nope")


def test_other_layers_and_null_values(city_gpkg_master):
    lines = _provider(city_gpkg_master, "measure_lines")
    n = len(read_layer(city_gpkg_master, "measure_lines"))
    assert lines.query(resulttype="hits")["numberMatched"] == n
    first = lines.query(limit=1)["features"][0]
    assert first["geometry"]["type"] == "LineString"
    assert isinstance(first["id"], int)
    ramps = _provider(city_gpkg_master)
    qc = ramps.query(limit=1000, properties=[("status", "qc_failed")])["features"]
    assert qc and all(f["properties"]["A1"] is None for f in qc)  # NaN -> null


def test_read_only(city_gpkg_master):
    p = _provider(city_gpkg_master)
    for call in (lambda: p.create({}), lambda: p.update("x", {}), lambda: p.delete("x")):
        with pytest.raises(ProviderInvalidQueryError):
            call()


def test_config_validates_and_serves_present_layers(city_gpkg_master):
    from pygeoapi.config import validate_config

    cfg = pygeoapi_config(city_gpkg_master, port=5123)
    assert validate_config(cfg)
    assert set(cfg["resources"]) == {"ramps", "corners", "measure_lines", "detections",
                                     "tiles"}
    bbox = cfg["resources"]["ramps"]["extents"]["spatial"]["bbox"]
    ramps = read_ramps(city_gpkg_master)
    assert bbox[0] <= ramps.lon.min() and bbox[2] >= ramps.lon.max()
    assert cfg["server"]["bind"] == {"host": "127.0.0.1", "port": 5123}
