"""generate_scene: labeled/unlabeled LAZ, truth GeoPackage, JSON; determinism and units."""

from __future__ import annotations

import json
import sqlite3

import geopandas as gpd
import numpy as np
import pytest
import shapely

from rampgis.errors import CRSError, InputDataError, OutputError
from rampgis.io import read_tile
from rampgis.synth.generate import MAX_TILES, false_origin, generate_scene
from rampgis.synth.obstacles import ObstacleKind
from rampgis.synth.placement import place_obstacles
from rampgis.synth.scanner import ScannerConfig
from rampgis.synth.surfaces import build_street_scene
from rampgis.synth.truth import ramp_truth
from rampgis.units import US_SURVEY_FOOT_M

#: A sparse scanner keeps these tests fast; the geometry is the same as the default.
CHEAP = ScannerConfig(profile_rate_hz=40.0, angular_step_deg=0.3)
SEED = 3


def _run(out, crs="EPSG:2226", seed=SEED, **kw):
    return generate_scene(
        out, n_tiles=1, seed=seed, crs=crs, tile_size_m=40.0, progress=False, scanner=CHEAP, **kw
    )


@pytest.fixture(scope="module")
def feet(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("feet"))


def test_files_and_contents(feet):
    names = sorted(p.name for p in feet.out_dir.iterdir())
    assert names == ["crops", "ramps.json", "tile_000.laz", "tile_000_unlabeled.laz", "truth.gpkg"]
    lab = read_tile(feet.tiles[0])
    unl = read_tile(feet.unlabeled_tiles[0])
    assert lab.crs.to_epsg() == 2226 and np.isclose(lab.horizontal_unit_m, US_SURVEY_FOOT_M)
    assert len(lab) == len(unl) == feet.n_points > 10_000
    assert np.array_equal(lab.xyz_m, unl.xyz_m)
    assert np.isin(lab.classification, np.arange(120, 126)).any()
    assert not np.isin(unl.classification, np.arange(120, 126)).any()
    assert not np.isin(unl.classification, [64, 65, 66]).any()
    meta = json.loads(feet.ramps_json.read_text())
    assert meta["seed"] == SEED and len(meta["ramps"]) == feet.n_ramps > 0
    assert meta["ramps"][0]["params"]["ramp_id"] == meta["ramps"][0]["ramp_id"]


def test_every_truth_ramp_has_labeled_points(feet):
    truth = gpd.read_file(feet.truth_gpkg, layer="truth_ramps")
    assert len(truth) == feet.n_ramps
    assert truth.crs.to_epsg() == 2226
    for col in ("ramp_id", "A1", "N2", "compliant", "status", "P1x", "P6z", "kind", "params_json"):
        assert col in truth.columns
    tile = read_tile(feet.tiles[0])
    xy = tile.to_crs_coords(tile.xyz_m)[:, :2]
    ramp = np.isin(tile.classification, np.arange(120, 126))
    for geom in truth.geometry:
        inside = shapely.contains_xy(geom, xy[:, 0], xy[:, 1])
        assert (inside & ramp).sum() > 100
    # the corners sit on the outline, in CRS units
    first = truth.iloc[0]
    p1 = shapely.Point(first["P1x"], first["P1y"])
    assert truth.geometry.iloc[0].exterior.distance(p1) < 1e-6
    con = sqlite3.connect(feet.truth_gpkg)
    assert con.execute("PRAGMA user_version").fetchone()[0] == 10300  # GPKG 1.3
    con.close()


def test_same_seed_gives_identical_bytes(feet, tmp_path):
    again = _run(tmp_path / "again")
    for a, b in zip(
        [*feet.tiles, *feet.unlabeled_tiles, feet.truth_gpkg, feet.ramps_json],
        [*again.tiles, *again.unlabeled_tiles, again.truth_gpkg, again.ramps_json],
        strict=True,
    ):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_feet_and_metres_describe_the_same_ground(feet, tmp_path):
    metres = _run(tmp_path / "m", crs="EPSG:32610")
    a = read_tile(feet.tiles[0])
    b = read_tile(metres.tiles[0])
    assert b.crs.to_epsg() == 32610 and b.horizontal_unit_m == 1.0
    # scene metres = (CRS coordinates - false origin) * unit
    sa = (a.to_crs_coords(a.xyz_m) - feet.origin) * a.unit_scale_m
    sb = (b.to_crs_coords(b.xyz_m) - metres.origin) * b.unit_scale_m
    assert len(sa) == len(sb)
    assert np.abs(sa - sb).max() < 1e-3  # LAS resolution 0.25 mm
    assert np.array_equal(a.classification, b.classification)
    ta = gpd.read_file(feet.truth_gpkg)
    tb = gpd.read_file(metres.truth_gpkg)
    assert np.allclose(ta["A1"], tb["A1"], equal_nan=True)
    assert np.allclose(
        (ta["P3x"] - feet.origin[0]) * US_SURVEY_FOOT_M, tb["P3x"] - metres.origin[0], atol=1e-6
    )


def test_obstacles_keep_off_the_ramps():
    scene = build_street_scene(SEED, tile_size_m=60.0)
    obs = place_obstacles(scene, np.random.default_rng(0))
    assert {ObstacleKind.CAR, ObstacleKind.TREE, ObstacleKind.POLE} <= {o.kind for o in obs}
    outlines = [shapely.Polygon(ramp_truth(d).outline_xy) for d in scene.ramps]
    for o in obs:
        for outline in outlines:
            assert not o.footprint().intersects(outline)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"crs": "EPSG:999999"}, CRSError, "unknown CRS"),
        ({"crs": "EPSG:4326"}, CRSError, "geographic"),
        ({"n_tiles": 0}, InputDataError, "--tiles"),
        ({"n_tiles": -3}, InputDataError, "--tiles"),
        ({"n_tiles": MAX_TILES + 1}, InputDataError, "--tiles"),
        ({"n_tiles": 2.5}, InputDataError, "whole number"),
        ({"tile_size_m": 0.0}, InputDataError, "--tile-size"),
        ({"rotation_deg": float("nan")}, InputDataError, "--rotation"),
    ],
)
def test_bad_input_fails_before_any_work(tmp_path, kwargs, error, match):
    out = tmp_path / "never"
    args = {"n_tiles": 1, "seed": 1, **kwargs}
    with pytest.raises(error, match=match):
        generate_scene(out, progress=False, **args)
    assert not out.exists()


def test_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="a_file"):
        generate_scene(blocker / "sub", n_tiles=1, seed=1, progress=False)
    with pytest.raises(OutputError, match="not a folder"):
        generate_scene(blocker, n_tiles=1, seed=1, progress=False)


def test_false_origin_is_inside_the_crs_area():
    for code in ("EPSG:2226", "EPSG:2227", "EPSG:32610", "EPSG:3310"):
        import pyproj

        crs = pyproj.CRS(code)
        x, y, _ = false_origin(crs)
        lon, lat = pyproj.Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(x, y)
        west, south, east, north = crs.area_of_use.bounds
        assert west <= lon <= east and south <= lat <= north, code
