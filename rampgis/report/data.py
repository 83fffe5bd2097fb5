"""One ramp's record gathered from an inventory GeoPackage into plain data.

:func:`open_inventory` reads the layers a report needs once (``ramps``, ``corners``,
``measure_lines``, ``tiles``, the run metadata and the rule set) and
:meth:`Inventory.record` hands out one :class:`RampRecord` per ramp: its values in form
units, standard errors, per-feature pass flags, status and QC, corners, reference lines,
outline, neighbours for the locator map, the stored top-down raster of its points (when
the file has a ``ramp_figures`` table, :mod:`rampgis.gis.figures`) and how it was made.
Nothing here draws; :mod:`rampgis.report.figures` and :mod:`rampgis.report.page` do.
"""

from __future__ import annotations

import difflib
import importlib
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import geopandas as gpd
import numpy as np
import pandas as pd
import pyproj
from shapely.geometry import Polygon

from rampgis.errors import GeoPackageError, InputDataError, RampgisError, RuleSetError
from rampgis.gis.read import finite_or_none
from rampgis.rules import (
    FEATURES,
    SUBFEATURES,
    RuleSet,
    available_rule_sets,
    judge,
    load_rules,
)

__all__ = [
    "LOCATOR_RADIUS_M",
    "MeasureLine",
    "Neighbour",
    "RampRecord",
    "Inventory",
    "open_inventory",
    "read_ramp_figure",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Radius of the locator map around a ramp (metres on the ground).
LOCATOR_RADIUS_M = 150.0

#: Layers a report reads (a file without one of them is not a rampgis inventory).
REPORT_LAYERS: tuple[str, ...] = ("ramps", "corners", "measure_lines", "tiles")

_FIGURES_MODULE = "rampgis.gis.figures"


@dataclass(frozen=True)
class MeasureLine:
    """One reference line of the ``measure_lines`` layer.

    Attributes
    ----------
    feature : str
        Sub-measurement name (``"A2"``).
    value : float or None
        Its value in form units (percent or inches), ``None`` when NULL.
    unit : str
        ``"percent"`` or ``"inch"``.
    passed : bool or None
        The stored pass flag of the line's feature (``None``: not judged).
    xy : numpy.ndarray
        (n, 2) vertices in the run CRS.
    """

    feature: str
    value: float | None
    unit: str
    passed: bool | None
    xy: np.ndarray


@dataclass(frozen=True)
class Neighbour:
    """A ramp near the reported one, for the locator map (run CRS coordinates)."""

    ramp_id: str
    x: float
    y: float
    status: str


@dataclass
class RampRecord:
    """Everything one report page shows about one ramp.

    Values are in form units (percent for slopes, inches for lengths) and ``None``
    where the GeoPackage holds NULL; coordinates are in the run CRS.
    """

    path: Path
    ramp_id: str
    status: str
    qc_pass: bool
    qc_reasons: list[str]
    failed_features: list[str]
    rules_name: str
    rules: RuleSet
    values: dict[str, float | None]
    standard_errors: dict[str, float | None]
    feature_pass: dict[str, bool | None]
    lon: float | None
    lat: float | None
    source: str | None
    detection_score: float | None
    density_pts_m2: float | None
    rampgis_version: str | None
    processed_at: str | None
    crs: pyproj.CRS | None
    unit_m: float
    centre_xy: tuple[float, float] | None
    outline: Polygon | None
    corners: dict[str, tuple[float, float, float]]
    lines: list[MeasureLine]
    neighbours: list[Neighbour]
    tile_footprints: list[Polygon]
    tile_info: dict[str, Any]
    run_meta: dict[str, Any]
    figure: Any = None
    notes: list[str] = field(default_factory=list)

    @property
    def crs_unit(self) -> str:
        """Short name of the run CRS's linear unit (``"m"``, ``"ft"``)."""
        return "m" if abs(self.unit_m - 1.0) < 1e-9 else "ft"


# ----------------------------------------------------------------------------- helpers


def _opt_bool(v) -> bool | None:
    """*v* (0 / 1, bool) as a bool, ``None`` for NULL / NA."""
    if v is None:
        return None
    try:
        if pd.isna(v):
            return None
        return bool(int(v))
    except (TypeError, ValueError):
        return None


def _opt_str(v) -> str | None:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return None
    s = str(v)
    return s if s and s not in ("<NA>", "nan") else None


def _split(text: str | None, sep: str) -> list[str]:
    return [t.strip() for t in (text or "").split(sep) if t.strip()]


def read_ramp_figure(path: str | Path, ramp_id: str):
    """The stored top-down raster of a ramp's points, ``None`` when there is none.

    Uses :func:`rampgis.gis.figures.read_figure` when that module exists; an older
    rampgis (no module) or a file without the ``ramp_figures`` table gives ``None``.
    """
    try:
        module = importlib.import_module(_FIGURES_MODULE)
    except ModuleNotFoundError as exc:
        if exc.name != _FIGURES_MODULE:
            raise
        return None
    try:
        return module.read_figure(path, ramp_id)
    except GeoPackageError as exc:
        log.debug("%s: no stored figure of %s: %s", path, ramp_id, exc)
        return None


def _resolve_rules(name: str, override: RuleSet | None) -> RuleSet:
    """*override* when given, else the shipped rule set *name*."""
    if override is not None:
        return override
    try:
        return load_rules(name)
    except RuleSetError:
        raise RuleSetError(
            f"rule set {name!r} of the inventory is not one shipped with rampgis "
            f"({', '.join(available_rule_sets())}); give the TOML file the run used: "
            "--rules FILE.toml") from None


# ----------------------------------------------------------------------------- inventory


class Inventory:
    """The layers of one inventory GeoPackage that a report reads, read once.

    Use :func:`open_inventory` to make one.

    Attributes
    ----------
    path : Path
    ramps, corners, lines, tiles : geopandas.GeoDataFrame
        The contract layers, in the run CRS.
    run_meta : dict
        The run metadata (empty when the file has none).
    """

    def __init__(self, path: Path, ramps: gpd.GeoDataFrame, corners: gpd.GeoDataFrame,
                 lines: gpd.GeoDataFrame, tiles: gpd.GeoDataFrame, run_meta: dict | None,
                 rules: RuleSet | None = None,
                 locator_radius_m: float = LOCATOR_RADIUS_M) -> None:
        self.path = path
        self.ramps = ramps.reset_index(drop=True)
        self.corners = corners
        self.lines = lines
        self.tiles = tiles
        self.run_meta = dict(run_meta or {})
        self.crs = ramps.crs
        self.unit_m = (float(self.crs.axis_info[0].unit_conversion_factor)
                       if self.crs is not None and self.crs.axis_info else 1.0)
        self.locator_radius_m = float(locator_radius_m)
        self._rules_override = rules
        self._rules: dict[str, RuleSet] = {}
        self._corners_by = {k: g for k, g in corners.groupby("ramp_id", sort=False)}
        self._lines_by = {k: g for k, g in lines.groupby("ramp_id", sort=False)}
        ids = self.ramps["ramp_id"].astype(str)
        dup = ids[ids.duplicated()].unique().tolist()
        if dup:
            log.warning("%s: ramp_id(s) %s appear more than once; the first row is reported",
                        path, ", ".join(dup[:5]))
        self._row_of = {rid: i for i, rid in reversed(list(enumerate(ids)))}
        self._centres = self._ramp_centres()

    @property
    def ramp_ids(self) -> list[str]:
        """Ramp ids in layer order (each once)."""
        seen: dict[str, None] = {}
        for rid in self.ramps["ramp_id"].astype(str):
            seen.setdefault(rid, None)
        return list(seen)

    def __len__(self) -> int:
        return len(self._row_of)

    def rules_for(self, name: str) -> RuleSet:
        """The rule set a ramp was judged with (the ``--rules`` override when given)."""
        if name not in self._rules:
            self._rules[name] = _resolve_rules(name, self._rules_override)
        return self._rules[name]

    def _ramp_centres(self) -> np.ndarray:
        """(n, 2) map point per ramp row: outline centroid, else its corners' mean, else NaN."""
        out = np.full((len(self.ramps), 2), np.nan)
        for i, (rid, geom) in enumerate(zip(self.ramps["ramp_id"].astype(str),
                                            self.ramps.geometry, strict=True)):
            if geom is not None and not geom.is_empty and geom.area > 0:
                c = geom.centroid
                out[i] = (c.x, c.y)
                continue
            g = self._corners_by.get(rid)
            if g is not None and len(g):
                out[i] = (float(np.mean(g.geometry.x)), float(np.mean(g.geometry.y)))
        return out

    def _unknown(self, ramp_id: str) -> InputDataError:
        close = difflib.get_close_matches(ramp_id, list(self._row_of), n=3, cutoff=0.6)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        return InputDataError(f"{self.path}: no ramp with ramp_id {ramp_id!r} in layer "
                              f"'ramps' ({len(self)} ramps){hint}")

    def record(self, ramp_id: str) -> RampRecord:
        """The :class:`RampRecord` of *ramp_id*.

        Raises
        ------
        InputDataError
            If the inventory holds no such ramp.
        RuleSetError
            If the ramp's rule set cannot be loaded.
        """
        i = self._row_of.get(str(ramp_id))
        if i is None:
            raise self._unknown(str(ramp_id))
        row = self.ramps.iloc[i]
        rid = str(row["ramp_id"])
        rules_name = _opt_str(row.get("rules")) or _opt_str(self.run_meta.get("rules")) \
            or "caltrans"
        rules = self.rules_for(rules_name)
        values = {k: finite_or_none(row.get(k)) for k in SUBFEATURES}
        ses = {k: finite_or_none(row.get(f"{k}_se")) for k in SUBFEATURES}
        passes = {f: _opt_bool(row.get(f"{f}_pass")) for f in FEATURES}
        outline = row.geometry if isinstance(row.geometry, Polygon) and \
            not row.geometry.is_empty else None
        centre = self._centres[i]
        centre_xy = (float(centre[0]), float(centre[1])) if np.isfinite(centre).all() else None

        corners: dict[str, tuple[float, float, float]] = {}
        g = self._corners_by.get(rid)
        if g is not None:
            for name, pt in zip(g["name"].astype(str), g.geometry, strict=True):
                if pt is None or pt.is_empty:
                    continue
                z = pt.z if pt.has_z else math.nan
                corners.setdefault(name, (float(pt.x), float(pt.y), float(z)))

        lines: list[MeasureLine] = []
        g = self._lines_by.get(rid)
        if g is not None:
            for feat, val, unit, ok, geom in zip(g["feature"].astype(str), g["value"],
                                                 g["unit"], g["pass"], g.geometry,
                                                 strict=True):
                if geom is None or geom.is_empty:
                    continue
                xy = np.asarray(geom.coords, dtype=float)[:, :2]
                lines.append(MeasureLine(feature=feat, value=finite_or_none(val),
                                         unit=str(unit), passed=_opt_bool(ok), xy=xy))

        neighbours, footprints = self._surroundings(i, centre_xy)
        source = _opt_str(row.get("source"))
        tile_info: dict[str, Any] = {}
        if source is not None and len(self.tiles):
            t = self.tiles[self.tiles["source"].astype(str) == source]
            if len(t):
                tile_info = {"source": source, "n_points": t["n_points"].iloc[0],
                             "status": _opt_str(t["status"].iloc[0])}

        rec = RampRecord(
            path=self.path, ramp_id=rid, status=_opt_str(row.get("status")) or "unknown",
            qc_pass=bool(_opt_bool(row.get("qc_pass"))),
            qc_reasons=_split(_opt_str(row.get("qc_reasons")), ";"),
            failed_features=_split(_opt_str(row.get("failed_features")), ","),
            rules_name=rules_name, rules=rules, values=values, standard_errors=ses,
            feature_pass=passes, lon=finite_or_none(row.get("lon")),
            lat=finite_or_none(row.get("lat")), source=source,
            detection_score=finite_or_none(row.get("detection_score")),
            density_pts_m2=finite_or_none(row.get("density_pts_m2")),
            rampgis_version=_opt_str(row.get("rampgis_version")),
            processed_at=_opt_str(row.get("processed_at")), crs=self.crs,
            unit_m=self.unit_m, centre_xy=centre_xy, outline=outline, corners=corners,
            lines=lines, neighbours=neighbours, tile_footprints=footprints,
            tile_info=tile_info, run_meta=self.run_meta,
            figure=read_ramp_figure(self.path, rid),
        )
        rec.notes = _verdict_notes(rec)
        return rec

    def _surroundings(self, i: int, centre_xy) -> tuple[list[Neighbour], list[Polygon]]:
        if centre_xy is None:
            return [], []
        r = self.locator_radius_m / self.unit_m
        dx = np.abs(self._centres[:, 0] - centre_xy[0])
        dy = np.abs(self._centres[:, 1] - centre_xy[1])
        near = np.flatnonzero(np.isfinite(dx) & np.isfinite(dy) & (dx <= r) & (dy <= r))
        neighbours = [Neighbour(ramp_id=str(self.ramps["ramp_id"].iloc[j]),
                                x=float(self._centres[j, 0]), y=float(self._centres[j, 1]),
                                status=_opt_str(self.ramps["status"].iloc[j]) or "unknown")
                      for j in near if j != i]
        from shapely.geometry import box

        window = box(centre_xy[0] - r, centre_xy[1] - r, centre_xy[0] + r, centre_xy[1] + r)
        feet = [g for g in self.tiles.geometry
                if isinstance(g, Polygon) and not g.is_empty and g.intersects(window)]
        return neighbours, feet


def _verdict_notes(rec: RampRecord) -> list[str]:
    """Why the ramp got its status, re-judged from the stored values with its rule set.

    The stored record keeps the status but not its reasons; the values, standard errors
    and rule set give them back: each failed feature with its worst value and limit,
    then the judge's reasons (within the margin, within two standard errors, not
    measured). A ramp that failed QC gets one note saying so. When the re-judgement
    disagrees with the stored status (a landing depth known only as a lower bound is not
    stored, say), the first note says so.
    """
    v = judge(rec.values, rec.rules, qc_pass=rec.qc_pass, qc_reasons=rec.qc_reasons,
              standard_errors=rec.standard_errors)
    if not rec.qc_pass:
        note = "quality control rejected the ramp (QC reasons above): verify on site"
        if rec.status != "qc_failed":
            note += f"; the stored status is {rec.status}, not qc_failed"
        return [note]
    notes = []
    for f in v.failed_features:
        rule = rec.rules.features[f]
        op = ">" if rule.max is not None else "<"
        notes.append(f"{f}={v.worst[f]:.2f} {op} {rule.limit:g}")
    notes += [r for r in v.reasons if r not in rec.qc_reasons and r not in notes]
    if v.status != rec.status:
        notes.insert(0, f"the stored values judged with {rec.rules.name} give {v.status}, "
                        f"not the stored {rec.status}")
    return notes


def open_inventory(path: str | Path, *, rules: str | Path | RuleSet | None = None,
                   locator_radius_m: float = LOCATOR_RADIUS_M) -> Inventory:
    """Read the layers of an inventory GeoPackage that a report needs.

    Parameters
    ----------
    path : str or Path
        A GeoPackage written by ``rampgis assess``.
    rules : str, Path or RuleSet, optional
        Rule set for the limits instead of the one named in each ramp's ``rules``
        field (needed when the run used a TOML file of its own).
    locator_radius_m : float
        Ramps and tiles within this distance east-west and north-south (a square
        window around the ramp) go on the locator map.

    Raises
    ------
    GeoPackageError
        If *path* is not a GeoPackage or lacks a layer or field of the contract.
    RuleSetError
        If *rules* cannot be loaded.
    """
    from rampgis.gis.metadata import read_run_meta
    from rampgis.gis.read import read_layer, validate

    p = Path(path)
    try:
        validate(p, layers=REPORT_LAYERS)
    except GeoPackageError as exc:
        raise GeoPackageError(f"{exc} (rampgis report needs an inventory written by "
                              "rampgis assess)") from None
    override = rules if isinstance(rules, RuleSet) or rules is None else load_rules(rules)
    try:
        meta = read_run_meta(p)
    except RampgisError as exc:
        log.warning("%s: run metadata unreadable (%s); provenance will be incomplete", p, exc)
        meta = None
    inv = Inventory(p, read_layer(p, "ramps"), read_layer(p, "corners"),
                    read_layer(p, "measure_lines"), read_layer(p, "tiles"), meta,
                    rules=override, locator_radius_m=locator_radius_m)
    log.info("%s: %d ramps", p, len(inv))
    return inv
