"""BEV rendering: exact pixel values, scales, the no-intensity fallback, bad input."""

from __future__ import annotations

import logging

import numpy as np
import pyproj
import pytest

from rampgis.bev.grid import RasterGrid
from rampgis.bev.ground import GroundModel, street_level_mask
from rampgis.bev.render import (
    BANDS,
    BevImage,
    accumulate_bands,
    encode_bands,
    intensity_scale,
    render_points,
    render_tile,
    tile_grid,
)
from rampgis.errors import CRSError, InputDataError
from rampgis.io import read_tile


@pytest.fixture
def grid() -> RasterGrid:
    return RasterGrid.from_bounds(10.0, 20.0, 13.0, 22.0, pixel_size=1.0)  # 2 x 3


def test_known_points_give_known_pixels(grid):
    # pixel (row 0, col 0): two points; (row 1, col 2): one; the rest empty
    x = [10.2, 10.7, 12.5]
    y = [21.5, 21.9, 20.1]
    img = render_points(x, y, grid=grid, intensity=[200, 400, 5000], height_m=[-0.3, 0.1, 0.9],
                        intensity_range=(100.0, 1100.0), density_saturation=4)
    assert img.band_names == BANDS and img.shape == (3, 2, 3)
    # mean 300 -> 1 + 254 * 0.2 = 51.8; 5000 clips to 255
    assert img.band("intensity").tolist() == [[52, 0, 0], [0, 0, 255]]
    # mean -0.1 m -> 1 + 254 * 0.25 = 64.5 -> 64 (round half to even); 0.9 clips
    assert img.band("height").tolist() == [[64, 0, 0], [0, 0, 255]]
    # 2 points of a saturation of 4: 1 + 254 * ln2 / ln4 = 128
    assert img.band("density").tolist() == [[128, 0, 0], [0, 0, 1]]
    assert img.meta["intensity_lo"] == 100.0 and img.meta["intensity_hi"] == 1100.0
    assert img.meta["pixel_size_m"] == 1.0 and img.meta["n_points"] == 3


def test_points_outside_the_grid_are_dropped(grid):
    img = render_points([9.0, 14.0, 11.5], [21.0, 21.0, 30.0], grid=grid,
                        height_m=[0.0, 0.0, 0.0], bands=("height", "density"))
    assert not img.bands.any() and img.meta["n_points"] == 0


def test_band_selection_and_order(grid):
    img = render_points([10.5], [21.5], grid=grid, intensity=[7], height_m=[0.0],
                        intensity_range=(0, 10), bands=("density", "intensity"))
    assert img.band_names == ("density", "intensity")
    with pytest.raises(InputDataError, match="bands"):
        render_points([10.5], [21.5], grid=grid, height_m=[0.0], bands=("rgb",))


def test_no_intensity_falls_back_to_height_with_a_warning(grid, caplog):
    with caplog.at_level(logging.WARNING, logger="rampgis.bev.render"):
        img = render_points([10.5, 12.5], [21.5, 20.5], grid=grid, height_m=[0.1, 0.5],
                            source="noint.laz")
    assert "noint.laz: no intensity" in caplog.text
    np.testing.assert_array_equal(img.band("intensity"), img.band("height"))
    assert img.meta["intensity_source"] == "height"


def test_chunked_sums_equal_one_pass(rng, grid):
    x, y = rng.uniform(10, 13, 500), rng.uniform(20, 22, 500)
    inten, h = rng.integers(0, 60000, 500), rng.uniform(-0.4, 0.6, 500)
    whole = accumulate_bands(grid, x, y, intensity=inten, height_m=h)
    parts = [accumulate_bands(grid, x[s], y[s], intensity=inten[s], height_m=h[s])
             for s in np.array_split(np.arange(500), 3)]
    summed = parts[0] + parts[1] + parts[2]
    a = encode_bands(whole, intensity_range=(0, 60000))
    b = encode_bands(summed, intensity_range=(0, 60000))
    np.testing.assert_array_equal(a.bands, b.bands)


def test_intensity_scale_is_robust_to_spikes(rng):
    v = np.concatenate([rng.normal(20000, 1000, 10000), np.full(50, 65535)])
    lo, hi = intensity_scale(v)
    assert 17000 < lo < 18500 and 21500 < hi < 23000
    assert intensity_scale(np.full(10, 5)) == (5.0, 6.0)


def test_nan_coordinates_are_refused(grid):
    with pytest.raises(InputDataError, match="NaN"):
        render_points([np.nan], [21.0], grid=grid, height_m=[0.0])


def test_render_tile_drops_car_and_tree(scene):
    tile, n_street = scene
    xy = tile.to_crs_coords(tile.xyz_m)
    grid = tile_grid((xy[:, 0].min(), xy[:, 1].min(), xy[:, 0].max(), xy[:, 1].max()),
                     pixel_size_m=0.1, unit_m=tile.horizontal_unit_m, crs=tile.crs)
    img = render_tile(tile, grid)
    street_only = render_tile(tile.subset(np.arange(n_street)), grid,
                              ground=GroundModel.from_points(tile.xyz_m),
                              intensity_range=(img.meta["intensity_lo"], img.meta["intensity_hi"]))
    # the car and the tree add nothing: the image equals that of the street points alone
    np.testing.assert_array_equal(img.bands, street_only.bands)
    assert img.meta["n_points"] == n_street
    assert isinstance(img, BevImage) and img.crs == tile.crs


def test_render_tile_refuses_degrees_and_empty_street(scene):
    tile, _ = scene
    geo = tile.subset(np.arange(len(tile)))
    geo.crs = pyproj.CRS("EPSG:4326")
    grid = RasterGrid.from_bounds(0, 0, 1, 1, pixel_size=0.1)
    with pytest.raises(CRSError, match="degrees.*pdal translate"):
        render_tile(geo, grid)
    floating = tile.subset(np.arange(len(tile)))
    ground = GroundModel.from_points(floating.xyz_m - [0, 0, 5.0])  # everything 5 m up
    with pytest.raises(InputDataError, match="scene-3: no street-level points"):
        render_tile(floating, grid, ground=ground)


@pytest.mark.real
def test_real_crop_keeps_every_ramp_point(real_crop_copy):
    tile = read_tile(real_crop_copy)
    ground = GroundModel.from_points(tile.xyz_m)
    ramp = (tile.classification >= 120) & (tile.classification <= 125)
    assert street_level_mask(ground.height_above(tile.xyz_m[ramp])).all()
    xy = tile.to_crs_coords(tile.xyz_m)
    grid = tile_grid((*xy[:, :2].min(axis=0), *xy[:, :2].max(axis=0)), pixel_size_m=0.02,
                     unit_m=tile.horizontal_unit_m, crs=tile.crs)
    img = render_tile(tile, grid, ground=ground)
    assert img.meta["n_points"] == len(tile) and img.meta["intensity_source"] == "intensity"
    assert img.band("density").astype(bool).sum() > 0.3 * len(tile)


def test_integer_intensity_scale_equals_the_float_percentiles(rng):
    """Unsigned intensities are partitioned as integers: the same numbers as numpy's
    percentiles of their float64 values (and of floats with NaNs dropped)."""
    for _ in range(300):
        n = int(rng.integers(1, 3000))
        v = rng.integers(0, int(rng.choice([3, 256, 65536])), n).astype(
            rng.choice([np.uint8, np.uint16]))
        lo, hi = np.sort(rng.uniform(0, 100, 2))
        if hi <= lo:
            continue
        want = tuple(float(p) for p in np.percentile(v.astype(np.float64), [lo, hi]))
        want = want if want[1] > want[0] else (want[0], want[0] + 1.0)
        assert intensity_scale(v, lo, hi) == want
    f = np.array([np.nan, 3.0, 1.0, 2.0, np.inf])
    assert intensity_scale(f, 0.0, 100.0) == (1.0, 3.0)


def test_render_tile_in_slices_equals_one_accumulation(scene, monkeypatch):
    """The tile is rendered a slice of points at a time: the same bands as one
    accumulation of all its street points."""
    import rampgis.io.tile as tile_mod

    tile, _ = scene
    xy = tile.to_crs_xy(tile.xyz_m)
    grid = tile_grid((xy[:, 0].min(), xy[:, 1].min(), xy[:, 0].max(), xy[:, 1].max()),
                     pixel_size_m=0.1, unit_m=tile.horizontal_unit_m, crs=tile.crs)
    ground = GroundModel.from_points(tile.xyz_m)
    h = ground.height_above(tile.xyz_m)
    keep = street_level_mask(h)
    sums = accumulate_bands(grid, xy[keep, 0], xy[keep, 1], intensity=tile.intensity[keep],
                            height_m=h[keep])
    whole = encode_bands(sums, intensity_range=intensity_scale(tile.intensity[keep]),
                         unit_m=tile.horizontal_unit_m)
    import rampgis.bev.render as render_mod

    monkeypatch.setattr(render_mod, "chunk_slices",
                        lambda n, k=max(1, len(tile) // 7): tile_mod.chunk_slices(n, k))
    sliced = render_tile(tile, grid, ground=ground)
    np.testing.assert_array_equal(sliced.bands, whole.bands)
    assert sliced.meta["n_points"] == int(keep.sum())
