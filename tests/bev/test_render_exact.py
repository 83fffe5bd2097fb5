"""BEV encoding, exact: the density table, clipping at both ends, metadata, the bands each
choice needs, tiles rendered a slice at a time, tiles without or with all-zero intensity,
street points, grids in feet, and every refusal with its message."""

from __future__ import annotations

import logging
import re

import numpy as np
import pyproj
import pytest

import rampgis.bev.render as render_mod
from rampgis import __version__
from rampgis.bev.bins import BandSums
from rampgis.bev.grid import RasterGrid
from rampgis.bev.ground import GroundModel
from rampgis.bev.render import (
    HEIGHT_RANGE_M,
    BevImage,
    check_projected,
    encode_bands,
    intensity_scale,
    render_points,
    render_tile,
    street_points,
    tile_grid,
)
from rampgis.errors import CRSError, InputDataError
from rampgis.io.tile import chunk_slices

DEGREES_ADVICE = (
    "is in degrees; reproject the cloud to a projected CRS first, e.g. `pdal translate "
    'in.laz out.laz reprojection --filters.reprojection.out_srs="EPSG:2226"` (the State '
    "Plane or UTM zone of the survey)"
)


def _grid(w=8, h=1, size=1.0) -> RasterGrid:
    return RasterGrid.from_bounds(0.0, 0.0, w * size, h * size, pixel_size=size)


def _sums(count, *, intensity=None, height=None, size=1.0) -> BandSums:
    count = np.asarray(count, dtype=np.int64).reshape(1, -1)
    g = _grid(count.shape[1], size=size)

    def total(mean):
        return None if mean is None else np.asarray(mean, float).reshape(1, -1) * count

    return BandSums(g, count, total(intensity), total(height))


def _tile_grid(tile, pixel_size_m: float = 0.1) -> RasterGrid:
    """A grid over the tile's extent with pixels of *pixel_size_m* metres."""
    xy = tile.to_crs_xy(tile.xyz_m)
    return tile_grid((xy[:, 0].min(), xy[:, 1].min(), xy[:, 0].max(), xy[:, 1].max()),
                     pixel_size_m=pixel_size_m, unit_m=tile.horizontal_unit_m, crs=tile.crs)


@pytest.mark.parametrize("saturation", [16.0, 10.5])
def test_density_table(saturation):
    counts = np.array([0, 1, 2, 3, 7, 10, 11, 16, 40])
    img = encode_bands(_sums(counts), bands=("density",), density_saturation=saturation)
    n = counts.astype(float)
    with np.errstate(divide="ignore"):
        t = np.minimum(np.log(n) / np.log(saturation), 1.0)
    want = np.where(counts == 0, 0, np.rint(1.0 + 254.0 * t)).astype(np.uint8)
    assert img.band("density")[0].tolist() == want.tolist()
    assert img.band("density")[0, -1] == 255 and img.band("density")[0, 1] == 1
    assert img.meta["density_saturation"] == saturation
    # ceil(10.5) = 11 points are past the saturation: still 255
    if saturation == 10.5:
        assert img.band("density")[0, 6] == 255


def test_values_clip_at_both_ends_of_their_scale():
    lo_h, hi_h = HEIGHT_RANGE_M
    img = encode_bands(_sums([1, 1, 1, 1, 0], intensity=[50, 100, 1100, 5000, 0],
                             height=[lo_h - 1.0, lo_h, hi_h, hi_h + 1.0, 0.0]),
                       intensity_range=(100.0, 1100.0), bands=("intensity", "height"))
    assert img.band("intensity")[0].tolist() == [1, 1, 255, 255, 0]
    assert img.band("height")[0].tolist() == [1, 1, 255, 255, 0]


def test_metadata_and_source():
    s = _sums([2, 0, 3], intensity=[10, 0, 20], height=[0.0, 0.0, 0.1], size=0.5)
    img = encode_bands(s, intensity_range=(0.0, 40.0), unit_m=0.3048, source="t.laz",
                       meta={"patch": 7})
    assert img.source == "t.laz"
    assert set(img.meta) == {"pixel_size_m", "height_range_m", "density_saturation",
                             "n_points", "rampgis_version", "intensity_source",
                             "intensity_lo", "intensity_hi", "patch"}
    assert img.meta["pixel_size_m"] == pytest.approx(0.5 * 0.3048)
    assert img.meta["height_range_m"] == list(HEIGHT_RANGE_M)
    assert img.meta["n_points"] == 5 and img.meta["patch"] == 7
    assert img.meta["rampgis_version"] == __version__
    assert (img.meta["intensity_lo"], img.meta["intensity_hi"]) == (0.0, 40.0)
    plain = encode_bands(s, intensity_range=(0.0, 40.0))
    assert plain.source == "<memory>" and plain.meta["pixel_size_m"] == 0.5
    noint = encode_bands(_sums([1], height=[0.0]))
    assert noint.meta["intensity_source"] == "height"
    assert noint.meta["intensity_lo"] is None and noint.meta["intensity_hi"] is None


def test_each_band_needs_only_its_own_sums():
    counts = [1, 0, 2]
    dens = encode_bands(_sums(counts), bands=("density",))  # no height, no intensity
    assert dens.band_names == ("density",)
    inten = encode_bands(_sums(counts, intensity=[5, 0, 9]), intensity_range=(0, 10),
                         bands=("intensity", "density"))
    assert inten.band("intensity")[0].tolist() == [128, 0, 230]
    for bands in (("height",), ("intensity",), ("density", "height")):
        with pytest.raises(InputDataError, match=re.escape(
                f"s.laz: no heights to render the {bands} band(s)")):
            encode_bands(_sums(counts), bands=bands, source="s.laz")


def test_encoding_refusals_are_named():
    s = _sums([1], intensity=[3], height=[0.0])
    encode_bands(s, intensity_range=(0, 1), density_saturation=1.5)
    with pytest.raises(InputDataError, match=r"^density_saturation must be > 1, got 1$"):
        encode_bands(s, intensity_range=(0, 1), density_saturation=1)
    with pytest.raises(InputDataError,
                       match=r"^a.laz: intensity_range is needed to encode intensity$"):
        encode_bands(s, source="a.laz")
    with pytest.raises(InputDataError,
                       match=r"^a.laz: intensity range needs hi > lo, got 2.0, 2.0$"):
        encode_bands(s, intensity_range=(2, 2), source="a.laz")


def test_intensity_scale_limits():
    assert intensity_scale(np.array([7], np.uint16)) == (7.0, 8.0)
    assert intensity_scale(np.arange(101, dtype=np.uint16)) == (1.0, 99.0)  # defaults 1, 99
    assert intensity_scale(np.arange(101.0), 0.0, 100.0) == (0.0, 100.0)
    f32 = np.array([0.0, 1.0], np.float32)  # percentiles of float64 values
    want = tuple(float(p) for p in np.percentile(f32.astype(np.float64), [33.0, 66.0]))
    assert intensity_scale(f32, 33.0, 66.0) == want
    for lo, hi in ((5.0, 5.0), (-1.0, 50.0), (1.0, 100.5)):
        with pytest.raises(InputDataError, match=re.escape(
                f"need 0 <= lo_pct < hi_pct <= 100, got {lo}, {hi}")):
            intensity_scale(np.arange(10), lo, hi)
    with pytest.raises(InputDataError, match="^no intensity values to scale$"):
        intensity_scale(np.array([np.nan, np.inf]))


def test_render_points_scales_and_passes_its_options(caplog):
    g = _grid(3)
    x, y = [0.5, 0.6, 1.5, 2.5], [0.5, 0.5, 0.5, 0.5]
    inten, h = [0, 10, 50, 100], [0.0, 0.0, 0.1, 0.2]
    with caplog.at_level(logging.WARNING, logger="rampgis.bev.render"):
        img = render_points(x, y, grid=g, intensity=inten, height_m=h, unit_m=0.3048,
                            source="p.laz", meta={"k": 1}, density_saturation=2)
    assert "no intensity" not in caplog.text
    lo, hi = intensity_scale(np.array(inten))
    assert (img.meta["intensity_lo"], img.meta["intensity_hi"]) == (lo, hi)
    assert img.source == "p.laz" and img.meta["k"] == 1
    assert img.meta["pixel_size_m"] == pytest.approx(0.3048)
    assert img.band("density")[0].tolist() == [255, 1, 1]  # 2 points: the saturation
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="rampgis.bev.render"):
        render_points(x, y, grid=g, height_m=h, source="q.laz")
    assert [r.getMessage() for r in caplog.records] == [
        "q.laz: no intensity; the intensity band repeats the height band"]
    assert render_points(x, y, grid=g, height_m=h).source == "<memory>"
    # no point at all, with intensity: an empty image on the unit scale
    empty = render_points([], [], grid=g, intensity=[], height_m=[])
    assert not empty.bands.any()
    assert (empty.meta["intensity_lo"], empty.meta["intensity_hi"]) == (0.0, 1.0)


def test_street_points_band_edges_and_empty(scene):
    tile, _ = scene
    ground = GroundModel.from_points(tile.xyz_m)
    h = ground.height_above(tile.xyz_m)
    xy, hs, inten = street_points(tile, ground, below_m=0.02, above_m=0.05)
    keep = (h >= -0.02) & (h <= 0.05)
    assert len(hs) == int(keep.sum()) > 0
    np.testing.assert_array_equal(hs, h[keep])
    np.testing.assert_array_equal(inten, tile.intensity[keep])
    np.testing.assert_array_equal(xy, tile.to_crs_xy(tile.xyz_m[keep]))
    e_xy, e_h, e_i = street_points(tile.subset(np.zeros(len(tile), bool)), ground)
    assert e_xy.shape == (0, 2) and e_h.shape == (0,)
    assert e_i.shape == (0,) and e_i.dtype == tile.intensity.dtype
    bare = tile.subset(np.arange(len(tile)))
    bare.intensity = None
    b_xy, _, b_i = street_points(bare, ground)
    assert b_i is None and len(b_xy) > 0
    assert street_points(bare.subset(np.zeros(len(bare), bool)), ground)[2] is None
    bad = tile.subset(np.arange(10))
    bad.xyz_m = bad.xyz_m.copy()
    bad.xyz_m[3, 2] = np.nan
    with pytest.raises(InputDataError, match=re.escape(
            f"{tile.source}: some coordinates are NaN or infinite; drop them first (e.g. "
            "pdal translate with a filters.range on X, Y, Z)")):
        street_points(bad, ground)


@pytest.mark.parametrize("n_slices", [2, 3])
def test_sliced_street_points_and_render_equal_whole(scene, monkeypatch, n_slices):
    tile, _ = scene
    ground = GroundModel.from_points(tile.xyz_m)
    grid = _tile_grid(tile)
    whole_pts = street_points(tile, ground)
    whole = render_tile(tile, grid, ground=ground)
    k = -(-len(tile) // n_slices)
    monkeypatch.setattr(render_mod, "chunk_slices", lambda n, _k=k: chunk_slices(n, _k))
    assert len(render_mod.chunk_slices(len(tile))) == n_slices
    for a, b in zip(street_points(tile, ground), whole_pts, strict=True):
        np.testing.assert_array_equal(a, b)
    sliced = render_tile(tile, grid, ground=ground)
    np.testing.assert_array_equal(sliced.bands, whole.bands)
    assert sliced.meta == whole.meta


def test_a_tile_whose_last_slice_is_off_the_street_still_renders(scene, monkeypatch):
    tile, n_street = scene
    ground = GroundModel.from_points(tile.xyz_m)
    grid = _tile_grid(tile)
    # the scene's car and tree points come last: one slice holds only them
    monkeypatch.setattr(render_mod, "chunk_slices",
                        lambda n: [slice(0, n_street), slice(n_street, n)])
    img = render_tile(tile, grid, ground=ground)
    assert img.meta["n_points"] == n_street


def test_render_tile_without_or_with_zero_intensity_uses_heights(scene, caplog):
    tile, _ = scene
    ground = GroundModel.from_points(tile.xyz_m)
    grid = _tile_grid(tile)
    ref = render_tile(tile, grid, ground=ground)
    for name, inten in (("none", None), ("zero", np.zeros(len(tile), np.uint16))):
        t = tile.subset(np.arange(len(tile)))
        t.intensity, t.source = inten, f"{name}.laz"
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="rampgis.bev.render"):
            img = render_tile(t, grid, ground=ground)
        assert [r.getMessage() for r in caplog.records] == [
            f"{name}.laz: no intensity; the intensity band repeats the height band"]
        np.testing.assert_array_equal(img.band("intensity"), img.band("height"))
        np.testing.assert_array_equal(img.band("height"), ref.band("height"))
        np.testing.assert_array_equal(img.band("density"), ref.band("density"))
        assert img.meta["intensity_source"] == "height"
        assert img.meta["intensity_lo"] is None
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="rampgis.bev.render"):
        render_tile(tile, grid, ground=ground)
    assert "no intensity" not in caplog.text


def test_render_tile_passes_its_options_and_names_its_tile(scene):
    tile, _ = scene
    grid = _tile_grid(tile)
    img = render_tile(tile, grid, bands=("density", "height"), density_saturation=3,
                      meta={"patch": 2}, intensity_range=(0.0, 1.0))
    assert img.band_names == ("density", "height") and img.source == tile.source
    assert img.meta["patch"] == 2 and img.meta["density_saturation"] == 3.0
    assert img.meta["pixel_size_m"] == pytest.approx(0.1)
    nan = tile.subset(np.arange(len(tile)))
    nan.xyz_m = nan.xyz_m.copy()
    nan.xyz_m[0, 0] = np.nan
    with pytest.raises(InputDataError, match=re.escape(
            f"{tile.source}: some coordinates are NaN or infinite")):
        render_tile(nan, grid)
    floating = tile.subset(np.arange(len(tile)))
    ground = GroundModel.from_points(floating.xyz_m - [0, 0, 5.0])
    with pytest.raises(InputDataError, match=re.escape(
            "m above the local ground); check the vertical unit of the CRS (pass --crs) or "
            "that the tile is a street scan") + "$"):
        render_tile(floating, grid, ground=ground)
    geo_grid = RasterGrid(grid.transform, grid.height, grid.width, pyproj.CRS("EPSG:4326"))
    with pytest.raises(CRSError, match=re.escape(f"{tile.source}: CRS 'WGS 84' ")):
        render_tile(tile, geo_grid)
    geo = tile.subset(np.arange(len(tile)))
    geo.crs = pyproj.CRS("EPSG:4326")
    with pytest.raises(CRSError, match=re.escape(f"{tile.source}: CRS 'WGS 84' ")):
        render_tile(geo, grid)


def test_check_projected_says_what_to_do():
    check_projected(None)
    check_projected(pyproj.CRS("EPSG:2226"))
    with pytest.raises(CRSError, match=re.escape("x.laz: CRS 'WGS 84' " + DEGREES_ADVICE)):
        check_projected(pyproj.CRS("EPSG:4326"), "x.laz")
    with pytest.raises(CRSError, match=re.escape("input: CRS 'WGS 84' " + DEGREES_ADVICE)):
        check_projected(pyproj.CRS("EPSG:4326"))


def test_tile_grid_in_feet_and_its_refusals():
    ft = 0.3048006096012192
    g = tile_grid((0.0, 0.0, 10.0, 5.0), pixel_size_m=2 * ft, unit_m=ft, crs=None)
    assert g.pixel_size == pytest.approx(2.0) and g.shape == (3, 5)
    for size, unit in ((0.0, 1.0), (0.1, 0.0), (-0.1, 1.0), (0.1, -1.0)):
        with pytest.raises(InputDataError, match=re.escape(
                f"pixel_size_m and unit_m must be positive: {size}, {unit}")):
            tile_grid((0.0, 0.0, 1.0, 1.0), pixel_size_m=size, unit_m=unit, crs=None)
    with pytest.raises(CRSError, match="is in degrees"):
        tile_grid((0.0, 0.0, 1.0, 1.0), pixel_size_m=0.1, unit_m=1.0,
                  crs=pyproj.CRS("EPSG:4326"))


def test_bev_image_refusals_are_named():
    g = _grid(3)
    BevImage(np.zeros((1, 1, 3), np.uint8), ("density",), g)
    with pytest.raises(InputDataError, match=re.escape(
            "BevImage bands must be (C, H, W) uint8, got (1, 1, 3) float64")):
        BevImage(np.zeros((1, 1, 3)), ("density",), g)
    with pytest.raises(InputDataError, match=re.escape(
            "BevImage bands must be (C, H, W) uint8, got (1, 3) uint8")):
        BevImage(np.zeros((1, 3), np.uint8), ("density",), g)
    with pytest.raises(InputDataError, match=re.escape("2 band names for 1 bands")):
        BevImage(np.zeros((1, 4, 3), np.uint8), ("density", "height"), g)
    with pytest.raises(InputDataError, match=re.escape(
            "bands (1, 4) do not match the grid (1, 3)")):
        BevImage(np.zeros((1, 1, 4), np.uint8), ("density",), g)
    img = BevImage(np.zeros((1, 1, 3), np.uint8), ("density",), g)
    with pytest.raises(KeyError, match=re.escape(
            "no band 'height'; this image has ('density',)")):
        img.band("height")


def test_a_tile_in_feet_states_its_pixels_in_metres(scene_laz):
    from rampgis.io import read_tile

    tile = read_tile(scene_laz)
    assert tile.horizontal_unit_m != 1.0
    grid = _tile_grid(tile)
    img = render_tile(tile, grid)
    assert img.meta["pixel_size_m"] == pytest.approx(0.1)
    assert grid.pixel_size == pytest.approx(0.1 / tile.horizontal_unit_m)
