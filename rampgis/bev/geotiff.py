"""GeoTIFF files of :class:`~rampgis.bev.render.BevImage` (rasterio).

A written patch opens in QGIS/GDAL with its CRS, transform, one named band per BEV band,
nodata 0 (no point) and the normalisation as tags: every ``meta`` key as a readable tag,
plus ``RAMPGIS_META`` (the whole ``meta`` as JSON) and ``RAMPGIS_SOURCE`` so
:func:`read_geotiff` restores the image exactly.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyproj
import rasterio
from affine import Affine
from rasterio.crs import CRS as RioCRS
from rasterio.errors import RasterioError

from rampgis.bev.grid import RasterGrid
from rampgis.bev.render import BevImage
from rampgis.errors import OutputError, RampgisIOError

__all__ = ["write_geotiff", "read_geotiff"]

_META_TAG = "RAMPGIS_META"
_SOURCE_TAG = "RAMPGIS_SOURCE"


def _horizontal(crs: pyproj.CRS | None) -> RioCRS | None:
    """The horizontal part of *crs* for GeoTIFF keys (a compound CRS keeps its 2-D part)."""
    if crs is None:
        return None
    if crs.is_compound:
        crs = next((c for c in crs.sub_crs_list if not c.is_vertical), crs)
    return RioCRS.from_wkt(crs.to_wkt())


def write_geotiff(img: BevImage, path: str | os.PathLike) -> Path:
    """Write *img* as a tiled, DEFLATE-compressed GeoTIFF; returns the path.

    Raises
    ------
    OutputError
        If the folder is missing or the file cannot be written.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise OutputError(f"{path}: folder {path.parent} does not exist; create it first")
    c, h, w = img.bands.shape
    profile = {
        "driver": "GTiff",
        "width": w,
        "height": h,
        "count": c,
        "dtype": "uint8",
        "crs": _horizontal(img.grid.crs),
        "transform": img.grid.transform,
        "nodata": 0,
        "compress": "deflate",
        "predictor": 2,
        "tiled": w >= 256 and h >= 256,
    }
    if profile["tiled"]:
        profile.update(blockxsize=256, blockysize=256)
    tags = {k: json.dumps(v) if not isinstance(v, str) else v for k, v in img.meta.items()}
    tags[_META_TAG] = json.dumps(img.meta)
    tags[_SOURCE_TAG] = img.source
    try:
        with rasterio.open(path, "w", **profile) as dst:
            dst.write(img.bands)
            for i, name in enumerate(img.band_names, start=1):
                dst.set_band_description(i, name)
            dst.update_tags(**tags)
    except (RasterioError, OSError) as exc:
        raise OutputError(f"{path}: cannot write the GeoTIFF ({exc})") from exc
    return path


def read_geotiff(path: str | os.PathLike) -> BevImage:
    """Read a GeoTIFF written by :func:`write_geotiff` (or any uint8 north-up raster).

    Bands without a description are named ``band1``, ``band2``, ...; a file without
    rampgis tags gets an empty ``meta``.

    Raises
    ------
    RampgisIOError
        If the file is missing or not a readable raster.
    """
    path = Path(path)
    try:
        with rasterio.open(path) as src:
            bands = src.read()
            names = tuple(d or f"band{i}" for i, d in enumerate(src.descriptions, start=1))
            tags = src.tags()
            crs = None if src.crs is None else pyproj.CRS.from_wkt(src.crs.to_wkt())
            transform = Affine(*src.transform[:6])
    except (RasterioError, OSError) as exc:
        raise RampgisIOError(f"{path}: not a readable GeoTIFF ({exc})") from exc
    if bands.dtype != np.uint8:
        raise RampgisIOError(f"{path}: BEV rasters are uint8, this one is {bands.dtype}")
    grid = RasterGrid(transform, bands.shape[1], bands.shape[2], crs)
    meta = json.loads(tags[_META_TAG]) if _META_TAG in tags else {}
    return BevImage(bands, names, grid, tags.get(_SOURCE_TAG, str(path)), meta)
