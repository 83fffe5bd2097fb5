"""Reading an inventory GeoPackage back, and checking it holds the whole contract.

:func:`validate` opens a file the way QGIS would and checks every contract layer and
field of :mod:`rampgis.gis.schema` is there; :func:`read_layer` and :func:`read_ramps`
return GeoDataFrames with the contract's storage types restored (nullable integers
stay integers, instead of the floats a NULL would otherwise turn them into).
"""

from __future__ import annotations

import logging
import math
import sqlite3
from pathlib import Path

import geopandas as gpd
import pandas as pd
import pyogrio

from rampgis.errors import GeoPackageError
from rampgis.gis.schema import FIELD_KINDS, GEOMETRY_TYPES, LAYER_FIELDS, LAYERS

__all__ = ["GPKG_APPLICATION_ID", "GPKG_VERSION", "gpkg_version", "validate",
           "read_layer", "read_ramps", "finite_or_none"]

log = logging.getLogger(__name__)

#: ``PRAGMA application_id`` of a GeoPackage (``"GPKG"``) and the version written.
GPKG_APPLICATION_ID = 0x47504B47
GPKG_VERSION = 10300

_SQLITE_MAGIC = b"SQLite format 3\x00"


def finite_or_none(v) -> float | None:
    """A field value as a finite float; ``None`` for NULL, NaN, NA, infinities or text.

    >>> finite_or_none(7.5), finite_or_none(None), finite_or_none(float("nan"))
    (7.5, None, None)
    >>> finite_or_none(pd.NA), finite_or_none("x"), finite_or_none(3)
    (None, None, 3.0)
    """
    if v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def gpkg_version(path: str | Path) -> int:
    """``PRAGMA user_version`` of a GeoPackage (10300 for version 1.3).

    Raises
    ------
    GeoPackageError
        If *path* is missing, not SQLite, or its application id is not GeoPackage's.
    """
    p = Path(path)
    if not p.is_file():
        raise GeoPackageError(f"{p}: no such GeoPackage file")
    with open(p, "rb") as fh:
        head = fh.read(len(_SQLITE_MAGIC))
    if head != _SQLITE_MAGIC:
        raise GeoPackageError(f"{p}: not a GeoPackage (not an SQLite database); "
                              "the file is corrupt or of another format")
    try:
        con = sqlite3.connect(f"file:{p}?mode=ro", uri=True)
        try:
            app = con.execute("PRAGMA application_id").fetchone()[0]
            version = con.execute("PRAGMA user_version").fetchone()[0]
            if app == GPKG_APPLICATION_ID:
                con.execute("SELECT count(*) FROM gpkg_contents").fetchone()
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise GeoPackageError(f"{p}: not a GeoPackage, or a corrupt one: {exc}") from exc
    if app != GPKG_APPLICATION_ID:
        raise GeoPackageError(f"{p}: an SQLite database but not a GeoPackage "
                              f"(application_id {app:#x})")
    return int(version)


def validate(path: str | Path, layers: tuple[str, ...] = LAYERS) -> dict[str, int]:
    """Check *path* is a GeoPackage holding every contract layer and field.

    Parameters
    ----------
    path : str or Path
    layers : tuple of str
        The layers to check (default: all of :data:`~rampgis.gis.schema.LAYERS`).

    Returns
    -------
    dict of str to int
        Feature count of each checked layer.

    Raises
    ------
    GeoPackageError
        Naming the file and what is wrong: not a GeoPackage, corrupt, a layer, a field
        or a geometry type missing or different.
    """
    p = Path(path)
    gpkg_version(p)
    try:
        present = {str(name): str(gt) for name, gt in pyogrio.list_layers(p)}
    except Exception as exc:  # GDAL raises its own DataSourceError / OSError kinds
        raise GeoPackageError(f"{p}: GDAL cannot open it as a GeoPackage: {exc}") from exc
    problems = []
    counts = {}
    for layer in layers:
        if layer not in present:
            problems.append(f"layer {layer!r} missing")
            continue
        try:
            info = pyogrio.read_info(p, layer=layer)
        except Exception as exc:
            problems.append(f"layer {layer!r} unreadable: {exc}")
            continue
        fields = set(info["fields"])
        missing = [f for f in LAYER_FIELDS[layer] if f not in fields]
        if missing:
            problems.append(f"layer {layer!r} lacks field(s) {', '.join(missing)}")
        if info["geometry_type"] != GEOMETRY_TYPES[layer]:
            problems.append(f"layer {layer!r} has geometry {info['geometry_type']}, "
                            f"expected {GEOMETRY_TYPES[layer]}")
        counts[layer] = int(info["features"])
    if problems:
        raise GeoPackageError(f"{p}: not a complete rampgis inventory: "
                              + "; ".join(problems))
    return counts


def _restore_types(df: gpd.GeoDataFrame, layer: str) -> gpd.GeoDataFrame:
    for name, kind in FIELD_KINDS.get(layer, {}).items():
        if name not in df.columns:
            continue
        if kind == "int":
            df[name] = pd.array(df[name].to_numpy(dtype="float64"), dtype="Float64") \
                .astype("Int64")
        elif kind == "bool":
            df[name] = df[name].astype(bool)
    return df


def read_layer(path: str | Path, name: str, **kwargs) -> gpd.GeoDataFrame:
    """One layer of an inventory as a GeoDataFrame in the run CRS.

    Parameters
    ----------
    path : str or Path
    name : str
        Layer name (a contract layer or any other layer of the file).
    **kwargs
        Passed to :func:`pyogrio.read_dataframe` (``where``, ``bbox``, ``columns``...).

    Raises
    ------
    GeoPackageError
        If the file is not a GeoPackage or has no layer *name*.
    """
    p = Path(path)
    gpkg_version(p)
    try:
        layers = {str(n) for n, _ in pyogrio.list_layers(p)}
    except Exception as exc:
        raise GeoPackageError(f"{p}: GDAL cannot open it as a GeoPackage: {exc}") from exc
    if name not in layers:
        raise GeoPackageError(f"{p}: no layer {name!r} (has {', '.join(sorted(layers))})")
    try:
        df = pyogrio.read_dataframe(p, layer=name, **kwargs)
    except Exception as exc:
        raise GeoPackageError(f"{p}: cannot read layer {name!r}: {exc}") from exc
    return _restore_types(df, name)


def read_ramps(path: str | Path, **kwargs) -> gpd.GeoDataFrame:
    """The ``ramps`` layer of an inventory (see :func:`read_layer`)."""
    return read_layer(path, "ramps", **kwargs)
