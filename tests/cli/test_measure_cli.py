"""``rampgis measure`` through typer's CliRunner: records, files, and bad input."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from typer.testing import CliRunner

from rampgis.cli.main import app
from rampgis.io import PointTile, write_tile
from rampgis.io.crs import parse_crs
from rampgis.synth import sample_ramp_crop

_runner = CliRunner()


def invoke(args: list[str]):
    """Run the CLI; drop the stderr log handler it installs (bound to the runner's stream)."""
    try:
        return _runner.invoke(app, args)
    finally:
        logger = logging.getLogger("rampgis")
        for h in [h for h in logger.handlers if getattr(h, "_rampgis_cli", False)]:
            logger.removeHandler(h)


def _write(path, xyz, labels, crs="EPSG:32610"):
    tile = PointTile(xyz_m=xyz, intensity=None, classification=labels,
                     crs=None if crs is None else parse_crs(crs), origin=[500000.0, 4e6, 0.0],
                     source=str(path))
    write_tile(tile, path)
    return path


@pytest.fixture(scope="module")
def crop_file(tmp_path_factory):
    ramp, _ = sample_ramp_crop(seed=41, density_pts_m2=600.0)
    return _write(tmp_path_factory.mktemp("crop") / "ramp41.laz", ramp.xyz_m, ramp.labels)


def _one_line_error(result) -> str:
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    lines = result.output.strip().splitlines()
    err = [ln for ln in lines if ln.startswith("error:")]
    assert len(err) == 1, lines
    assert all(ln.startswith(("error:", "WARNING ")) for ln in lines), lines
    return err[0]


def test_measure_prints_the_record_and_writes_files(crop_file, tmp_path):
    out_json, out_png = tmp_path / "r.json", tmp_path / "r.png"
    res = invoke(["measure", str(crop_file), "--json", str(out_json),
                              "--plot", str(out_png), "--ramp-id", "R-41"])
    assert res.exit_code == 0, res.output
    rec = json.loads(out_json.read_text())
    assert rec["ramp_id"] == "R-41" and rec["rules"] == "caltrans"
    assert rec["status"] in ("compliant", "non_compliant", "review", "qc_failed")
    assert set(rec["corners"]) == {"P1", "P2", "P3", "P4", "P5", "P6"}
    if rec["qc"]["passed"]:
        assert rec["corners"]["P1"][0] > 400_000  # input CRS, not local metres
        assert rec["measurements"]["A2"] is not None
    assert out_png.read_bytes()[:4] == b"\x89PNG"
    res = invoke(["measure", str(crop_file), "--rules", "ada2010"])
    assert res.exit_code == 0
    assert json.loads(res.stdout)["rules"] == "ada2010"


def test_no_ramp_labels(tmp_path, rng):
    xyz = rng.uniform(0, 5, (2000, 3))
    path = _write(tmp_path / "ground.las", xyz, np.full(2000, 2, np.uint8))
    assert "ramp component code" in _one_line_error(invoke(["measure", str(path)]))


def test_missing_file_bad_rules_and_no_crs(tmp_path, crop_file, rng):
    assert "no such file" in _one_line_error(
        invoke(["measure", str(tmp_path / "nope.laz")]))
    assert "rule set" in _one_line_error(
        invoke(["measure", str(crop_file), "--rules", "nyc"]))
    path = _write(tmp_path / "nocrs.las", rng.uniform(0, 5, (500, 3)),
                  np.full(500, 120, np.uint8), crs=None)
    assert "--crs" in _one_line_error(invoke(["measure", str(path)]))


def _qc_failed_or_clear_error(result) -> None:
    assert "Traceback" not in result.output
    if result.exit_code == 0:
        rec = json.loads(result.stdout)
        assert rec["status"] == "qc_failed" and rec["qc"]["reasons"]
        assert all(v is None for v in rec["measurements"].values())
    else:
        _one_line_error(result)


def test_one_component_only(tmp_path):
    ramp, _ = sample_ramp_crop(seed=42, density_pts_m2=600.0)
    labels = np.where(ramp.labels == 120, 120, 2).astype(np.uint8)
    path = _write(tmp_path / "center_only.laz", ramp.xyz_m, labels)
    _qc_failed_or_clear_error(invoke(["measure", str(path)]))


def test_too_few_points(tmp_path, rng):
    xyz = rng.uniform(0, 2, (40, 3))
    labels = rng.choice(np.array([120, 122, 123], np.uint8), 40)
    path = _write(tmp_path / "few.laz", xyz, labels)
    _qc_failed_or_clear_error(invoke(["measure", str(path)]))


def test_collinear_points(tmp_path):
    x = np.linspace(0, 3, 3000)
    xyz = np.column_stack([x, 2 * x, 0.05 * x])
    labels = np.repeat(np.array([122, 120, 123], np.uint8), 1000)
    path = _write(tmp_path / "line.laz", xyz, labels)
    _qc_failed_or_clear_error(invoke(["measure", str(path)]))


def test_unwritable_outputs(crop_file, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert "cannot write" in _one_line_error(
        invoke(["measure", str(crop_file), "--json", str(blocker / "r.json")]))


def test_outline_option(crop_file, tmp_path):
    recs = {}
    for mode in ("labels", "auto", "geometry"):
        out = tmp_path / f"{mode}.json"
        res = invoke(["measure", str(crop_file), "--outline", mode, "--json", str(out)])
        assert res.exit_code == 0, res.output
        recs[mode] = json.loads(out.read_text())
    assert recs["labels"]["outline"] == "labels"
    assert recs["geometry"]["outline"] == "geometry"
    assert recs["auto"]["outline"] in ("labels", "geometry")
    used = recs["auto"]["outline"]
    # the same corners as the mode it chose (its landing ends only at slope breaks)
    assert recs["auto"]["corners"] == recs[used]["corners"]
    res = invoke(["measure", str(crop_file), "--outline", "sometimes"])
    assert res.exit_code == 2 and "--outline" in res.output
