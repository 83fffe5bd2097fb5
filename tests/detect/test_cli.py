"""``rampgis detect``: a small file with tiny weights, and a bad tile not losing the others."""

from __future__ import annotations

import pytest
import typer
from typer.testing import CliRunner

from rampgis.cli.detect import register
from rampgis.detect import DETECTION_COLUMNS, read_detections
from rampgis.io import write_tile

from .test_infer import street_tile

runner = CliRunner()


@pytest.fixture
def app(cli_app) -> typer.Typer:
    return cli_app(register)


def test_help(app):
    res = runner.invoke(app, ["detect", "--help"], env={"COLUMNS": "200"})
    assert res.exit_code == 0
    for word in ("tiles", "--out", "--weights", "--score-threshold", "--crs"):
        assert word in res.output


def test_detect_writes_layer_and_survives_bad_tile(app, tmp_path, rng, tiny_weights):
    good = tmp_path / "good.laz"
    write_tile(street_tile(rng), good)
    bad = tmp_path / "bad.laz"
    bad.write_bytes(b"not a las file")
    out = tmp_path / "det.gpkg"
    args = ["detect", str(bad), str(good), "-o", str(out), "-w", str(tiny_weights), "-t", "0",
            "--no-progress"]
    res = runner.invoke(app, args)
    assert res.exit_code == 1, res.output
    assert "bad.laz" in res.output and "skipped" in res.output
    gdf = read_detections(out)
    assert set(DETECTION_COLUMNS) <= set(gdf.columns)
    assert gdf.crs.to_epsg() == 2226
    assert set(gdf["source"]) <= {str(good)}


def test_bad_weights_is_one_line_error(app, tmp_path):
    res = runner.invoke(app, ["detect", str(tmp_path / "x.laz"), "-o", str(tmp_path / "o.gpkg"),
                              "-w", str(tmp_path / "missing.pt")])
    assert res.exit_code == 2
    assert "error:" in res.output and "Traceback" not in res.output


def test_tile_in_another_crs_is_skipped_not_fatal(app, tmp_path, rng, tiny_weights):
    import pyproj

    feet = street_tile(rng)
    metres = street_tile(rng)
    metres.crs = pyproj.CRS("EPSG:32610")
    metres.origin = [500_000.0, 4_200_000.0, 0.0]
    metres.horizontal_unit_m = metres.vertical_unit_m = 1.0
    a, b = tmp_path / "a.laz", tmp_path / "b.laz"
    write_tile(feet, a)
    write_tile(metres, b)
    out = tmp_path / "det.gpkg"
    res = runner.invoke(app, ["detect", str(a), str(b), "-o", str(out), "-w", str(tiny_weights),
                              "-t", "0", "--no-progress"])
    assert res.exit_code == 1, res.output
    assert "b.laz: skipped" in res.output and "EPSG:32610" in res.output
    assert read_detections(out).crs.to_epsg() == 2226
