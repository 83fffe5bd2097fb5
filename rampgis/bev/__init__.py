"""Georeferenced top-down (BEV) rasters of street-level points.

:mod:`~rampgis.bev.grid` (pixel <-> map), :mod:`~rampgis.bev.ground` (local ground and
the street-level band), :mod:`~rampgis.bev.bins` (per-pixel sums),
:mod:`~rampgis.bev.render` (uint8 bands),
:mod:`~rampgis.bev.patches` (overlapping patches streamed from LAS files),
:mod:`~rampgis.bev.onepass` (a tile's whole patch lattice from one read of the file),
:mod:`~rampgis.bev.geotiff` (GeoTIFF I/O) and :mod:`~rampgis.bev.rasterize` (many tiles
to patch files plus an index).
"""

from rampgis.bev.geotiff import read_geotiff, write_geotiff
from rampgis.bev.grid import RasterGrid, accumulate
from rampgis.bev.ground import GroundAccumulator, GroundModel, estimate_ground, street_level_mask
from rampgis.bev.onepass import LatticeRender, render_lattice
from rampgis.bev.patches import PatchLayout, iter_patches, patch_layout
from rampgis.bev.rasterize import RasterizeReport, rasterize_tiles
from rampgis.bev.render import (
    BANDS,
    BevImage,
    intensity_scale,
    render_points,
    render_tile,
    tile_grid,
)

__all__ = [
    "RasterGrid",
    "accumulate",
    "GroundModel",
    "GroundAccumulator",
    "estimate_ground",
    "street_level_mask",
    "BANDS",
    "BevImage",
    "intensity_scale",
    "render_points",
    "render_tile",
    "tile_grid",
    "PatchLayout",
    "patch_layout",
    "iter_patches",
    "LatticeRender",
    "render_lattice",
    "write_geotiff",
    "read_geotiff",
    "RasterizeReport",
    "rasterize_tiles",
]
