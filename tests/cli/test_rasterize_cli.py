"""``rampgis rasterize``: help, a tiny run, failures reported with exit code 1."""

from __future__ import annotations

import pytest
import typer
from typer.testing import CliRunner

from rampgis.cli.rasterize import register
from rampgis.io import write_tile

runner = CliRunner()


@pytest.fixture
def app(cli_app) -> typer.Typer:
    return cli_app(register)


@pytest.fixture
def laz(tmp_path):
    from rampgis.synth.crop import sample_ramp_crop

    crop, _ = sample_ramp_crop(seed=2, density_pts_m2=200)
    path = tmp_path / "t.laz"
    write_tile(crop.tile, path)
    return path


def test_help(app):
    res = runner.invoke(app, ["rasterize", "--help"])
    assert res.exit_code == 0
    for word in ("TILES", "--out", "--patch-size-m", "--overlap-m", "--canvas-px", "--bands",
                 "--crs", "patches.json"):
        assert word in res.output


def test_run_writes_patches(app, laz, tmp_path):
    out = tmp_path / "out"
    res = runner.invoke(app, ["rasterize", str(laz), "-o", str(out), "--patch-size-m", "3.2",
                              "--overlap-m", "0.8", "--canvas-px", "32", "--bands",
                              "intensity,density", "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "from 1 of 1 tile(s)" in res.output
    assert list(out.glob("t_p*.tif")) and (out / "patches.json").exists()


def test_bad_tile_exit_1_and_bad_option_exit_2(app, laz, tmp_path):
    res = runner.invoke(app, ["rasterize", str(laz), str(tmp_path / "nope.laz"), "-o",
                              str(tmp_path / "o"), "--canvas-px", "32", "--patch-size-m", "3.2",
                              "--overlap-m", "0.8", "--no-progress"])
    assert res.exit_code == 1 and "nope.laz: no such file" in res.output
    res = runner.invoke(app, ["rasterize", str(laz), "-o", str(tmp_path / "o"), "--bands",
                              "rgb", "--no-progress"])
    assert res.exit_code == 2 and "bands must be" in res.output
