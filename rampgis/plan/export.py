"""Writing a field-visit plan: GeoPackage layers, GPX routes, a CSV sheet; and
:func:`plan_file`, which reads an inventory, plans and writes.

GeoPackage
----------
:func:`write_plan` writes two layers in the ramps' CRS:

* ``field_visits`` (Point at the ramp's outline centroid): the contract fields
  ``ramp_id``, ``visit_order``, ``day``, ``features_to_check`` and ``status``,
  ``dist_from_prev_m``, ``time_from_prev_min``, ``arrive_min``, ``lon``, ``lat``;
* ``field_routes`` (LineString start -> ramps -> start, one per day): ``day``,
  ``n_ramps``, ``length_m``, ``duration_min``.

A new file (GeoPackage 1.3) is built under a temporary name and renamed into place, so an
existing plan file is replaced whole. An existing file holding a ``ramps`` layer (an
inventory) is never replaced: with ``into_inventory=True`` the two layers are written
into it instead (replacing its ``field_visits`` layer, which the contract reserves for
``plan``); :func:`plan_file` does that only when the output is the input file itself.
"""

from __future__ import annotations

import csv
import logging
import os
from pathlib import Path

import pyogrio

from rampgis.errors import GeoPackageError, OutputError
from rampgis.plan.visits import PlanResult, plan_visits, ramps_text

__all__ = ["VISITS_LAYER", "ROUTES_LAYER", "CSV_FIELDS", "write_plan", "write_gpx",
           "write_csv", "plan_file"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

VISITS_LAYER = "field_visits"
ROUTES_LAYER = "field_routes"

#: Columns of the CSV sheet, in order.
CSV_FIELDS: tuple[str, ...] = ("day", "visit_order", "ramp_id", "status",
                               "features_to_check", "dist_from_prev_m",
                               "time_from_prev_min", "arrive_min", "lon", "lat", "x", "y")


def _layers(path: Path) -> set[str]:
    try:
        return {str(n) for n, _ in pyogrio.list_layers(path)}
    except Exception as exc:  # GDAL raises its own kinds
        raise GeoPackageError(f"{path}: cannot be opened as a GeoPackage: {exc}") from exc


def _write_layers(result: PlanResult, path: Path, *, new: bool) -> None:
    opts = {"layer_options": {"OVERWRITE": "YES"}} if not new else {}
    for i, (layer, frame, gtype) in enumerate(((VISITS_LAYER, result.visits, "Point"),
                                                (ROUTES_LAYER, result.routes, "LineString"))):
        kw = dict(opts)
        if new and i == 0:
            kw["dataset_options"] = {"VERSION": "1.3"}
        pyogrio.write_dataframe(frame, path, layer=layer, driver="GPKG",
                                geometry_type=gtype, promote_to_multi=False, **kw)


def write_plan(result: PlanResult, path: str | Path, *, into_inventory: bool = False) -> Path:
    """Write the ``field_visits`` and ``field_routes`` layers of *result* to *path*.

    Parameters
    ----------
    result : PlanResult
    path : str or Path
        A new GeoPackage (an existing non-inventory file there is replaced), or, with
        *into_inventory*, an existing inventory to add the layers to.
    into_inventory : bool
        Write into the existing inventory at *path* (its ``field_visits`` layer is
        replaced).

    Returns
    -------
    Path

    Raises
    ------
    OutputError
        If *path* is an inventory and *into_inventory* is false, or it cannot be written.
    GeoPackageError
        If *into_inventory* and *path* is not a GeoPackage.
    """
    from rampgis.gis.read import gpkg_version

    path = Path(path)
    if into_inventory:
        gpkg_version(path)
        if "ramps" not in _layers(path):
            raise GeoPackageError(f"{path}: no 'ramps' layer; not a rampgis inventory")
        try:
            _write_layers(result, path, new=False)
        except Exception as exc:
            raise OutputError(f"{path}: cannot write the plan layers: {exc}") from exc
        log.info("%s: %s and %s written into the inventory", path, VISITS_LAYER,
                 ROUTES_LAYER)
        return path
    if path.exists():
        if path.is_dir():
            raise OutputError(f"{path}: is a folder; give a .gpkg file for the plan")
        try:
            is_inventory = "ramps" in _layers(path)
        except GeoPackageError:
            is_inventory = False
        if is_inventory:
            raise OutputError(f"{path}: is a rampgis inventory (has a 'ramps' layer); write "
                              "the plan to a new file, or to the input inventory itself")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{path.parent}: cannot create the folder: {exc}") from exc
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.gpkg")
    try:
        tmp.unlink(missing_ok=True)
        _write_layers(result, tmp, new=True)
        os.replace(tmp, path)
    except Exception as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write the plan: {exc}") from exc
    log.info("%s: %d visits in %d days", path, result.n_visits, result.n_days)
    return path


def write_gpx(result: PlanResult, path: str | Path) -> Path:
    """Write *result* as GPX 1.1: a waypoint per ramp and a route ``"Day N"`` per day.

    Each waypoint is named by its ``ramp_id``, its description is the features to check
    (``"A,C,K"``; ``"-"`` when none) and its comment says day, stop and status. Each
    route runs from the start through the day's ramps back to the start (route points
    ``Start``, ramp ids, ``Start``).
    """
    import gpxpy.gpx

    from rampgis import __version__

    path = Path(path)
    gpx = gpxpy.gpx.GPX()
    gpx.creator = f"rampgis {__version__}"
    gpx.name = "rampgis field visits"
    slon, slat = result.start_lonlat
    by_day = {int(d): g for d, g in result.visits.groupby("day", sort=True)}
    for v in result.visits.itertuples():
        gpx.waypoints.append(gpxpy.gpx.GPXWaypoint(
            latitude=float(v.lat), longitude=float(v.lon), name=str(v.ramp_id),
            description=str(v.features_to_check) or "-",
            comment=f"day {v.day}, stop {v.visit_order}, {v.status}",
            symbol="Flag", type=str(v.status)))
    for r in result.routes.itertuples():
        rte = gpxpy.gpx.GPXRoute(
            name=f"Day {r.day}",
            description=(f"{ramps_text(r.n_ramps)}, {r.length_m / 1000:.1f} km, "
                         f"{r.duration_min / 60:.1f} h"),
            number=int(r.day))
        rte.points.append(gpxpy.gpx.GPXRoutePoint(latitude=slat, longitude=slon,
                                                  name="Start"))
        for v in by_day[int(r.day)].sort_values("visit_order").itertuples():
            rte.points.append(gpxpy.gpx.GPXRoutePoint(
                latitude=float(v.lat), longitude=float(v.lon), name=str(v.ramp_id),
                description=str(v.features_to_check) or "-"))
        rte.points.append(gpxpy.gpx.GPXRoutePoint(latitude=slat, longitude=slon,
                                                  name="Start"))
        gpx.routes.append(rte)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(gpx.to_xml(version="1.1"), encoding="utf-8")
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the GPX file: {exc}") from exc
    return path


def write_csv(result: PlanResult, path: str | Path) -> Path:
    """Write one row per visit (:data:`CSV_FIELDS`; ``x``, ``y`` in the ramps' CRS)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=list(CSV_FIELDS))
            w.writeheader()
            for v in result.visits.itertuples():
                row = {k: getattr(v, k) for k in CSV_FIELDS if k not in ("x", "y")}
                row["x"] = round(float(v.geometry.x), 3)
                row["y"] = round(float(v.geometry.y), 3)
                w.writerow(row)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the CSV file: {exc}") from exc
    return path


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def plan_file(gpkg: str | Path, start_lonlat, out: str | Path | None = None, *,
              gpx: str | Path | None = None, csv_path: str | Path | None = None,
              **kwargs) -> PlanResult:
    """Read the ramps of an inventory, plan the visits and write what is asked.

    Parameters
    ----------
    gpkg : str or Path
        A rampgis inventory (checked with :func:`rampgis.gis.read.validate`, layer
        ``ramps``).
    start_lonlat
        ``(lon, lat)`` or ``"LON,LAT"``.
    out : str or Path, optional
        The plan GeoPackage (:func:`write_plan`); the input path itself writes the plan
        layers into the inventory.
    gpx, csv_path : str or Path, optional
        GPX (:func:`write_gpx`) and CSV (:func:`write_csv`) files.
    **kwargs
        Passed to :func:`~rampgis.plan.visits.plan_visits`.

    Returns
    -------
    PlanResult
    """
    from rampgis.gis.read import read_ramps, validate

    gpkg = Path(gpkg)
    validate(gpkg, layers=("ramps",))
    ramps = read_ramps(gpkg)
    result = plan_visits(ramps, start_lonlat, **kwargs)
    if out is not None:
        write_plan(result, out, into_inventory=_same_file(Path(out), gpkg))
    if gpx is not None:
        write_gpx(result, gpx)
    if csv_path is not None:
        write_csv(result, csv_path)
    return result
