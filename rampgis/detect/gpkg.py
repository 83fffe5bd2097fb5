"""Writing and reading the ``detections`` GeoPackage layer (GPKG 1.3, tile CRS)."""

from __future__ import annotations

import logging
import os
from pathlib import Path

from rampgis.errors import OutputError

__all__ = ["DETECTIONS_LAYER", "read_detections", "write_detections"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

DETECTIONS_LAYER = "detections"


def write_detections(gdf, path: str | os.PathLike, *, append: bool = False) -> Path:
    """Write detections to the ``detections`` layer of a GeoPackage 1.3.

    Parameters
    ----------
    gdf
        Frame with ``det_id``, ``source``, ``score``, ``ramp_id`` and Polygon geometry
        (:func:`rampgis.detect.detect_tile`); an empty frame writes an empty layer.
    path
        The ``.gpkg`` (created if missing; other layers are kept).
    append
        Add to an existing ``detections`` layer instead of replacing it.

    Raises
    ------
    OutputError
        If a contract column is missing or GDAL cannot write the file.
    """
    import pyogrio

    from rampgis.detect.infer import DETECTION_COLUMNS

    path = Path(path)
    missing = [c for c in DETECTION_COLUMNS if c not in gdf.columns]
    if missing:
        raise OutputError(f"{path}: detections lack the column(s) {', '.join(missing)}")
    frame = gdf[[*DETECTION_COLUMNS, gdf.geometry.name]].copy()
    frame["ramp_id"] = frame["ramp_id"].astype(object)
    frame["score"] = frame["score"].astype("float64")
    try:
        pyogrio.write_dataframe(
            frame,
            path,
            layer=DETECTIONS_LAYER,
            driver="GPKG",
            geometry_type="Polygon",
            append=append and path.exists(),
            VERSION="1.3",
        )
    except Exception as exc:  # pyogrio/GDAL raise their own error types
        raise OutputError(f"{path}: cannot write the detections layer ({exc})") from exc
    log.info("%s: wrote %d detection(s)", path, len(frame))
    return path


def read_detections(path: str | os.PathLike):
    """The ``detections`` layer of a GeoPackage as a GeoDataFrame."""
    import geopandas as gpd

    return gpd.read_file(path, layer=DETECTIONS_LAYER, engine="pyogrio")
