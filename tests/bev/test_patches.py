"""Patches: layout, streaming == in-memory, GeoTIFF round trip, many tiles, bad files."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import geopandas as gpd
import numpy as np
import pyproj
import pytest
import rasterio
from hypothesis import given, settings
from hypothesis import strategies as st

from rampgis.bev.geotiff import read_geotiff, write_geotiff
from rampgis.bev.ground import GroundModel
from rampgis.bev.patches import iter_patches, patch_layout
from rampgis.bev.rasterize import patch_names, rasterize_tiles
from rampgis.bev.render import render_tile
from rampgis.errors import CRSError, InputDataError, LasReadError
from rampgis.io import PointTile, read_tile, write_tile

from .conftest import scene_tile

SMALL = {"patch_size_m": 3.2, "overlap_m": 0.8, "canvas_px": 64}  # 5 cm pixels


def test_layout_covers_the_extent_with_the_overlap():
    lay = patch_layout((100.0, 50.0, 160.0, 110.0), unit_m=1.0, crs=None)
    assert (lay.n_rows, lay.n_cols) == (3, 3)
    first, last = lay.patch_grid(0).bounds, lay.patch_grid(len(lay) - 1).bounds
    assert first[0] <= 100.0 and first[3] >= 110.0 and last[2] >= 160.0 and last[1] <= 50.0
    a, b = lay.patch_grid(0).bounds, lay.patch_grid(1).bounds
    assert a[2] - b[0] == pytest.approx(6.4)
    assert lay.patch_grid(4).shape == (1280, 1280)


def test_layout_in_feet_keeps_metre_pixels():
    ft = 0.3048006096012192
    lay = patch_layout((0.0, 0.0, 200.0, 100.0), unit_m=ft, crs=None)
    assert lay.pixel_size_m == pytest.approx(0.02)
    b = lay.patch_grid(0).bounds
    assert (b[2] - b[0]) * ft == pytest.approx(25.6)


def test_streaming_patches_equal_the_in_memory_render(scene_laz):
    patches = list(iter_patches(scene_laz, chunk_points=4000, **SMALL))
    tile = read_tile(scene_laz)
    xy = tile.to_crs_coords(tile.xyz_m)
    lay = patch_layout((*xy[:, :2].min(axis=0), *xy[:, :2].max(axis=0)),
                       unit_m=tile.horizontal_unit_m, crs=tile.crs, **SMALL)
    ground = GroundModel.from_points(tile.xyz_m)
    assert 4 <= len(patches) <= len(lay)
    for img in patches:
        grid = lay.patch_grid(img.meta["patch"])
        assert img.grid == grid
        ref = render_tile(tile, grid, ground=ground)
        np.testing.assert_array_equal(img.bands, ref.bands)
        assert img.meta["intensity_lo"] == ref.meta["intensity_lo"]
        assert img.meta["pixel_size_m"] == pytest.approx(0.05)


def test_small_canvas_budget_gives_the_same_patches(scene_laz):
    whole = list(iter_patches(scene_laz, **SMALL))
    grouped = list(iter_patches(scene_laz, max_canvas_pixels=1, **SMALL))
    assert [p.meta["patch"] for p in whole] == [p.meta["patch"] for p in grouped]
    for a, b in zip(whole, grouped, strict=True):
        np.testing.assert_array_equal(a.bands, b.bands)


def test_patch_geotiff_opens_with_crs_bounds_and_band_names(scene_laz, tmp_path):
    img = next(iter_patches(scene_laz, **SMALL))
    path = write_geotiff(img, tmp_path / "p.tif")
    with rasterio.open(path) as src:
        assert pyproj.CRS(src.crs.to_wkt()).equals(pyproj.CRS("EPSG:2226"))
        assert src.descriptions == ("intensity", "height", "density")
        assert tuple(src.bounds) == pytest.approx(img.grid.bounds, abs=1e-6)
        assert src.nodata == 0 and src.compression.name == "deflate"
        assert float(src.tags()["intensity_lo"]) == img.meta["intensity_lo"]
        np.testing.assert_array_equal(src.read(), img.bands)
    back = read_geotiff(path)
    assert back.meta == img.meta and back.band_names == img.band_names
    assert back.grid.transform.almost_equals(img.grid.transform)
    np.testing.assert_array_equal(back.bands, img.bands)


def test_no_intensity_tile_warns_and_uses_height(tmp_path, caplog):
    tile, _ = scene_tile(4, intensity=False)
    path = tmp_path / "noint.laz"
    write_tile(tile, path)
    with caplog.at_level(logging.WARNING, logger="rampgis.bev"):
        imgs = list(iter_patches(path, **SMALL))
    assert "noint.laz: no intensity" in caplog.text
    assert all(i.meta["intensity_source"] == "height" for i in imgs)
    np.testing.assert_array_equal(imgs[0].band("intensity"), imgs[0].band("height"))


def _degrees_tile(path):
    rng = np.random.default_rng(1)
    tile = PointTile(xyz_m=rng.uniform(0, 0.001, (100, 3)), intensity=None,
                     classification=np.full(100, 2), crs=pyproj.CRS("EPSG:4326"),
                     origin=(-121.7, 38.5, 0.0), source="geo")
    write_tile(tile, path, scale_crs_units=1e-8)
    return path


def test_geographic_crs_is_refused(tmp_path):
    path = _degrees_tile(tmp_path / "geo.laz")
    with pytest.raises(CRSError, match="geo.laz.*geographic.*projected"):
        next(iter_patches(path))


def test_bad_parameters_fail_before_reading(tmp_path):
    with pytest.raises(InputDataError, match="overlap"):
        next(iter_patches(tmp_path / "missing.laz", patch_size_m=2.0, overlap_m=3.0))
    with pytest.raises(LasReadError, match="missing.laz"):
        next(iter_patches(tmp_path / "missing.laz"))


def test_one_bad_tile_does_not_lose_the_others(scene_laz, tmp_path):
    broken = tmp_path / "broken.laz"
    broken.write_bytes(scene_laz.read_bytes()[:5000])
    geo = _degrees_tile(tmp_path / "geo.laz")
    out = tmp_path / "out"
    rep = rasterize_tiles([broken, scene_laz, geo], out, **SMALL)
    assert [t.status for t in rep.tiles] == ["failed", "done", "failed"]
    assert "broken.laz" in rep.failed[0].error and "geographic" in rep.failed[1].error
    names = sorted(p.name for p in out.glob("*.tif"))
    assert names == sorted(r.path for r in rep.patches) and names[0].startswith("scene_p")
    assert not list(out.glob("broken_*")) and not rep.ok
    index = json.loads(rep.index_path.read_text())
    assert len(index["patches"]) == len(rep.patches) and index["tiles"][0]["status"] == "failed"
    gdf = gpd.read_file(rep.gpkg_path, layer="patches")
    assert len(gdf) == len(rep.patches) and gdf.crs.equals(pyproj.CRS("EPSG:2226"))


def test_same_stem_in_two_folders_gets_the_folder_name(scene_laz, tmp_path):
    other = tmp_path / "b" / scene_laz.name
    other.parent.mkdir()
    other.write_bytes(scene_laz.read_bytes())
    rep = rasterize_tiles([scene_laz, other], tmp_path / "out", **SMALL)
    assert rep.ok
    prefixes = {r.path.rsplit("_p", 1)[0] for r in rep.patches}
    assert prefixes == {f"{scene_laz.parent.name}_scene", "b_scene"}
    with pytest.raises(InputDataError, match="different folders"):
        patch_names([Path("x/a/t.laz"), Path("y/a/t.laz")])


def test_empty_file_is_named(tmp_path):
    empty = PointTile(np.empty((0, 3)), None, np.empty(0), pyproj.CRS("EPSG:32610"), (0, 0, 0))
    path = tmp_path / "empty.laz"
    write_tile(empty, path)
    with pytest.raises(InputDataError, match="empty.laz: no points"):
        next(iter_patches(path))


def test_nan_coordinates_are_named():
    tile, _ = scene_tile(5)
    tile.xyz_m[:3, 0] = np.nan  # LAS stores integers; NaNs come from upstream processing
    grid = patch_layout((0.0, 0.0, 5.0, 5.0), unit_m=1.0, crs=tile.crs, **SMALL).patch_grid(0)
    with pytest.raises(InputDataError, match="scene-5.*NaN"):
        render_tile(tile, grid)
    ground = GroundModel.from_points(tile.xyz_m[3:])
    with pytest.raises(InputDataError, match="scene-5.*NaN"):
        render_tile(tile, grid, ground=ground)


@settings(max_examples=60, deadline=None)
@given(
    x0=st.floats(-1e6, 1e6), y0=st.floats(-1e6, 1e6),
    w=st.floats(0.5, 200.0), h=st.floats(0.5, 200.0),
    size=st.floats(5.0, 40.0), frac=st.floats(0.0, 0.5), canvas=st.integers(64, 1280),
    unit=st.sampled_from([1.0, 0.3048006096012192, 0.3048]),
)
def test_layout_covers_any_extent_on_one_lattice(x0, y0, w, h, size, frac, canvas, unit):
    lay = patch_layout((x0, y0, x0 + w, y0 + h), unit_m=unit, crs=None, patch_size_m=size,
                       overlap_m=frac * size, canvas_px=canvas)
    first, last = lay.patch_grid(0).bounds, lay.patch_grid(len(lay) - 1).bounds
    tol = 1e-9 * (abs(x0) + abs(y0) + 1.0)
    assert first[0] <= x0 + tol and first[3] >= y0 + h - tol
    assert last[2] >= x0 + w - tol and last[1] <= y0 + tol
    # neighbours overlap by whole pixels and by at least the request minus half a pixel
    if lay.n_cols > 1:
        a, b = lay.patch_grid(0), lay.patch_grid(1)
        shift = (b.transform.c - a.transform.c) / a.pixel_size
        assert shift == pytest.approx(round(shift), abs=1e-6)
        overlap_m = (a.bounds[2] - b.bounds[0]) * unit
        assert overlap_m >= frac * size - 0.5 * lay.pixel_size_m - 1e-6
