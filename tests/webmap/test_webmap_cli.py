"""``rampgis map``: options, output, and errors as one line with exit code 2."""

from __future__ import annotations

import pytest
import typer
from typer.testing import CliRunner

from rampgis.cli.map import register

runner = CliRunner()


@pytest.fixture
def app(cli_app) -> typer.Typer:
    return cli_app(register)


def _err_line(result) -> str:
    text = (result.stderr or result.output).strip()
    assert "Traceback" not in text
    lines = text.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), text
    return lines[0]


def test_help_names_every_option(app):
    res = runner.invoke(app, ["map", "--help"], terminal_width=200)
    assert res.exit_code == 0
    for opt in ("--out", "--visits", "--basemap", "--reports", "--figures", "--no-figures",
                "--rules", "--title"):
        assert opt in res.output


def test_writes_the_map(app, city_gpkg_master, plan_gpkg, tmp_path):
    out = tmp_path / "m" / "map.html"
    res = runner.invoke(app, ["map", str(city_gpkg_master), "-o", str(out), "--visits",
                              str(plan_gpkg), "--basemap", "osm", "--no-figures"])
    assert res.exit_code == 0, res.output
    assert out.is_file() and "map ->" in res.output
    page = out.read_text()
    assert "tile.openstreetmap.org" in page
    assert '"days":[{' in page


def test_not_a_rampgis_result(app, plan_gpkg, tmp_path):
    res = runner.invoke(app, ["map", str(plan_gpkg), "-o", str(tmp_path / "m.html")])
    assert res.exit_code == 2
    assert "ramps" in _err_line(res)
    junk = tmp_path / "junk.gpkg"
    junk.write_text("not a database")
    res = runner.invoke(app, ["map", str(junk), "-o", str(tmp_path / "m.html")])
    assert res.exit_code == 2 and "not a GeoPackage" in _err_line(res)
    res = runner.invoke(app, ["map", str(tmp_path / "none.gpkg"), "-o", str(tmp_path / "m.html")])
    assert res.exit_code == 2 and "no such" in _err_line(res)


def test_output_cannot_be_written(app, city_gpkg_master, tmp_path):
    res = runner.invoke(app, ["map", str(city_gpkg_master), "-o", str(tmp_path)])
    assert res.exit_code == 2 and "folder" in _err_line(res)
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    res = runner.invoke(app, ["map", str(city_gpkg_master), "-o", str(blocker / "m.html")])
    assert res.exit_code == 2
    _err_line(res)


def test_visits_without_plan_layers(app, city_gpkg_master, tmp_path):
    res = runner.invoke(app, ["map", str(city_gpkg_master), "-o", str(tmp_path / "m.html"),
                              "--visits", str(city_gpkg_master)])
    assert res.exit_code == 2
    line = _err_line(res)
    assert "field_routes" in line and "rampgis plan" in line
    assert not (tmp_path / "m.html").exists()


def test_bad_basemap_is_a_usage_error(app, city_gpkg_master, tmp_path):
    res = runner.invoke(app, ["map", str(city_gpkg_master), "-o", str(tmp_path / "m.html"),
                              "--basemap", "google"])
    assert res.exit_code == 2


def test_unknown_rules_option(app, city_gpkg_master, tmp_path):
    res = runner.invoke(app, ["map", str(city_gpkg_master), "-o", str(tmp_path / "m.html"),
                              "--rules", "no_such_rules"])
    assert res.exit_code == 2 and "unknown rule set" in _err_line(res)
