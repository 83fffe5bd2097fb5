"""Synthetic inventories: complete contract files whose ramps are moved template results."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rampgis.errors import InputDataError
from rampgis.gis.read import read_layer, read_ramps, validate
from rampgis.synth.inventory import place_result, synthetic_inventory


def test_inventory_is_a_complete_contract_file(city_gpkg_master):
    counts = validate(city_gpkg_master)
    assert counts["ramps"] == 60
    assert counts["detections"] == 60
    assert counts["field_visits"] == 0
    assert counts["tiles"] >= 4
    ramps = read_ramps(city_gpkg_master)
    assert ramps["ramp_id"].is_unique
    assert ramps.crs.to_epsg() == 32610
    assert ramps.geometry.is_valid.all()
    # every outcome is present, so queries and plans have something to tell apart
    assert set(ramps["status"]) == {"compliant", "review", "non_compliant", "qc_failed"}
    assert (ramps.loc[ramps.status == "qc_failed", "qc_pass"] == False).all()  # noqa: E712
    # lon / lat near Davis and consistent with the outline centroid
    ll = ramps.geometry.centroid.to_crs(4326)
    assert np.allclose(ll.x, ramps["lon"], atol=1e-6)
    assert np.allclose(ll.y, ramps["lat"], atol=1e-6)
    assert ramps["lon"].between(-121.76, -121.72).all()


def test_moved_lines_keep_their_lengths(city_gpkg_master):
    lines = read_layer(city_gpkg_master, "measure_lines")
    widths = lines[lines.feature.str.match(r"^[CKL]\d")]
    assert len(widths) > 100
    # a rigid motion: every length line is still as long as its value (inches)
    assert np.abs(widths.geometry.length / 0.0254 - widths["value"]).max() < 0.05


def test_place_result_rotates_about_the_outline_centre(inventory_templates):
    res = inventory_templates[0]
    moved = place_result(res, (100.0, 200.0), math.pi / 2, ramp_id="x", source="s.laz")
    before = np.array([c[:2] for c in res.record["corners"].values()])
    after = np.array([c[:2] for c in moved.record["corners"].values()])
    assert np.allclose(after.mean(axis=0), (100.0, 200.0), atol=1e-3)
    d_before = np.linalg.norm(before - before.mean(axis=0), axis=1)
    d_after = np.linalg.norm(after - after.mean(axis=0), axis=1)
    assert np.allclose(d_before, d_after, atol=1e-3)
    # a quarter turn: the first corner's offset (dx, dy) becomes (-dy, dx)
    off_b = before[0] - before.mean(axis=0)
    off_a = after[0] - after.mean(axis=0)
    assert np.allclose(off_a, (-off_b[1], off_b[0]), atol=1e-3)
    assert moved.record["ramp_id"] == "x" and res.record["ramp_id"] != "x"
    assert moved.record["measurements"] == res.record["measurements"]


def test_same_seed_same_file_other_seed_other_places(make_inventory):
    a = read_ramps(make_inventory(n_ramps=12, seed=3))
    b = read_ramps(make_inventory(n_ramps=12, seed=3))
    c = read_ramps(make_inventory(n_ramps=12, seed=4))
    assert list(a["ramp_id"]) == list(b["ramp_id"])
    assert set(a["ramp_id"]) != set(c["ramp_id"])


def test_too_many_ramps_for_the_grid_is_an_error(tmp_path, inventory_templates):
    with pytest.raises(InputDataError, match="extent_m"):
        synthetic_inventory(tmp_path / "x.gpkg", n_ramps=50, extent_m=240.0,
                            templates=inventory_templates)
