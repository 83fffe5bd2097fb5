"""Ramp figures: points by component rasterised, stored as base64 PNG, read back."""

from __future__ import annotations

import numpy as np
import pytest

from rampgis.gis.figures import (
    COMPONENT_COLOURS,
    OTHER_COLOUR,
    RampFigure,
    read_figure,
    read_figures,
    render_figure,
)
from rampgis.gis.read import validate
from rampgis.gis.write import InventoryWriter


def _rgb(hex_colour: str) -> tuple[int, int, int]:
    h = hex_colour.lstrip("#")
    return int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16)


def test_pixels_take_the_colour_of_their_points():
    # a 4 m x 2 m area, 1 px = 0.5 m: one point per named pixel
    xy = np.array([[0.25, 1.75], [3.75, 0.25], [2.25, 1.25], [2.3, 1.2], [2.2, 1.3],
                   [0.0, 0.0], [4.0, 2.0]])
    codes = np.array([120, 124, 2, 2, 121, 2, 2])
    fig = render_figure(xy, codes, max_px=8, extent=(0.0, 0.0, 4.0, 2.0))
    img = fig.image()
    assert img.shape == (4, 8, 4)
    assert tuple(img[0, 0, :3]) == _rgb(COMPONENT_COLOURS[120])  # north-west
    assert tuple(img[3, 7, :3]) == _rgb(COMPONENT_COLOURS[124])  # south-east
    # two ground points and one warning-surface point: the component wins
    assert tuple(img[1, 4, :3]) == _rgb(COMPONENT_COLOURS[121])
    assert tuple(img[3, 0, :3]) == _rgb(OTHER_COLOUR)
    assert img[0, 0, 3] == 255
    # an empty pixel is transparent
    assert img[2, 2, 3] == 0
    assert fig.extent == (0.0, 0.0, 4.0, 2.0)


def test_bad_inputs():
    with pytest.raises(ValueError, match="codes"):
        render_figure(np.zeros((3, 2)), np.zeros(2))
    with pytest.raises(ValueError, match="no finite points"):
        render_figure(np.full((2, 2), np.nan), np.zeros(2))
    with pytest.raises(ValueError, match="empty extent"):
        render_figure(np.ones((2, 2)), np.zeros(2))


def test_base64_round_trip():
    fig = render_figure(np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([120, 121]), max_px=10)
    import base64

    assert RampFigure(base64.b64decode(fig.base64), fig.extent).image().tolist() \
        == fig.image().tolist()


def test_written_with_every_ramp_and_read_back(fast_dir, ramp_results, tile_maker, crs,
                                               run_meta):
    path = fast_dir / "inv.gpkg"
    with InventoryWriter(path, crs=crs, run_meta=run_meta) as w:
        w.write_tile(tile_maker("a.laz", ramp_results))
    assert validate(path)["ramp_figures"] == len(ramp_results)
    figs = read_figures(path)
    assert set(figs) == {f"a.laz/{i}" for i in range(len(ramp_results))}
    # the figure covers the crop of its ramp, in the run CRS
    for i, res in enumerate(ramp_results):
        fig = figs[f"a.laz/{i}"]
        xy = res.ramp.tile.to_crs_coords(res.ramp.xyz_m)[:, :2]
        assert np.allclose(fig.extent, (*xy.min(axis=0), *xy.max(axis=0)))
        assert max(fig.image().shape[:2]) == 320
    assert read_figure(path, "a.laz/1").png == figs["a.laz/1"].png
    import pyogrio

    table = pyogrio.read_dataframe(path, layer="ramp_figures")
    for _, row in table.iterrows():
        h, w = figs[row["ramp_id"]].image().shape[:2]
        assert (row["height_px"], row["width_px"]) == (h, w)
    assert read_figure(path, "nope") is None
    assert read_figures(path, []) == {}


def test_a_replaced_tile_keeps_one_figure_per_ramp(fast_dir, ramp_results, tile_maker, crs,
                                                   run_meta):
    path = fast_dir / "inv.gpkg"
    with InventoryWriter(path, crs=crs, run_meta=run_meta) as w:
        w.write_tile(tile_maker("a.laz", ramp_results[:2], status="failed", error="x"))
        w.write_tile(tile_maker("a.laz", ramp_results[:2]))
    assert validate(path)["ramp_figures"] == 2


def test_file_without_figures_table_reads_empty(fast_dir, ramp_results, tile_maker, crs,
                                                run_meta):
    import sqlite3

    path = fast_dir / "inv.gpkg"
    with InventoryWriter(path, crs=crs, run_meta=run_meta) as w:
        w.write_tile(tile_maker("a.laz", ramp_results[:1]))
    con = sqlite3.connect(path)
    con.execute('DROP TABLE "ramp_figures"')
    con.commit()
    con.close()
    assert read_figures(path) == {}
