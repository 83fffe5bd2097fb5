"""``rampgis demo``: help, and one small labeled run (files, GeoPackage, map, summary)."""

from __future__ import annotations

import re

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

import rampgis.pipeline.demo as demo
from rampgis.cli.demo import register
from rampgis.gis.read import read_layer, read_ramps, validate

runner = CliRunner()


@pytest.fixture
def app(cli_app) -> typer.Typer:
    return cli_app(register)


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    """One tile, its classification as labels (no model runs), one worker."""
    out = tmp_path_factory.mktemp("demo")
    return demo.run_demo(out, n_tiles=1, seed=7, workers=1, progress=False, labeled=True)


def _printed_counts(text: str) -> dict[str, int]:
    line = next(x for x in text.splitlines() if x.startswith("ramps: "))
    return {s: int(n) for n, s in re.findall(r"(\d+) ([a-z_]+)", line)}


def test_help(app):
    res = runner.invoke(app, ["demo", "--help"])
    assert res.exit_code == 0
    for word in ("--out", "--tiles", "--seed", "--workers", "--no-progress", "ramps.gpkg",
                 "ramps_map.png", "truth.gpkg"):
        assert word in res.output


def test_bad_workers(app, tmp_path):
    res = runner.invoke(app, ["demo", "-o", str(tmp_path), "--workers", "0"])
    assert res.exit_code == 2


def test_files_and_geopackage(result):
    assert result.gpkg.is_file() and result.map_png.is_file() and result.truth_gpkg.is_file()
    assert [p.name for p in result.tiles] == ["tile_000.laz"]
    counts = validate(result.gpkg)
    assert counts["tiles"] == 1
    assert counts["ramps"] == sum(result.counts.values()) > 0
    assert result.exit_code == 0


def test_map_is_a_real_image_with_status_colours(result):
    from matplotlib.colors import to_rgb
    from matplotlib.image import imread

    data = result.map_png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    img = imread(result.map_png)[..., :3]
    assert img.shape[0] >= 500 and img.shape[1] >= 500
    px = np.round(img * 255).astype(int)

    def n_pixels(status: str) -> int:
        rgb = np.round(np.array(to_rgb(demo.STATUS_COLORS[status])) * 255).astype(int)
        return int((np.abs(px - rgb).max(axis=-1) <= 2).sum())

    present = {s for s, n in result.counts.items() if n}
    # a legend patch alone, from a colour no other map element shares (the grey of
    # qc_failed is also that of grid lines and text)
    absent = set(demo.STATUS_ORDER) - present - {"qc_failed"}
    legend_only = max((n_pixels(s) for s in absent), default=0)
    for s in present:
        assert n_pixels(s) > legend_only + 50, (s, n_pixels(s), legend_only)


def test_summary_matches_geopackage(result, app, monkeypatch):
    ramps = read_ramps(result.gpkg)
    expected = {s: int((ramps["status"] == s).sum()) for s in demo.STATUS_ORDER}
    assert result.counts == expected
    monkeypatch.setattr(demo, "run_demo", lambda *a, **k: result)
    res = runner.invoke(app, ["demo", "-o", str(result.out_dir), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert _printed_counts(res.output) == expected
    assert str(result.gpkg) in res.output and str(result.map_png) in res.output
    m = re.search(r"found (\d+)/(\d+) truth ramps.*status agrees (\d+)/(\d+)", res.output)
    assert m is not None
    found, total, agree, matched = map(int, m.groups())
    assert total == result.truth.n_truth == len(read_layer(result.truth_gpkg, "truth_ramps"))
    assert found == matched == result.truth.n_found <= total
    assert agree == result.truth.n_agree <= found
    assert found > 0


def test_compare_with_truth_by_location(result):
    ramps = read_ramps(result.gpkg)
    truth = read_layer(result.truth_gpkg, "truth_ramps")
    same = demo.compare_with_truth(truth.assign(status="review"), truth)
    assert same.n_found == same.n_truth == len(truth) and same.n_extra == 0
    assert same.n_agree == int((truth["status"] == "review").sum())
    far = ramps.copy()
    far["geometry"] = ramps.geometry.translate(10_000.0, 0.0)
    none = demo.compare_with_truth(far, truth)
    assert none.n_found == 0 and none.n_extra == len(ramps)


def test_truth_match_of_a_ramp_without_outline_uses_its_lon_lat():
    """A qc_failed ramp has no outline: it is matched at its lon / lat point; a ramp
    with neither counts as an extra, not a crash."""
    import geopandas as gpd
    from pyproj import Transformer
    from shapely.geometry import box

    from rampgis.pipeline.demo import compare_with_truth

    lon, lat = Transformer.from_crs("EPSG:2226", "EPSG:4326", always_xy=True).transform(
        6707050.0, 1973050.0)
    ramps = gpd.GeoDataFrame(
        {"ramp_id": ["a", "b"], "status": ["qc_failed", "compliant"],
         "lon": [lon, float("nan")], "lat": [lat, float("nan")]},
        geometry=[None, None], crs="EPSG:2226")
    truth = gpd.GeoDataFrame({"ramp_id": ["t"], "status": ["review"]},
                             geometry=[box(6707045, 1973045, 6707055, 1973055)],
                             crs="EPSG:2226")
    got = compare_with_truth(ramps, truth)
    assert (got.n_found, got.n_extra, got.n_agree) == (1, 1, 0)
    assert got.pairs == [("a", "t", "qc_failed", "review")]


def test_web_map_and_reports_beside_the_geopackage(result):
    ramps = read_ramps(result.gpkg)
    html = result.map_html.read_text(encoding="utf-8")
    assert result.map_html.parent == result.gpkg.parent
    for rid in ramps["ramp_id"]:
        assert rid in html
        assert (result.reports_dir / f"{rid}.pdf").read_bytes()[:5] == b"%PDF-"
        assert f"reports/{rid}.pdf" in html   # each ramp links its report
    # scripts and styles are inline: nothing to fetch
    assert not re.search(r"<(script|link|img)[^>]+(src|href)=[\"']https?:", html)
