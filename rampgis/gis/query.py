"""Selecting ramps of an inventory: by status, failed feature, QC, and by place.

:func:`select_ramps` is a pure function over the ``ramps`` GeoDataFrame; every filter
given must hold (AND), and a list inside one filter is any-of (a ramp whose status is
one of ``statuses``; one of ``features`` among its ``failed_features``, or all of them
with ``all_features=True``). Spatial filters work in the layer's CRS, on each ramp's
*anchor*: its outline's centroid, or its ``lon`` / ``lat`` projected when it has no
outline. A ramp belongs to an area when its anchor lies inside it (on the boundary
counts), so neighbouring districts split the ramps between them without sharing any.

- ``bbox_lonlat``: a WGS84 box, turned into the polygon it is in the layer CRS
  (edges densified to 1/64 of the side, so a box edge that curves in the projection
  is followed, not its chord);
- ``within``: polygons of an area layer in any CRS, reprojected to the layer's;
- ``near_lonlat`` and ``radius_m``: anchors within ``radius_m`` metres of a WGS84
  point, measured in the layer CRS (its unit converted to metres).

:func:`query_file` reads and checks the file first; :func:`write_selection` writes a
result as GeoPackage (the ``ramps`` layer and its QGIS style), GeoJSON (RFC 7946:
WGS84) or CSV (attributes plus the outline as WKT).

Examples
--------
>>> import geopandas as gpd
>>> from shapely.geometry import box
>>> ramps = gpd.GeoDataFrame(
...     {"ramp_id": ["a", "b", "c"], "status": ["compliant", "non_compliant", "review"],
...      "failed_features": ["", "A,C", ""], "qc_pass": [True, True, False],
...      "lon": [0.0, 0.001, 0.002], "lat": [0.0, 0.0, 0.0]},
...     geometry=[box(x, 0, x + 1, 1) for x in (0, 111, 222)], crs="EPSG:3857")
>>> list(select_ramps(ramps, statuses=["non_compliant", "review"]).ramp_id)
['b', 'c']
>>> list(select_ramps(ramps, features=["C"]).ramp_id)
['b']
>>> list(select_ramps(ramps, qc_pass=True, features=["A"]).ramp_id)
['b']
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Iterable, Sequence
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import pyproj
import shapely
from shapely.geometry import Point, box

from rampgis.errors import OutputError, QueryError
from rampgis.rules import FEATURES

__all__ = [
    "STATUSES",
    "OUTPUT_FORMATS",
    "parse_statuses",
    "parse_features",
    "parse_bbox",
    "parse_lonlat",
    "parse_radius_m",
    "anchors",
    "read_area",
    "select_ramps",
    "query_file",
    "output_format",
    "write_selection",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Ramp statuses of the contract.
STATUSES: tuple[str, ...] = ("compliant", "non_compliant", "review", "qc_failed")

#: Output formats of :func:`write_selection` by file suffix.
OUTPUT_FORMATS: dict[str, str] = {".gpkg": "GPKG", ".geojson": "GeoJSON", ".json": "GeoJSON",
                                  ".csv": "CSV"}

_RADIUS_UNITS_M = {"m": 1.0, "km": 1000.0, "ft": 0.3048, "mi": 1609.344, "yd": 0.9144}


def _split(text: str | Sequence[str] | None) -> list[str]:
    if text is None:
        return []
    parts = [text] if isinstance(text, str) else list(text)
    return [p.strip() for part in parts for p in str(part).split(",") if p.strip()]


def parse_statuses(text: str | Sequence[str] | None) -> list[str] | None:
    """``"non_compliant,review"`` as a list of statuses (``None`` when empty).

    >>> parse_statuses("non_compliant, review")
    ['non_compliant', 'review']
    """
    names = _split(text)
    bad = [n for n in names if n not in STATUSES]
    if bad:
        raise QueryError(f"unknown status {', '.join(map(repr, bad))}; "
                         f"choose from {', '.join(STATUSES)}")
    return names or None


def parse_features(text: str | Sequence[str] | None) -> list[str] | None:
    """``"A,c"`` as a list of feature letters of the form (``None`` when empty).

    >>> parse_features("A,c")
    ['A', 'C']
    """
    names = [n.upper() for n in _split(text)]
    bad = [n for n in names if n not in FEATURES]
    if bad:
        raise QueryError(f"unknown feature {', '.join(map(repr, bad))}; "
                         f"features are the letters {''.join(FEATURES)} of form CEM-5773ADE")
    return names or None


def _floats(text: str, n: int, what: str) -> list[float]:
    parts = _split(text)
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise QueryError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return vals


def parse_lonlat(text: str, what: str = "a point") -> tuple[float, float]:
    """``"LON,LAT"`` in WGS84 degrees.

    >>> parse_lonlat("-121.74,38.54")
    (-121.74, 38.54)
    """
    lon, lat = _floats(text, 2, f"{what} (LON,LAT)")
    if not (-180.0 <= lon <= 180.0 and -90.0 <= lat <= 90.0):
        raise QueryError(f"{what} {text!r} is not a longitude,latitude in degrees "
                         "(lon -180..180, lat -90..90; the order is LON,LAT)")
    return lon, lat


def parse_bbox(text: str) -> tuple[float, float, float, float]:
    """``"MINLON,MINLAT,MAXLON,MAXLAT"`` in WGS84 degrees.

    >>> parse_bbox("-121.75,38.54,-121.73,38.55")
    (-121.75, 38.54, -121.73, 38.55)
    """
    a, b, c, d = _floats(text, 4, "--bbox (MINLON,MINLAT,MAXLON,MAXLAT)")
    for lon, lat in ((a, b), (c, d)):
        if not (-180.0 <= lon <= 180.0 and -90.0 <= lat <= 90.0):
            raise QueryError(f"--bbox {text!r} is not in degrees (lon -180..180, "
                             "lat -90..90, order MINLON,MINLAT,MAXLON,MAXLAT)")
    if a > c or b > d:
        raise QueryError(f"--bbox {text!r}: the minimum exceeds the maximum "
                         "(order MINLON,MINLAT,MAXLON,MAXLAT)")
    return a, b, c, d


def parse_radius_m(text: str | float) -> float:
    """A radius with its unit (``500m``, ``1.5km``, ``800ft``, ``0.5mi``) in metres.

    A bare number is metres.

    >>> parse_radius_m("1.5km"), parse_radius_m("100ft"), parse_radius_m(20)
    (1500.0, 30.48, 20.0)
    """
    if isinstance(text, int | float):
        value, unit = float(text), "m"
    else:
        m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][-+]?\d+)?)\s*([a-zA-Z]*)\s*", text)
        if m is None:
            raise QueryError(f"--radius {text!r}: give a number and a unit, e.g. 500m")
        value, unit = float(m.group(1)), (m.group(2).lower() or "m")
    if unit not in _RADIUS_UNITS_M:
        raise QueryError(f"--radius {text!r}: unknown unit {unit!r}; use one of "
                         f"{', '.join(_RADIUS_UNITS_M)}")
    metres = value * _RADIUS_UNITS_M[unit]
    if not metres > 0:
        raise QueryError(f"--radius {text!r} must be positive")
    return round(metres, 9)


def _unit_m(crs: pyproj.CRS) -> float:
    if not crs.is_projected:
        raise QueryError(f"the ramps layer is in a geographic CRS ({crs.name}); spatial "
                         "filters need the projected CRS rampgis writes")
    return float(crs.axis_info[0].unit_conversion_factor)


def anchors(ramps: gpd.GeoDataFrame) -> gpd.GeoSeries:
    """The point each spatial filter tests: outline centroid, else ``lon`` / ``lat``."""
    geom = ramps.geometry
    has = geom.notna() & ~geom.is_empty
    pts = gpd.GeoSeries([None] * len(ramps), index=ramps.index, crs=ramps.crs)
    if has.any():
        pts[has] = geom[has].centroid
    need = ~has
    if need.any() and {"lon", "lat"} <= set(ramps.columns):
        ll = ramps.loc[need, ["lon", "lat"]].astype(float)
        ok = np.isfinite(ll.to_numpy()).all(axis=1)
        if ok.any():
            tr = pyproj.Transformer.from_crs("EPSG:4326", ramps.crs, always_xy=True)
            x, y = tr.transform(ll["lon"].to_numpy()[ok], ll["lat"].to_numpy()[ok])
            pts[ll.index[ok]] = [Point(a, b) for a, b in zip(x, y, strict=True)]
    return pts


def _bbox_polygon(bbox_lonlat, crs) -> shapely.Geometry:
    minlon, minlat, maxlon, maxlat = bbox_lonlat
    ring = box(minlon, minlat, maxlon, maxlat)
    side = max(maxlon - minlon, maxlat - minlat)
    if side > 0:
        ring = shapely.segmentize(ring, side / 64)
    return gpd.GeoSeries([ring], crs="EPSG:4326").to_crs(crs).iloc[0]


def read_area(path: str | Path) -> gpd.GeoDataFrame:
    """The polygons of an area file (GeoPackage, GeoJSON, shapefile...) with their CRS.

    Raises
    ------
    QueryError
        If the file cannot be read, has no CRS, or holds no polygon.
    """
    p = Path(path)
    if not p.exists():
        raise QueryError(f"--within {p}: no such file")
    try:
        area = gpd.read_file(p)
    except Exception as exc:  # GDAL's own error kinds
        raise QueryError(f"--within {p}: cannot read it as a vector layer: {exc}") from exc
    if area.crs is None:
        raise QueryError(f"--within {p}: the layer has no CRS; set one (e.g. in QGIS: "
                         "Layer > Set CRS) and save it again")
    area = area[area.geometry.notna() & area.geom_type.isin(["Polygon", "MultiPolygon"])]
    if area.empty:
        raise QueryError(f"--within {p}: no polygon in the layer")
    return area


def select_ramps(
    ramps: gpd.GeoDataFrame,
    *,
    statuses: Iterable[str] | None = None,
    features: Iterable[str] | None = None,
    all_features: bool = False,
    qc_pass: bool | None = None,
    bbox_lonlat: tuple[float, float, float, float] | None = None,
    within: gpd.GeoDataFrame | gpd.GeoSeries | shapely.Geometry | None = None,
    near_lonlat: tuple[float, float] | None = None,
    radius_m: float | None = None,
) -> gpd.GeoDataFrame:
    """The ramps passing every given filter, with all their fields, in their order.

    Parameters
    ----------
    ramps : GeoDataFrame
        The ``ramps`` layer (:func:`rampgis.gis.read.read_ramps`).
    statuses : iterable of str, optional
        Keep ramps whose ``status`` is one of these.
    features : iterable of str, optional
        Keep ramps that failed one of these features (letters of ``failed_features``).
    all_features : bool
        Require every one of *features* to have failed instead of any.
    qc_pass : bool, optional
        Keep ramps whose ``qc_pass`` is this.
    bbox_lonlat : (minlon, minlat, maxlon, maxlat), optional
    within : GeoDataFrame, GeoSeries or shapely geometry, optional
        Polygons (a shapely geometry is taken to be in the layer CRS).
    near_lonlat : (lon, lat), optional
        With *radius_m*.
    radius_m : float, optional

    Returns
    -------
    GeoDataFrame

    Raises
    ------
    QueryError
        A malformed filter (unknown status or feature, min > max, a radius without a
        point or the reverse, an empty area).
    """
    keep = pd.Series(True, index=ramps.index)
    if statuses is not None:
        st = parse_statuses(list(statuses)) or []
        keep &= ramps["status"].isin(st)
    if features is not None:
        feats = parse_features(list(features)) or []
        failed = ramps["failed_features"].fillna("").map(
            lambda s: {f.strip() for f in str(s).split(",") if f.strip()})
        test = (lambda s: set(feats) <= s) if all_features else (lambda s: bool(s & set(feats)))
        keep &= failed.map(test).astype(bool)
    if qc_pass is not None:
        keep &= ramps["qc_pass"].astype(bool) == bool(qc_pass)
    if (near_lonlat is None) != (radius_m is None):
        raise QueryError("--near and --radius go together")
    spatial = bbox_lonlat is not None or within is not None or near_lonlat is not None
    if spatial:
        if ramps.crs is None:
            raise QueryError("the ramps layer has no CRS")
        crs = pyproj.CRS.from_user_input(ramps.crs)
        unit_m = _unit_m(crs)
        pts = anchors(ramps)
        located = pts.notna()
        keep &= located
        if bbox_lonlat is not None:
            a, b, c, d = bbox_lonlat
            if a > c or b > d:
                raise QueryError(f"bbox {bbox_lonlat}: the minimum exceeds the maximum")
            poly = _bbox_polygon(bbox_lonlat, crs)
            keep &= located & pts.intersects(poly)
        if within is not None:
            area = within
            if isinstance(area, gpd.GeoDataFrame | gpd.GeoSeries):
                geoms = area.geometry if isinstance(area, gpd.GeoDataFrame) else area
                if geoms.crs is not None and crs is not None:
                    geoms = geoms.to_crs(crs)
                area = shapely.union_all(geoms.dropna().to_numpy())
            if area is None or area.is_empty:
                raise QueryError("the area to select within is empty")
            keep &= located & pts.intersects(area)
        if near_lonlat is not None:
            if not radius_m > 0:
                raise QueryError(f"radius must be positive, got {radius_m}")
            tr = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True)
            centre = Point(*tr.transform(*near_lonlat))
            dist_m = pts.distance(centre) * unit_m
            keep &= located & (dist_m <= radius_m)
    return ramps[keep.to_numpy(dtype=bool)].copy()


def query_file(path: str | Path, *, within_path: str | Path | None = None,
               **filters) -> gpd.GeoDataFrame:
    """:func:`select_ramps` on the ``ramps`` layer of the inventory at *path*.

    Parameters
    ----------
    path : str or Path
        A rampgis inventory GeoPackage.
    within_path : str or Path, optional
        An area file for the ``within`` filter (:func:`read_area`).
    **filters
        Those of :func:`select_ramps`.

    Raises
    ------
    GeoPackageError
        If *path* is not a rampgis inventory (no ``ramps`` layer with its fields).
    QueryError
        A malformed filter.
    """
    from rampgis.gis.read import read_ramps, validate

    validate(path, layers=("ramps",))
    if within_path is not None:
        filters["within"] = read_area(within_path)
    ramps = read_ramps(path)
    return select_ramps(ramps, **filters)


def _csv_frame(ramps: gpd.GeoDataFrame) -> pd.DataFrame:
    df = pd.DataFrame(ramps.drop(columns=ramps.geometry.name))
    df["wkt"] = [None if g is None else g.wkt for g in ramps.geometry]
    return df


def output_format(out: str | Path) -> str:
    """The driver :func:`write_selection` uses for *out*, by its suffix.

    >>> output_format("ramps.GeoJSON")
    'GeoJSON'

    Raises
    ------
    OutputError
        For a suffix other than ``.gpkg``, ``.geojson``, ``.json`` or ``.csv``.
    """
    out = Path(out)
    fmt = OUTPUT_FORMATS.get(out.suffix.lower())
    if fmt is None:
        raise OutputError(f"{out}: unknown output format {out.suffix!r}; use "
                          f"{', '.join(sorted(set(OUTPUT_FORMATS)))}")
    return fmt


def write_selection(ramps: gpd.GeoDataFrame, out: str | Path) -> Path:
    """Write a selection by the suffix of *out*: ``.gpkg``, ``.geojson`` or ``.csv``.

    The GeoPackage holds one ``ramps`` layer (GPKG 1.3, the layer CRS, QGIS style); the
    GeoJSON is in WGS84 as RFC 7946 requires; the CSV has every field and ``wkt``.

    Raises
    ------
    OutputError
        An unknown suffix or a file that cannot be written.
    """
    import pyogrio

    from rampgis.gis.styles import write_styles
    from rampgis.gis.write import GPKG_OPTIONS

    out = Path(out)
    fmt = output_format(out)
    if not out.parent.is_dir():
        raise OutputError(f"{out}: the folder {out.parent} does not exist")
    try:
        if fmt == "CSV":
            _csv_frame(ramps).to_csv(out, index=False)
        elif fmt == "GeoJSON":
            out.unlink(missing_ok=True)
            wgs = ramps.to_crs("EPSG:4326") if ramps.crs is not None else ramps
            pyogrio.write_dataframe(wgs, out, driver="GeoJSON", layer="ramps",
                                    promote_to_multi=False)
        else:
            out.unlink(missing_ok=True)
            pyogrio.write_dataframe(ramps, out, layer="ramps", driver="GPKG",
                                    geometry_type="Polygon", promote_to_multi=False,
                                    **GPKG_OPTIONS)
            write_styles(out, layers=("ramps",))
    except Exception as exc:  # OSError, GeoPackageError, GDAL's DataSourceError and kin
        raise OutputError(f"{out}: cannot write the selection: {exc}") from exc
    log.info("wrote %d ramps to %s", len(ramps), out)
    return out
