"""The rows one tile contributes to each contract layer, as GeoDataFrames.

Everything here is a pure function of a :class:`~rampgis.gis.schema.TileResult` (and
the time stamp and CRS given): the ramp fields come from each ramp's JSON record
(:func:`rampgis.measure.record.build_record`), whose coordinates are already in the run
CRS. Frames always carry every field of the layer, in contract order, with a fixed
storage type (:data:`~rampgis.gis.schema.FIELD_KINDS`), so a frame of only NULLs appends
to the same columns as any other.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence

import geopandas as gpd
import numpy as np
import pandas as pd
import pyproj
from shapely.geometry import LineString, Point, Polygon

from rampgis.gis.read import finite_or_none
from rampgis.gis.schema import (
    ATTRIBUTE_LAYERS,
    FIELD_KINDS,
    LAYER_FIELDS,
    PASS_FIELDS,
    VALUE_FIELDS,
    RampRow,
    TileResult,
)
from rampgis.measure.result import unit_of

__all__ = [
    "OUTLINE_ORDER",
    "UNIT_NAMES",
    "frame",
    "outline_polygon",
    "ramp_fields",
    "tile_frames",
]

log = logging.getLogger(__name__)

#: Corner order of the ``ramps`` outline; a missing flare corner (P5, P6) is left out.
OUTLINE_ORDER: tuple[str, ...] = ("P5", "P4", "P3", "P6", "P2", "P1")

#: ``measure_lines.unit`` for :func:`rampgis.measure.result.unit_of`.
UNIT_NAMES: dict[str, str] = {"pct": "percent", "in": "inch"}


def _float(v) -> float:
    """*v* as a float, ``NaN`` for ``None`` or a non-finite value (written as NULL)."""
    f = finite_or_none(v)
    return math.nan if f is None else f


def _flag(v) -> int | None:
    return None if v is None else int(bool(v))


def _column(values: list, kind: str) -> pd.Series:
    if kind == "float":
        return pd.Series([_float(v) for v in values], dtype="float64")
    if kind == "int":
        return pd.Series([None if v is None else int(v) for v in values], dtype="Int64")
    if kind == "bool":
        return pd.Series([bool(v) for v in values], dtype="bool")
    return pd.Series([None if v is None else str(v) for v in values], dtype=object)


def frame(layer: str, rows: Sequence[Mapping], geoms: Sequence, crs) -> gpd.GeoDataFrame:
    """A GeoDataFrame of *layer* with every contract field, typed, from *rows*.

    Parameters
    ----------
    layer : str
        A layer of :data:`~rampgis.gis.schema.LAYERS`.
    rows : sequence of mapping
        Field values; a field a row lacks is NULL.
    geoms : sequence of shapely geometries or None
        One per row (ignored for the attribute tables of
        :data:`~rampgis.gis.schema.ATTRIBUTE_LAYERS`, which give a plain DataFrame).
    crs
        The run CRS.
    """
    kinds = FIELD_KINDS[layer]
    data = {name: _column([r.get(name) for r in rows], kinds[name])
            for name in LAYER_FIELDS[layer]}
    if layer in ATTRIBUTE_LAYERS:
        return pd.DataFrame(data)
    return gpd.GeoDataFrame(data, geometry=gpd.GeoSeries(list(geoms), crs=crs),
                            crs=crs)


def _corner_xyz(corners: Mapping, name: str) -> tuple[float, float, float] | None:
    c = corners.get(name)
    if c is None or len(c) < 3 or any(v is None for v in c[:3]):
        return None
    xyz = tuple(float(v) for v in c[:3])
    return xyz if all(math.isfinite(v) for v in xyz) else None


def outline_polygon(corners: Mapping) -> Polygon | None:
    """The ramp outline P5-P4-P3-P6-P2-P1 (2-D) from the record's corners.

    A missing flare corner is left out (P4-P3-P2-P1 without either); ``None`` when one
    of P1-P4 is missing.

    >>> c = {"P1": [0, 2, 0], "P2": [1, 2, 0], "P3": [1, 0, 0], "P4": [0, 0, 0],
    ...      "P5": [-1, 0, 0], "P6": None}
    >>> outline_polygon(c).wkt
    'POLYGON ((-1 0, 0 0, 1 0, 1 2, 0 2, -1 0))'
    """
    pts = {n: _corner_xyz(corners, n) for n in OUTLINE_ORDER}
    if any(pts[n] is None for n in ("P1", "P2", "P3", "P4")):
        return None
    ring = [pts[n][:2] for n in OUTLINE_ORDER if pts[n] is not None]
    return Polygon(ring)


def _standard_errors(row: RampRow) -> dict[str, float | None]:
    """Standard errors of the values where the measurement gives them."""
    rec = row.result.record
    se = rec.get("standard_errors") or getattr(row.result.measurements, "standard_errors",
                                               None) or {}
    return {f"{k}_se": se.get(k) for k in VALUE_FIELDS}


def ramp_fields(row: RampRow, lonlat: tuple[float, float] | None,
                processed_at: str) -> dict:
    """The ``ramps`` fields of one ramp (without geometry)."""
    rec = row.result.record
    qc = rec.get("qc") or {}
    values = rec.get("measurements") or {}
    passes = rec.get("pass") or {}
    out = {
        "ramp_id": row.ramp_id,
        "source": row.source,
        "detection_score": row.detection_score,
        "status": rec.get("status"),
        "qc_pass": bool(qc.get("passed", False)),
        "qc_reasons": "; ".join(qc.get("reasons") or []),
        "density_pts_m2": qc.get("density_pts_m2"),
        "failed_features": ",".join(rec.get("failed_features") or []),
        "rules": rec.get("rules"),
        "rampgis_version": rec.get("rampgis_version"),
        "processed_at": processed_at,
        "lon": None if lonlat is None else lonlat[0],
        "lat": None if lonlat is None else lonlat[1],
    }
    out |= {k: values.get(k) for k in VALUE_FIELDS}
    out |= _standard_errors(row)
    out |= {p: _flag(passes.get(p[0])) for p in PASS_FIELDS}
    return out


def _anchor(poly: Polygon | None, corners: Mapping) -> tuple[float, float] | None:
    """Map point of a ramp for lon / lat: the outline centroid, else the corners' mean."""
    if poly is not None and not poly.is_empty and poly.area > 0:
        c = poly.centroid
        return float(c.x), float(c.y)
    pts = [p for p in (_corner_xyz(corners, n) for n in OUTLINE_ORDER) if p is not None]
    if not pts:
        return None
    xy = np.asarray(pts)[:, :2].mean(axis=0)
    return float(xy[0]), float(xy[1])


def _line_rows(row: RampRow) -> tuple[list[dict], list[LineString]]:
    rec = row.result.record
    values = rec.get("measurements") or {}
    passes = rec.get("pass") or {}
    rows, geoms = [], []
    for name, ends in sorted((rec.get("lines") or {}).items()):
        try:
            pts = [tuple(float(v) for v in p[:3]) for p in ends]
        except (TypeError, ValueError):
            log.debug("%s: line %s has missing coordinates, not written", row.ramp_id, name)
            continue
        if len(pts) < 2 or not all(math.isfinite(v) for p in pts for v in p):
            continue
        rows.append({"ramp_id": row.ramp_id, "feature": name, "value": values.get(name),
                     "unit": UNIT_NAMES[unit_of(name)], "pass": _flag(passes.get(name[0])),
                     "source": row.source})
        geoms.append(LineString(pts))
    return rows, geoms


def _figure_row(row: RampRow) -> dict | None:
    """The ``ramp_figures`` row of one ramp: its given figure, else one drawn from its crop."""
    from rampgis.gis.figures import figure_of_result

    fig = row.figure
    if fig is None:
        try:
            fig = figure_of_result(row.result)
        except (ValueError, AttributeError) as exc:
            log.debug("%s: no figure (%s)", row.ramp_id, exc)
            return None
    if fig is None:
        return None
    img_h, img_w = fig.shape_px
    xmin, ymin, xmax, ymax = fig.extent
    return {"ramp_id": row.ramp_id, "source": row.source, "xmin": xmin, "ymin": ymin,
            "xmax": xmax, "ymax": ymax, "width_px": img_w, "height_px": img_h,
            "png_base64": fig.base64}


def tile_frames(result: TileResult, crs, to_lonlat: pyproj.Transformer,
                processed_at: str) -> dict[str, gpd.GeoDataFrame]:
    """The rows of one tile for every layer it writes, keyed by layer name.

    Parameters
    ----------
    result : TileResult
    crs
        The run CRS (geometries are taken as already in it).
    to_lonlat : pyproj.Transformer
        Run CRS to WGS84 longitude / latitude (``always_xy``).
    processed_at : str
        ISO 8601 UTC time stamp written on every ramp.
    """
    ramps, ramp_geoms = [], []
    corners, corner_geoms = [], []
    lines, line_geoms = [], []
    figures = []
    for row in result.ramps:
        fig_row = _figure_row(row)
        if fig_row is not None:
            figures.append(fig_row)
        rec_corners = row.result.record.get("corners") or {}
        poly = outline_polygon(rec_corners)
        anchor = _anchor(poly, rec_corners)
        lonlat = None
        if anchor is not None:
            lon, lat = to_lonlat.transform(*anchor)
            lonlat = (lon, lat) if math.isfinite(lon) and math.isfinite(lat) else None
        ramps.append(ramp_fields(row, lonlat, processed_at))
        ramp_geoms.append(poly)
        for name in sorted(rec_corners):
            xyz = _corner_xyz(rec_corners, name)
            if xyz is not None:
                corners.append({"ramp_id": row.ramp_id, "name": name, "source": row.source})
                corner_geoms.append(Point(xyz))
        r, g = _line_rows(row)
        lines += r
        line_geoms += g
    by_det = {row.det_id: row.ramp_id for row in result.ramps if row.det_id is not None}
    dets = [{"det_id": d.get("det_id"), "source": result.source, "score": d.get("score"),
             "ramp_id": d.get("ramp_id") or by_det.get(d.get("det_id"))}
            for d in result.detections]
    tile = {"source": result.source, "n_points": int(result.n_points),
            "status": result.status, "error": result.error,
            "elapsed_s": result.elapsed_s}
    return {
        "ramps": frame("ramps", ramps, ramp_geoms, crs),
        "corners": frame("corners", corners, corner_geoms, crs),
        "measure_lines": frame("measure_lines", lines, line_geoms, crs),
        "detections": frame("detections", dets,
                            [d.get("geometry") for d in result.detections], crs),
        "ramp_figures": frame("ramp_figures", figures, [], crs),
        "tiles": frame("tiles", [tile], [result.footprint], crs),
    }
