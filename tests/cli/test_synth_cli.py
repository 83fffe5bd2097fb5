"""``rampgis synth``: help, a tiny run, and one-line errors with exit code 2."""

from __future__ import annotations

import functools

import pytest
import typer
from typer.testing import CliRunner

import rampgis.synth.generate as generate
from rampgis.cli.synth import register
from rampgis.synth.scanner import ScannerConfig


@pytest.fixture
def app(cli_app) -> typer.Typer:
    return cli_app(register)


runner = CliRunner()


def test_help(app):
    res = runner.invoke(app, ["synth", "--help"])
    assert res.exit_code == 0
    for word in (
        "OUT_DIR",
        "--tiles",
        "--seed",
        "--crs",
        "--tile-size",
        "--rotation",
        "--second-pass",
        "truth.gpkg",
    ):
        assert word in res.output


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--tiles", "0"], "--tiles must be between 1 and 400"),
        (["--tiles", "401"], "--tiles must be between 1 and 400"),
        (["--crs", "EPSG:4326"], "geographic"),
        (["--crs", "nonsense"], "unknown CRS"),
        (["--tile-size", "5"], "--tile-size"),
    ],
)
def test_bad_input_exits_2_with_one_clear_line(app, tmp_path, args, message):
    res = runner.invoke(app, ["synth", str(tmp_path / "out"), *args])
    assert res.exit_code == 2
    assert message in res.output
    assert "Traceback" not in res.output
    assert res.output.strip().count("\n") == 0


def test_unwritable_folder(app, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    res = runner.invoke(app, ["synth", str(blocker / "x"), "--tiles", "1"])
    assert res.exit_code == 2 and "cannot write" in res.output


def test_small_run(app, tmp_path, monkeypatch):
    cheap = ScannerConfig(profile_rate_hz=30.0, angular_step_deg=0.4)
    monkeypatch.setattr(
        generate, "generate_scene", functools.partial(generate.generate_scene, scanner=cheap)
    )
    out = tmp_path / "out"
    res = runner.invoke(
        app,
        [
            "synth",
            str(out),
            "--tiles",
            "1",
            "--seed",
            "3",
            "--tile-size",
            "40",
            "--crs",
            "EPSG:32610",
            "--no-progress",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "wrote 1 tile(s)" in res.output
    assert (out / "tile_000.laz").stat().st_size > 0 and (out / "truth.gpkg").exists()
