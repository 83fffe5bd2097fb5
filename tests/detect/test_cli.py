"""``rampgis detect``: a small file with hand-built weights, a bad tile not losing the others."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from rampgis.cli.detect import register
from rampgis.detect import DETECTION_COLUMNS, read_detections
from rampgis.io import write_tile

from .test_infer import mark_boxes_crs, marked_tile, street_tile

runner = CliRunner()


@pytest.fixture
def app(cli_app) -> typer.Typer:
    return cli_app(register)


def test_help(app):
    res = runner.invoke(app, ["detect", "--help"], env={"COLUMNS": "200"})
    assert res.exit_code == 0
    for word in ("tiles", "--out", "--weights", "--score-threshold", "--crs"):
        assert word in res.output


def test_detect_writes_layer_and_survives_bad_tile(app, tmp_path, rng, bright_weights):
    good = tmp_path / "good.laz"
    write_tile(marked_tile(rng), good)
    bad = tmp_path / "bad.laz"
    bad.write_bytes(b"not a las file")
    out = tmp_path / "det.gpkg"
    args = ["detect", str(bad), str(good), "-o", str(out), "-w", str(bright_weights),
            "-t", "0.1", "--no-progress"]
    res = runner.invoke(app, args)
    assert res.exit_code == 1, res.output
    assert "bad.laz" in res.output and "skipped" in res.output
    gdf = read_detections(out)
    assert list(gdf.columns) == [*DETECTION_COLUMNS, "geometry"]
    assert gdf.crs.to_epsg() == 2226
    # the good tile's two patches, in place, by descending score
    assert len(gdf) == 2, gdf
    np.testing.assert_allclose([g.bounds for g in gdf.geometry], mark_boxes_crs(), atol=1e-3)
    scores = gdf["score"].to_numpy()
    assert (scores >= 0.1).all() and (scores < 1).all() and scores[0] > scores[1], scores
    assert (gdf["source"] == str(good)).all()
    assert list(gdf["det_id"]) == ["good:6000041:2000050", "good:6000069:2000020"]
    assert gdf["det_id"].is_unique and gdf["ramp_id"].isna().all()
    with sqlite3.connect(out) as con:
        assert con.execute("PRAGMA user_version").fetchone()[0] == 10300
        n = con.execute("SELECT count(*) FROM detections").fetchone()[0]
    assert n == 2


def test_bad_weights_is_one_line_error(app, tmp_path):
    res = runner.invoke(app, ["detect", str(tmp_path / "x.laz"), "-o", str(tmp_path / "o.gpkg"),
                              "-w", str(tmp_path / "missing.pt")])
    assert res.exit_code == 2
    assert "error:" in res.output and "Traceback" not in res.output


def test_tile_in_another_crs_is_skipped_not_fatal(app, tmp_path, rng, bright_weights):
    import pyproj

    feet = marked_tile(rng)
    metres = street_tile(rng)
    metres.crs = pyproj.CRS("EPSG:32610")
    metres.origin = [500_000.0, 4_200_000.0, 0.0]
    metres.horizontal_unit_m = metres.vertical_unit_m = 1.0
    a, b = tmp_path / "a.laz", tmp_path / "b.laz"
    write_tile(feet, a)
    write_tile(metres, b)
    out = tmp_path / "det.gpkg"
    res = runner.invoke(app, ["detect", str(a), str(b), "-o", str(out), "-w",
                              str(bright_weights), "-t", "0", "--no-progress"])
    assert res.exit_code == 1, res.output
    assert "b.laz: skipped" in res.output and "EPSG:32610" in res.output
    gdf = read_detections(out)
    assert gdf.crs.to_epsg() == 2226
    assert (gdf["source"] == str(a)).all()
    np.testing.assert_allclose([g.bounds for g in gdf.geometry], mark_boxes_crs(), atol=1e-3)
