"""What the web map needs of an inventory, as plain JSON-ready data (WGS84).

:func:`map_data` reads an inventory GeoPackage (and optionally a field-visit plan) and
returns a :class:`MapData`: ``data`` is everything the page draws (ramps with their
values, standard errors and pass flags, the rule sets' limits, tile footprints, visit
routes, legend colours) and ``figures`` the ramps' top-down figures, kept apart so the
page can parse them only when a popup needs one.

Ramps are compact: the values, standard errors and pass flags are arrays in the order
of ``data["subfeatures"]`` and ``data["features"]`` (``None`` where not measured), so a
5 000-ramp inventory stays a few megabytes.

Examples
--------
>>> from rampgis.webmap.data import status_colour_hex
>>> status_colour_hex("compliant")
'#33a02c'
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from urllib.parse import quote

import numpy as np
import pyogrio

from rampgis.errors import GeoPackageError, RuleSetError
from rampgis.gis.read import finite_or_none

__all__ = ["MapData", "map_data", "ramp_features", "tile_features", "visit_features",
           "rules_payload", "figure_payload", "report_href", "status_colour_hex",
           "VISITS_LAYER", "ROUTES_LAYER", "VISIT_FIELDS", "ROUTE_FIELDS", "DAY_COLOURS",
           "COORD_DECIMALS"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: The plan layers of ``rampgis plan`` and the fields the map reads from them.
VISITS_LAYER = "field_visits"
ROUTES_LAYER = "field_routes"
VISIT_FIELDS: tuple[str, ...] = ("ramp_id", "visit_order", "day", "features_to_check")
ROUTE_FIELDS: tuple[str, ...] = ("day", "n_ramps", "length_m", "duration_min")

#: Colours of the field-visit days (cycled), distinct from the status colours.
DAY_COLOURS: tuple[str, ...] = ("#1f78b4", "#6a3d9a", "#b15928", "#e7298a", "#1b9e77",
                                "#386cb0", "#a6761d", "#666666", "#d95f02", "#7570b3")

#: Decimal places of WGS84 coordinates (1e-7 degrees is about 1 cm).
COORD_DECIMALS = 7

_STATUS_LABELS = {"compliant": "compliant", "non_compliant": "non-compliant",
                  "review": "review", "qc_failed": "QC failed"}


def status_colour_hex(status: str) -> str:
    """The ``#rrggbb`` colour of a ramp status (the QGIS style's, grey when unknown)."""
    from rampgis.gis.styles import STATUS_COLORS

    rgb = STATUS_COLORS.get(status, (150, 150, 150))
    return "#{:02x}{:02x}{:02x}".format(*rgb)


@dataclass
class MapData:
    """What :func:`map_data` returns.

    Attributes
    ----------
    data : dict
        JSON-ready: ``meta``, ``statuses``, ``features``, ``subfeatures``, ``rules``,
        ``ramps`` / ``tiles`` / ``visits`` / ``routes`` (GeoJSON FeatureCollections in
        WGS84), ``days`` and ``bounds`` (``[[south, west], [north, east]]``).
    figures : dict
        ``ramp_id -> {"png": base64 text, "bounds": [[s, w], [n, e]]}``; empty without
        figures.
    """

    data: dict
    figures: dict = field(default_factory=dict)


def _num(v) -> float | int | None:
    """A JSON number, or ``None`` for NULL / NaN / NA."""
    f = finite_or_none(v)
    if f is None:
        return None
    return int(f) if isinstance(v, (int, np.integer)) and not isinstance(v, bool) else f


def _str(v) -> str:
    if v is None or (isinstance(v, float) and v != v):
        return ""
    try:
        import pandas as pd

        if v is pd.NA:
            return ""
    except ImportError:  # pragma: no cover
        pass
    return str(v)


def _round_coords(obj):
    if isinstance(obj, (list, tuple)):
        if obj and isinstance(obj[0], (int, float)):
            return [round(float(c), COORD_DECIMALS) for c in obj[:2]]
        return [_round_coords(o) for o in obj]
    return obj


def _geometry(geom) -> dict | None:
    """GeoJSON geometry with rounded 2-D coordinates (``None`` when empty)."""
    from shapely.geometry import mapping

    if geom is None or geom.is_empty:
        return None
    g = mapping(geom)
    return {"type": g["type"], "coordinates": _round_coords(g["coordinates"])}


def _to_wgs84(gdf):
    if gdf.crs is None:
        from rampgis.errors import CRSError

        raise CRSError("a layer has no CRS; cannot place it on a web map")
    return gdf.to_crs(4326) if not gdf.crs.equals("EPSG:4326") else gdf


def report_href(ramp_id: str, reports_dir: Path | None, html_dir: Path) -> str | None:
    """Relative URL of ``reports_dir/<ramp_id>.pdf`` from *html_dir*, when the file exists."""
    if reports_dir is None:
        return None
    pdf = Path(reports_dir) / f"{ramp_id}.pdf"
    if not pdf.is_file():
        return None
    rel = os.path.relpath(pdf.resolve(), Path(html_dir).resolve())
    return quote(Path(rel).as_posix())


def _split_list(text: str, sep: str) -> list[str]:
    return [p.strip() for p in text.split(sep) if p.strip()]


def ramp_features(ramps, *, reports_dir: Path | None = None, html_dir: Path = Path("."),
                  figure_ids: Iterable[str] = ()) -> dict:
    """The ``ramps`` GeoDataFrame as a GeoJSON FeatureCollection in WGS84.

    Each feature's properties: ``id``, ``status``, ``failed`` (letters), ``qc``
    (bool), ``reasons`` (QC and other reasons), ``rules``, ``v`` / ``se`` (arrays over
    :data:`~rampgis.rules.SUBFEATURES`), ``pass`` (1 / 0 / ``None`` over
    :data:`~rampgis.rules.FEATURES`), ``lon``, ``lat``, ``source``, ``score``,
    ``density``, ``processed``, ``version``, ``report`` (a relative URL or ``None``) and
    ``fig`` (whether a figure exists). A ramp without an outline is a Point at its
    ``lon`` / ``lat`` so that every ramp is drawn.
    """
    from rampgis.rules import FEATURES, SUBFEATURES

    figs = set(figure_ids)
    wgs = _to_wgs84(ramps)
    cols = set(wgs.columns)
    feats = []
    for _, row in wgs.iterrows():
        rid = _str(row.get("ramp_id"))
        geom = _geometry(row.geometry)
        lon, lat = _num(row.get("lon")), _num(row.get("lat"))
        if geom is None and lon is not None and lat is not None:
            geom = {"type": "Point", "coordinates": [round(lon, COORD_DECIMALS),
                                                     round(lat, COORD_DECIMALS)]}
        if geom is None:
            log.warning("ramp %s has neither an outline nor lon/lat; not drawn", rid)
        props = {
            "id": rid,
            "status": _str(row.get("status")),
            "failed": _split_list(_str(row.get("failed_features")), ","),
            "qc": bool(row.get("qc_pass")) if row.get("qc_pass") is not None else None,
            "reasons": _split_list(_str(row.get("qc_reasons")), ";"),
            "rules": _str(row.get("rules")),
            "v": [_num(row[k]) if k in cols else None for k in SUBFEATURES],
            "se": [_num(row[f"{k}_se"]) if f"{k}_se" in cols else None for k in SUBFEATURES],
            "pass": [_num(row[f"{f}_pass"]) if f"{f}_pass" in cols else None
                     for f in FEATURES],
            "lon": lon, "lat": lat,
            "source": _str(row.get("source")),
            "score": _num(row.get("detection_score")),
            "density": _num(row.get("density_pts_m2")),
            "processed": _str(row.get("processed_at")),
            "version": _str(row.get("rampgis_version")),
            "report": report_href(rid, reports_dir, html_dir),
            "fig": rid in figs,
        }
        feats.append({"type": "Feature", "geometry": geom, "properties": props})
    return {"type": "FeatureCollection", "features": feats}


def tile_features(tiles) -> dict:
    """The ``tiles`` footprints (``source``, ``status``, ``n_points``) in WGS84."""
    wgs = _to_wgs84(tiles)
    feats = []
    for _, row in wgs.iterrows():
        geom = _geometry(row.geometry)
        if geom is None:
            continue
        feats.append({"type": "Feature", "geometry": geom, "properties": {
            "source": _str(row.get("source")), "status": _str(row.get("status")),
            "n_points": _num(row.get("n_points")), "error": _str(row.get("error"))}})
    return {"type": "FeatureCollection", "features": feats}


def _check_plan(path: Path) -> None:
    from rampgis.gis.read import gpkg_version

    gpkg_version(path)
    try:
        layers = {str(n): str(t) for n, t in pyogrio.list_layers(path)}
    except Exception as exc:  # GDAL raises its own kinds
        raise GeoPackageError(f"{path}: GDAL cannot open it as a GeoPackage: {exc}") from exc
    problems = []
    for layer, need, gtype in ((VISITS_LAYER, VISIT_FIELDS, "Point"),
                               (ROUTES_LAYER, ROUTE_FIELDS, "LineString")):
        if layer not in layers:
            problems.append(f"layer {layer!r} missing")
            continue
        info = pyogrio.read_info(path, layer=layer)
        missing = [f for f in need if f not in set(info["fields"])]
        if missing:
            problems.append(f"layer {layer!r} lacks field(s) {', '.join(missing)}")
        if not str(info["geometry_type"]).startswith(gtype):
            problems.append(f"layer {layer!r} has geometry {info['geometry_type']}, "
                            f"expected {gtype}")
    if problems:
        raise GeoPackageError(f"{path}: not a field-visit plan of rampgis plan: "
                              + "; ".join(problems) + " (write one with rampgis plan)")


def visit_features(path: str | Path) -> tuple[dict, dict, list[dict]]:
    """The plan at *path*: visits and routes (FeatureCollections in WGS84) and the days.

    Returns
    -------
    visits, routes : dict
        ``field_visits`` points (``ramp_id``, ``order``, ``day``, ``check``) and
        ``field_routes`` lines (``day``, ``n_ramps``, ``length_m``, ``duration_min``).
    days : list of dict
        ``{"day", "colour", "n_ramps", "length_m", "duration_min"}`` in day order.

    Raises
    ------
    GeoPackageError
        If *path* is not a GeoPackage or lacks the plan layers or fields.
    """
    from rampgis.gis.read import read_layer

    p = Path(path)
    _check_plan(p)
    visits = _to_wgs84(read_layer(p, VISITS_LAYER)) if pyogrio.read_info(
        p, layer=VISITS_LAYER)["features"] else None
    routes = _to_wgs84(read_layer(p, ROUTES_LAYER)) if pyogrio.read_info(
        p, layer=ROUTES_LAYER)["features"] else None
    vfeats, rfeats, days = [], [], {}
    for frame, out, is_route in ((routes, rfeats, True), (visits, vfeats, False)):
        if frame is None:
            continue
        for _, row in frame.iterrows():
            geom = _geometry(row.geometry)
            day = _num(row.get("day"))
            day = int(day) if day is not None else 0
            if geom is None:
                continue
            if is_route:
                props = {"day": day, "n_ramps": _num(row.get("n_ramps")),
                         "length_m": _num(row.get("length_m")),
                         "duration_min": _num(row.get("duration_min"))}
                days.setdefault(day, dict(props))
            else:
                order = _num(row.get("visit_order"))
                props = {"ramp_id": _str(row.get("ramp_id")), "day": day,
                         "order": int(order) if order is not None else None,
                         "check": _str(row.get("features_to_check"))}
                days.setdefault(day, {"day": day, "n_ramps": None, "length_m": None,
                                      "duration_min": None})
            out.append({"type": "Feature", "geometry": geom, "properties": props})
    vfeats.sort(key=lambda f: (f["properties"]["day"], f["properties"]["order"] or 0))
    day_list = []
    for i, d in enumerate(sorted(days)):
        entry = dict(days[d])
        entry["colour"] = DAY_COLOURS[i % len(DAY_COLOURS)]
        day_list.append(entry)
    return ({"type": "FeatureCollection", "features": vfeats},
            {"type": "FeatureCollection", "features": rfeats}, day_list)


def rules_payload(names: Iterable[str], override: str | None = None) -> dict[str, dict]:
    """Limits of each rule set named by the ramps (or of *override* for all of them).

    Returns ``name -> {"name", "title", "tolerance_pct", "features": {letter: {"kind":
    "max"|"min", "limit", "unit", "description", "optional"}}}``; a name that cannot be
    loaded (a TOML file of the run that is not here) gives ``{"name", "error"}`` and a
    warning, so the page says the limits are unknown rather than failing.
    """
    from rampgis.rules import load_rules

    out: dict[str, dict] = {}
    for name in sorted(set(names)):
        try:
            rs = load_rules(override if override is not None else (name or "caltrans"))
        except RuleSetError as exc:
            if override is not None:
                raise
            log.warning("limits of rule set %r unknown: %s", name, exc)
            out[name] = {"name": name, "error": str(exc)}
            continue
        out[name] = {
            "name": rs.name, "title": rs.title, "tolerance_pct": rs.tolerance_pct,
            "features": {
                f: {"kind": "max" if r.max is not None else "min", "limit": r.limit,
                    "unit": "%" if r.max is not None else "in",
                    "description": r.description, "optional": r.optional}
                for f, r in rs.features.items()},
        }
    return out


def figure_payload(path: Path, ramps_crs, ramp_ids: Iterable[str] | None = None) -> dict:
    """The stored figures as ``ramp_id -> {"png", "bounds"}`` (bounds in WGS84).

    The figure's extent (run CRS) is transformed corner by corner and the WGS84 box of
    the four corners kept: on a ~15 m figure the grid convergence of a UTM zone skews
    it by a few centimetres at most.
    """
    import pyproj

    from rampgis.gis.figures import read_figures

    figs = read_figures(path, ramp_ids)
    if not figs:
        return {}
    tr = pyproj.Transformer.from_crs(ramps_crs, "EPSG:4326", always_xy=True)
    out = {}
    for rid, fig in figs.items():
        xmin, ymin, xmax, ymax = fig.extent
        lon, lat = tr.transform([xmin, xmax, xmax, xmin], [ymin, ymin, ymax, ymax])
        out[rid] = {"png": fig.base64,
                    "bounds": [[round(min(lat), COORD_DECIMALS), round(min(lon), COORD_DECIMALS)],
                               [round(max(lat), COORD_DECIMALS), round(max(lon), COORD_DECIMALS)]]}
    return out


def _bounds(*collections: dict) -> list[list[float]] | None:
    xs, ys = [], []

    def walk(c):
        if isinstance(c, list) and c and isinstance(c[0], (int, float)):
            xs.append(c[0])
            ys.append(c[1])
        elif isinstance(c, list):
            for x in c:
                walk(x)

    for fc in collections:
        for f in fc.get("features", []):
            if f.get("geometry"):
                walk(f["geometry"]["coordinates"])
    if not xs:
        return None
    return [[min(ys), min(xs)], [max(ys), max(xs)]]


def map_data(gpkg: str | Path, *, visits: str | Path | None = None,
             reports_dir: str | Path | None = None, html_dir: str | Path = ".",
             figures: bool = True, rules: str | None = None) -> MapData:
    """Read the inventory at *gpkg* (and the plan at *visits*) into a :class:`MapData`.

    Parameters
    ----------
    gpkg : str or Path
        An inventory written by ``rampgis assess`` (its ``ramps`` layer is validated).
    visits : str or Path, optional
        A plan written by ``rampgis plan`` (layers ``field_visits`` and
        ``field_routes``).
    reports_dir : str or Path, optional
        Folder of ``<ramp_id>.pdf`` reports; a ramp links to its report when the file
        exists there.
    html_dir : str or Path
        Folder of the page (report links are relative to it).
    figures : bool
        Include the ramps' top-down figures.
    rules : str, optional
        Take the limits from this rule set (name or TOML file) instead of the ones the
        ramps name.

    Raises
    ------
    GeoPackageError
        If *gpkg* is not a rampgis inventory or *visits* not a plan.
    """
    from rampgis import __version__
    from rampgis.gis.figures import COMPONENT_COLOURS, COMPONENT_NAMES, OTHER_COLOUR
    from rampgis.gis.metadata import read_run_meta
    from rampgis.gis.read import read_layer, read_ramps, validate
    from rampgis.rules import FEATURES, SUBFEATURES

    p = Path(gpkg)
    validate(p, layers=("ramps",))
    ramps = read_ramps(p)
    try:
        meta = read_run_meta(p) or {}
    except GeoPackageError as exc:  # metadata is helpful, not required
        log.warning("%s", exc)
        meta = {}
    try:
        tiles = read_layer(p, "tiles")
    except GeoPackageError:
        tiles = None
    figs = figure_payload(p, ramps.crs) if figures and len(ramps) and ramps.crs else {}
    html_dir = Path(html_dir)
    rdir = Path(reports_dir) if reports_dir is not None else None
    ramp_fc = ramp_features(ramps, reports_dir=rdir, html_dir=html_dir, figure_ids=figs)
    tile_fc = tile_features(tiles) if tiles is not None and len(tiles) else {
        "type": "FeatureCollection", "features": []}
    names = {f["properties"]["rules"] for f in ramp_fc["features"]} or {
        str(meta.get("rules") or "caltrans")}
    rule_sets = rules_payload(names, override=rules)
    if visits is not None:
        visit_fc, route_fc, days = visit_features(visits)
    else:
        visit_fc = route_fc = {"type": "FeatureCollection", "features": []}
        days = []
    counts: dict[str, int] = {}
    for f in ramp_fc["features"]:
        counts[f["properties"]["status"]] = counts.get(f["properties"]["status"], 0) + 1
    order = ["compliant", "review", "non_compliant", "qc_failed"]
    statuses = [{"status": s, "label": _STATUS_LABELS.get(s, s), "colour": status_colour_hex(s),
                 "count": counts.get(s, 0)} for s in order + sorted(set(counts) - set(order))]
    first = next((r for r in rule_sets.values() if "features" in r), None)
    features = [{"letter": f, "subs": [k for k in SUBFEATURES if k[0] == f],
                 "description": (first or {}).get("features", {}).get(f, {}).get(
                     "description", "")} for f in FEATURES]
    data = {
        "meta": {
            "title": p.stem, "file": p.name, "n_ramps": len(ramp_fc["features"]),
            "crs": ramps.crs.to_string() if ramps.crs is not None else None,
            "rules": sorted(rule_sets), "run_version": meta.get("rampgis_version"),
            "version": __version__,
            "generated_at": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "visits": Path(visits).name if visits is not None else None,
            "figures": bool(figs),
        },
        "statuses": statuses, "features": features, "subfeatures": list(SUBFEATURES),
        "components": [{"name": COMPONENT_NAMES[c], "colour": COMPONENT_COLOURS[c]}
                       for c in sorted(COMPONENT_NAMES)] + [{"name": "other",
                                                              "colour": OTHER_COLOUR}],
        "rules": rule_sets, "ramps": ramp_fc, "tiles": tile_fc, "visits": visit_fc,
        "routes": route_fc, "days": days,
        "bounds": _bounds(ramp_fc, tile_fc, route_fc, visit_fc),
    }
    log.info("%s: %d ramps, %d tiles, %d figures, %d visit days", p, len(ramp_fc["features"]),
             len(tile_fc["features"]), len(figs), len(days))
    return MapData(data=data, figures=figs)
