"""``rampgis plan``: help, a run with every output, one-line errors with exit code 2."""

from __future__ import annotations

import logging

import gpxpy
import pytest
import typer
from typer.testing import CliRunner

from rampgis.cli.plan import register
from rampgis.gis.read import read_layer, validate

runner = CliRunner()

START = "-121.7405,38.5449"


@pytest.fixture
def app(cli_app) -> typer.Typer:
    return cli_app(register)


def _error_line(res) -> str:
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("error: ")
    return lines[0]


def test_help(app):
    res = runner.invoke(app, ["plan", "--help"])
    assert res.exit_code == 0
    for word in ("RAMPS.gpkg", "--start", "--out", "--per-day", "--hours-per-day",
                 "--minutes-per-ramp", "--speed-kmh", "--detour-factor", "--status",
                 "--gpx", "--csv", "--png", "--time-limit-s", "field_visits",
                 "non_compliant"):
        assert word in res.output


def test_run_writes_every_output(app, city_gpkg_master, tmp_path):
    out, gpx, csv_path, png = (tmp_path / n for n in ("v.gpkg", "v.gpx", "v.csv", "v.png"))
    res = runner.invoke(app, ["plan", str(city_gpkg_master), "--start", START, "-o", str(out),
                              "--gpx", str(gpx), "--csv", str(csv_path), "--png", str(png),
                              "--per-day", "20", "--time-limit-s", "1"])
    assert res.exit_code == 0, res.output
    n = validate(out, layers=("field_visits",))["field_visits"]
    days = read_layer(out, "field_routes")
    assert n > 0 and days["n_ramps"].max() <= 20
    assert f"in {len(days)} days" in res.stdout
    assert len(gpxpy.parse(gpx.read_text()).routes) == len(days)
    assert len(csv_path.read_text().splitlines()) == n + 1
    assert png.stat().st_size > 10_000


def test_status_option(app, city_gpkg_master, tmp_path):
    out = tmp_path / "v.gpkg"
    res = runner.invoke(app, ["plan", str(city_gpkg_master), "--start", START, "-o", str(out),
                              "--status", "qc_failed", "--time-limit-s", "0.5"])
    assert res.exit_code == 0, res.output
    assert set(read_layer(out, "field_visits")["status"]) == {"qc_failed"}


@pytest.mark.parametrize("args,message", [
    (["--status", "non_compliant,broken"], "unknown status 'broken'"),
    (["--per-day", "0"], "--per-day"),
    (["--per-day", "-2"], "--per-day"),
    (["--start", "abc"], "--start 'abc': not two numbers"),
    (["--start", "38.5449,-121.7405"], "LON first"),
    (["--hours-per-day", "0.5", "--speed-kmh", "2"], "cannot be visited in one day"),
])
def test_bad_values_exit_2(app, city_gpkg_master, tmp_path, args, message):
    base = ["plan", str(city_gpkg_master), "--start", START, "-o", str(tmp_path / "v.gpkg")]
    res = runner.invoke(app, base + args)
    assert res.exit_code == 2, res.output
    assert message in _error_line(res)
    assert not (tmp_path / "v.gpkg").exists()


def test_not_a_geopackage_exit_2(app, tmp_path):
    bad = tmp_path / "ramps.gpkg"
    bad.write_text("hello\n")
    res = runner.invoke(app, ["plan", str(bad), "--start", START, "-o", str(tmp_path / "v")])
    assert res.exit_code == 2
    assert "not a GeoPackage" in _error_line(res)


def test_not_an_inventory_exit_2(app, plan60, tmp_path):
    from rampgis.plan import write_plan

    other = write_plan(plan60, tmp_path / "visits.gpkg")
    res = runner.invoke(app, ["plan", str(other), "--start", START, "-o",
                              str(tmp_path / "v.gpkg")])
    assert res.exit_code == 2
    assert "layer 'ramps' missing" in _error_line(res)


def test_missing_file_exit_2(app, tmp_path):
    res = runner.invoke(app, ["plan", str(tmp_path / "nope.gpkg"), "--start", START, "-o",
                              str(tmp_path / "v.gpkg")])
    assert res.exit_code == 2
    assert "no such GeoPackage" in _error_line(res)


def test_far_start_warns_exit_0(app, city_gpkg_master, tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="rampgis"):
        res = runner.invoke(app, ["plan", str(city_gpkg_master), "--start", "-121.74,40.53",
                                  "--speed-kmh", "120", "--hours-per-day", "10",
                                  "-o", str(tmp_path / "v.gpkg"), "--time-limit-s", "0.5"])
    assert res.exit_code == 0, res.output
    assert any("km from the nearest ramp" in r.getMessage() for r in caplog.records)


def test_empty_plan_exit_0(app, make_inventory, tmp_path):
    empty = make_inventory(n_ramps=0)
    out = tmp_path / "v.gpkg"
    res = runner.invoke(app, ["plan", str(empty), "--start", START, "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "no ramp needs a visit" in res.stdout
    assert validate(out, layers=("field_visits",)) == {"field_visits": 0}
