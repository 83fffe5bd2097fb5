"""Bad tiles among good ones, and bad input to ``rampgis assess``."""

from __future__ import annotations

import dataclasses

import geopandas as gpd
import numpy as np
import pytest
from typer.testing import CliRunner

from rampgis.cli.assess import register
from rampgis.io import write_tile

from .conftest import match_truth

runner = CliRunner()


def _far_copy(tile, dx):
    return dataclasses.replace(tile, origin=tile.origin + np.array([dx, 0.0, 0.0]))


def test_corrupt_tiles_fail_alone_and_exit_1(scene, tmp_path, cli_app):
    d = tmp_path / "tiles"
    d.mkdir()
    good = d / "tile_000.laz"
    good.write_bytes(scene.labeled.read_bytes())
    far = _far_copy(scene.tile, 5000.0)
    write_tile(far, tmp_path / "far.laz")
    data = (tmp_path / "far.laz").read_bytes()
    (d / "a_truncated.laz").write_bytes(data[: len(data) // 2])
    (d / "b_header_only.laz").write_bytes(data[:375])
    (d / "c_not_las.laz").write_text("x,y,z\n1,2,3\n")
    write_tile(far.subset(np.zeros(len(far), dtype=bool)), d / "d_zero_points.laz")
    write_tile(dataclasses.replace(_far_copy(scene.tile, 9000.0), crs=None), d / "e_no_crs.laz")
    out = tmp_path / "ramps.gpkg"
    res = runner.invoke(cli_app(register), ["assess", str(d), "-o", str(out),
                                            "--labels-from-classification", "--workers", "1",
                                            "--no-progress"])
    assert res.exit_code == 1, res.output
    assert "1 tile(s) done, 5 failed" in res.output
    tiles = gpd.read_file(out, layer="tiles").set_index("source")
    assert tiles.loc["tile_000.laz", "status"] == "done"
    failed = tiles[tiles["status"] == "failed"]
    assert sorted(failed.index) == ["a_truncated.laz", "b_header_only.laz", "c_not_las.laz",
                                    "d_zero_points.laz", "e_no_crs.laz"]
    for source, err in failed["error"].items():
        assert source in err, err
    assert "no CRS" in failed.loc["e_no_crs.laz", "error"]
    assert "no points" in failed.loc["d_zero_points.laz", "error"]
    assert "ends" in failed.loc["b_header_only.laz", "error"]
    assert "ends early" in failed.loc["a_truncated.laz", "error"]
    ramps = gpd.read_file(out, layer="ramps")
    matched = match_truth(ramps, scene.truth, 1.0 / scene.unit_m)
    assert len(ramps) == len(scene.truth) and all(len(v) == 1 for v in matched.values())
    # a rerun retries the failed tiles only, and they fail again
    res = runner.invoke(cli_app(register), ["assess", str(d), "-o", str(out),
                                            "--labels-from-classification", "--workers", "1",
                                            "--no-progress"])
    assert res.exit_code == 1 and "0 tile(s) done, 5 failed, 1 already done" in res.output
    assert len(gpd.read_file(out, layer="ramps")) == len(scene.truth)
    assert len(gpd.read_file(out, layer="tiles")) == 6


def test_folder_without_tiles_is_bad_input(tmp_path, cli_app):
    (tmp_path / "empty").mkdir()
    res = runner.invoke(cli_app(register), ["assess", str(tmp_path / "empty"), "-o",
                                            str(tmp_path / "o.gpkg"), "--no-progress"])
    assert res.exit_code == 2
    assert "no LAS/LAZ files found" in res.output and "empty" in res.output


def test_missing_input_is_bad_input(tmp_path, cli_app):
    res = runner.invoke(cli_app(register), ["assess", str(tmp_path / "nope.laz"), "-o",
                                            str(tmp_path / "o.gpkg"), "--no-progress"])
    assert res.exit_code == 2 and "nope.laz: no such file" in res.output


def test_no_crs_anywhere_asks_for_crs(scene, tmp_path, cli_app):
    write_tile(dataclasses.replace(scene.tile, crs=None), tmp_path / "t.laz")
    res = runner.invoke(cli_app(register), ["assess", str(tmp_path / "t.laz"), "-o",
                                            str(tmp_path / "o.gpkg"), "--no-progress",
                                            "--labels-from-classification"])
    assert res.exit_code == 2
    assert "t.laz" in res.output and "--crs" in res.output
    assert len(res.output.strip().splitlines()) == 1


def test_unwritable_output_is_bad_input(scene, tmp_path, cli_app):
    res = runner.invoke(cli_app(register), ["assess", str(scene.labeled), "-o",
                                            str(tmp_path / "no" / "such" / "o.gpkg"),
                                            "--no-progress", "--labels-from-classification"])
    assert res.exit_code == 2 and "o.gpkg" in res.output and "does not exist" in res.output


def test_bad_rules_and_scheduler_are_bad_input(scene, tmp_path, cli_app):
    app = cli_app(register)
    res = runner.invoke(app, ["assess", str(scene.labeled), "-o", str(tmp_path / "o.gpkg"),
                              "--rules", "nosuch", "--no-progress"])
    assert res.exit_code == 2 and "nosuch" in res.output
    res = runner.invoke(app, ["assess", str(scene.labeled), "-o", str(tmp_path / "o.gpkg"),
                              "--scheduler", "localhost", "--no-progress"])
    assert res.exit_code == 2 and "tcp://" in res.output


def test_help_names_the_options(cli_app):
    res = runner.invoke(cli_app(register), ["assess", "--help"], env={"COLUMNS": "200"})
    assert res.exit_code == 0
    for opt in ("TILES_OR_DIRS", "--out", "--rules", "--crs", "--workers", "--scheduler",
                "--labels-from-classification", "--weights-detector", "--weights-segmenter",
                "--overwrite", "--no-progress"):
        assert opt in res.output


def test_crs_option_fills_a_missing_crs(scene, tmp_path, cli_app):
    write_tile(dataclasses.replace(scene.tile, crs=None), tmp_path / "t.laz")
    out = tmp_path / "o.gpkg"
    res = runner.invoke(cli_app(register), ["assess", str(tmp_path / "t.laz"), "-o", str(out),
                                            "--crs", "EPSG:2226", "--no-progress",
                                            "--labels-from-classification", "--workers", "1"])
    assert res.exit_code == 0, res.output
    ramps = gpd.read_file(out, layer="ramps")
    assert len(ramps) == len(scene.truth) and ramps.crs.to_epsg() == 2226


def test_report_flag_writes_one_page_per_ramp(scene, tmp_path, cli_app):
    pypdf = pytest.importorskip("pypdf")
    out = tmp_path / "run" / "ramps.gpkg"
    out.parent.mkdir()
    res = runner.invoke(cli_app(register), ["assess", str(scene.labeled), "-o", str(out),
                                            "--no-progress", "--labels-from-classification",
                                            "--report"])
    assert res.exit_code == 0, res.output
    ramps = gpd.read_file(out, layer="ramps")
    pdfs = sorted((out.parent / "reports").glob("*.pdf"))
    names = {p.stem for p in pdfs} - {"all"}
    assert names == set(ramps["ramp_id"]) and len(names) == len(ramps) > 0
    assert f"reports: {len(ramps)} ramps" in res.output
    for rid in ramps["ramp_id"]:
        reader = pypdf.PdfReader(out.parent / "reports" / f"{rid}.pdf")
        assert len(reader.pages) == 1 and rid in reader.pages[0].extract_text()


def test_disk_full_stops_with_one_line_and_the_rerun_finishes(scene, tmp_path, cli_app,
                                                              monkeypatch):
    """The disk fills while the second tile is written: the run stops with the reason
    (exit 2), the first tile stays committed, the half-written one is cleaned up, and
    the same command finishes the run with every ramp once."""
    import errno

    import pyogrio

    from rampgis.gis import write as gis_write

    from .conftest import split_tile

    split = tmp_path / "split"
    split_tile(scene.tile, [scene.centres()[0, 0]], split)
    out = tmp_path / "ramps.gpkg"
    real_write = pyogrio.write_dataframe
    calls = {"tiles": 0}

    def full_disk(df, path, *args, layer=None, **kw):
        if kw.get("append") and layer == "corners" and calls["tiles"] == 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        if kw.get("append") and layer == "tiles":
            calls["tiles"] += 1
        return real_write(df, path, *args, layer=layer, **kw)

    monkeypatch.setattr(gis_write.pyogrio, "write_dataframe", full_disk)
    args = ["assess", str(split), "-o", str(out), "--no-progress",
            "--labels-from-classification", "--workers", "1"]
    res = runner.invoke(cli_app(register), args)
    assert res.exit_code == 2, res.output
    assert "No space left on device" in res.output and str(out) in res.output
    assert "Traceback" not in res.output
    assert len(gpd.read_file(out, layer="tiles")) == 1   # the first tile is committed
    monkeypatch.setattr(gis_write.pyogrio, "write_dataframe", real_write)
    res = runner.invoke(cli_app(register), args)
    assert res.exit_code == 0, res.output
    ramps = gpd.read_file(out, layer="ramps")
    assert ramps["ramp_id"].is_unique and len(ramps) == len(scene.truth)
    assert len(gpd.read_file(out, layer="tiles")) == 2
    corners = gpd.read_file(out, layer="corners")
    assert len(corners) == corners.groupby(["ramp_id", "name"]).ngroups   # no duplicates
