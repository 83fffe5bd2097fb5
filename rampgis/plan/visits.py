"""Which ramps need a field visit, what to check there, and the plan as GeoDataFrames.

:func:`plan_visits` is the pure function behind ``rampgis plan``: ramps (the ``ramps``
layer of an inventory) and a start point in, a :class:`PlanResult` out, with the
``field_visits`` points and one ``field_routes`` line per day. Days are made by the
routing solver of :mod:`rampgis.plan.solve` on projected distances.

Which ramps
-----------
By default the ramps whose status is ``non_compliant``, ``review`` or ``qc_failed``
(:data:`DEFAULT_STATUSES`): every ramp the scan could not call compliant. ``compliant``
ramps are visited only when asked for.

What to check
-------------
``features_to_check`` lists, in form order (:data:`rampgis.rules.FEATURES`), the
ramp's failed features, the features within the review margin of their limit (or
within two standard errors of it) and the required features that were not measured.
Review and unmeasured features are recomputed with :func:`rampgis.rules.judge` from the
row's values and standard errors under the row's rule set (a failed feature is also
taken from ``failed_features``; a feature with a pass flag counts as measured, since the
layer keeps no lower bounds); a ``qc_failed`` ramp gets the whole form (every
feature). When the rule set of a row cannot be loaded, every feature without a pass
flag is listed.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterable
from dataclasses import dataclass, field

import geopandas as gpd
import numpy as np
import pandas as pd
import pyproj
from shapely.geometry import LineString, Point

from rampgis.errors import CRSError, InputDataError, RampgisError
from rampgis.gis.read import finite_or_none
from rampgis.plan.solve import (
    DEFAULT_BALANCE_PENALTY_M,
    DEFAULT_DETOUR_FACTOR,
    distance_matrix_m,
    solve_routes,
)
from rampgis.rules import FEATURES, SUBFEATURES, Status

__all__ = ["DEFAULT_STATUSES", "VALID_STATUSES", "VISIT_FIELDS", "ROUTE_FIELDS",
           "FAR_START_KM", "PlanResult", "parse_lonlat", "parse_statuses",
           "features_to_check", "plan_visits", "default_time_limit_s", "ramps_text"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Statuses that need a visit unless told otherwise.
DEFAULT_STATUSES: tuple[str, ...] = (Status.NON_COMPLIANT.value, Status.REVIEW.value,
                                     Status.QC_FAILED.value)
#: Every ramp status.
VALID_STATUSES: tuple[str, ...] = tuple(s.value for s in Status)

#: Fields of ``field_visits`` (the contract's four first) and of ``field_routes``.
VISIT_FIELDS: tuple[str, ...] = ("ramp_id", "visit_order", "day", "features_to_check",
                                 "status", "dist_from_prev_m", "time_from_prev_min",
                                 "arrive_min", "lon", "lat")
ROUTE_FIELDS: tuple[str, ...] = ("day", "n_ramps", "length_m", "duration_min")

#: A start farther than this from every ramp is reported (likely swapped LON,LAT).
FAR_START_KM = 200.0

_VISIT_DTYPES = {"ramp_id": "str", "visit_order": "int32", "day": "int32",
                 "features_to_check": "str", "status": "str", "dist_from_prev_m": "float64",
                 "time_from_prev_min": "float64", "arrive_min": "float64",
                 "lon": "float64", "lat": "float64"}
_ROUTE_DTYPES = {"day": "int32", "n_ramps": "int32", "length_m": "float64",
                 "duration_min": "float64"}


def ramps_text(n: int) -> str:
    """``"1 ramp"``, ``"2 ramps"``."""
    return f"{n} ramp" if n == 1 else f"{n} ramps"


def default_time_limit_s(n_ramps: int) -> float:
    """Solver seconds per number of days tried: 0.05 s a ramp, within 2 ... 60 s."""
    return float(min(60.0, max(2.0, 0.05 * n_ramps)))


@dataclass
class PlanResult:
    """A field-visit plan.

    Attributes
    ----------
    visits : GeoDataFrame
        One Point per visit (the ramp's outline centroid) with :data:`VISIT_FIELDS`,
        sorted by ``day`` then ``visit_order`` (1, 2, ... within each day).
    routes : GeoDataFrame
        One LineString per day (start, the day's ramps in order, start) with
        :data:`ROUTE_FIELDS`.
    crs : pyproj.CRS
        The ramps' (projected) CRS, also the frames'.
    start_lonlat, start_xy : (float, float)
        The start point in WGS84 and in *crs*.
    statuses : tuple of str
        Statuses that were asked for.
    params : dict
        ``per_day``, ``hours_per_day``, ``minutes_per_ramp``, ``speed_kmh``,
        ``detour_factor``, ``time_limit_s``.
    solver : dict
        ``status`` of the solver, ``attempts`` (days offered, status), ``wall_s``.
    skipped : list of str
        Ramps that needed a visit but have no location.
    warnings : list of str
        What was logged as a warning.
    """

    visits: gpd.GeoDataFrame
    routes: gpd.GeoDataFrame
    crs: pyproj.CRS
    start_lonlat: tuple[float, float]
    start_xy: tuple[float, float]
    statuses: tuple[str, ...]
    params: dict
    solver: dict = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def n_days(self) -> int:
        return len(self.routes)

    @property
    def n_visits(self) -> int:
        return len(self.visits)

    @property
    def total_length_m(self) -> float:
        return float(self.routes["length_m"].sum()) if len(self.routes) else 0.0

    @property
    def total_duration_min(self) -> float:
        return float(self.routes["duration_min"].sum()) if len(self.routes) else 0.0

    def lines(self) -> list[str]:
        """A short report: one line per day and a total."""
        wanted = ", ".join(self.statuses)
        if not self.n_visits:
            return [f"no ramp needs a visit (statuses {wanted}): empty plan"]
        out = []
        for r in self.routes.itertuples():
            out.append(f"day {r.day}: {ramps_text(r.n_ramps)}, "
                       f"{r.length_m / 1000:.1f} km, {r.duration_min / 60:.1f} h")
        days = f"{self.n_days} day{'' if self.n_days == 1 else 's'}"
        out.append(f"{ramps_text(self.n_visits)} ({wanted}) in {days}, "
                   f"{self.total_length_m / 1000:.1f} km, "
                   f"{self.total_duration_min / 60:.1f} h")
        return out


def parse_lonlat(text: str | Iterable[float]) -> tuple[float, float]:
    """``"LON,LAT"`` (degrees, WGS84) as two floats.

    Raises
    ------
    InputDataError
        If *text* is not two numbers or they are off the globe.
    """
    hint = "give --start LON,LAT in degrees, e.g. -121.7405,38.5449"
    if isinstance(text, str):
        parts = [p.strip() for p in text.replace(";", ",").split(",")]
        if len(parts) != 2:
            raise InputDataError(f"--start {text!r}: not two numbers; {hint}")
        try:
            lon, lat = float(parts[0]), float(parts[1])
        except ValueError:
            raise InputDataError(f"--start {text!r}: not two numbers; {hint}") from None
    else:
        try:
            lon, lat = (float(v) for v in text)
        except (TypeError, ValueError):
            raise InputDataError(f"start {text!r}: not two numbers; {hint}") from None
    if not (math.isfinite(lon) and math.isfinite(lat)):
        raise InputDataError(f"--start {text!r}: not finite; {hint}")
    if not -90.0 <= lat <= 90.0 or not -180.0 <= lon <= 180.0:
        raise InputDataError(f"--start {text!r}: longitude must be in [-180, 180] and "
                             f"latitude in [-90, 90] (LON first); {hint}")
    return lon, lat


def parse_statuses(value: str | Iterable[str] | None) -> tuple[str, ...]:
    """Statuses to visit from ``"non_compliant,review"`` or a list (``None``: defaults).

    Raises
    ------
    InputDataError
        If a name is not a ramp status, or none is given.
    """
    if value is None:
        return DEFAULT_STATUSES
    items = value.split(",") if isinstance(value, str) else list(value)
    names = [str(s).strip().lower().replace("-", "_") for s in items if str(s).strip()]
    bad = [s for s in names if s not in VALID_STATUSES]
    if bad:
        raise InputDataError(f"--status: unknown status {', '.join(map(repr, bad))}; "
                             f"choose from {', '.join(VALID_STATUSES)}")
    if not names:
        raise InputDataError(f"--status: no status given; choose from "
                             f"{', '.join(VALID_STATUSES)}")
    return tuple(dict.fromkeys(names))


_RULES_CACHE: dict[str, object] = {}


def _rules(name):
    from rampgis.rules import load_rules

    key = str(name)
    if key not in _RULES_CACHE:
        try:
            _RULES_CACHE[key] = load_rules(key)
        except RampgisError as exc:
            log.warning("rule set %r of the ramps cannot be loaded (%s): listing every "
                        "feature without a pass flag to check", key, exc)
            _RULES_CACHE[key] = None
    return _RULES_CACHE[key]


def features_to_check(row) -> list[str]:
    """Feature letters a visit to the ramp of *row* (a ``ramps`` row) must check.

    Failed features, review features and unmeasured required features, in form order;
    every feature for a ``qc_failed`` ramp (see the module notes).
    """
    from rampgis.rules import judge

    status = str(row.get("status") or "")
    if status == Status.QC_FAILED.value:
        return list(FEATURES)
    failed = {f.strip() for f in str(row.get("failed_features") or "").split(",")
              if f.strip()}
    rules = _rules(row.get("rules") or "caltrans")
    if rules is None:
        unknown = {f for f in FEATURES if finite_or_none(row.get(f"{f}_pass")) is None}
        return [f for f in FEATURES if f in failed | unknown]
    values = {k: finite_or_none(row.get(k)) for k in SUBFEATURES}
    ses = {k: finite_or_none(row.get(f"{k}_se")) for k in SUBFEATURES}
    v = judge(values, rules, standard_errors=ses)
    # the layer keeps no lower bounds: a feature judged from one has a pass flag
    # but no value, and is not "unmeasured"
    unmeasured = {f for f in v.unmeasured_features if finite_or_none(row.get(f"{f}_pass")) is None}
    check = failed | set(v.failed_features) | set(v.review_features) | unmeasured
    return [f for f in FEATURES if f in check]


def _check_params(per_day, hours_per_day, minutes_per_ramp, speed_kmh, detour_factor,
                  time_limit_s) -> None:
    if isinstance(per_day, bool) or not float(per_day).is_integer() or per_day < 1:
        raise InputDataError(f"ramps per day (--per-day) must be a whole number >= 1, "
                             f"got {per_day}")
    if not (math.isfinite(hours_per_day) and 0 < hours_per_day <= 24):
        raise InputDataError(f"--hours-per-day must be in (0, 24], got {hours_per_day:g}")
    if not (math.isfinite(minutes_per_ramp) and minutes_per_ramp >= 0):
        raise InputDataError(f"--minutes-per-ramp must be >= 0, got {minutes_per_ramp:g}")
    if minutes_per_ramp > hours_per_day * 60:
        raise InputDataError(f"--minutes-per-ramp {minutes_per_ramp:g} is longer than a "
                             f"day (--hours-per-day {hours_per_day:g})")
    if not (math.isfinite(speed_kmh) and 0 < speed_kmh <= 200):
        raise InputDataError(f"--speed-kmh must be in (0, 200], got {speed_kmh:g}")
    if not (math.isfinite(detour_factor) and detour_factor >= 1):
        raise InputDataError(f"--detour-factor must be >= 1, got {detour_factor:g}")
    if time_limit_s is not None and not (math.isfinite(time_limit_s) and time_limit_s > 0):
        raise InputDataError(f"--time-limit-s must be > 0, got {time_limit_s:g}")


def _ramp_points(ramps: gpd.GeoDataFrame, to_crs: pyproj.Transformer) -> np.ndarray:
    """(n, 2) outline centroids (NaN where there is no location); lon/lat as fallback."""
    xy = np.full((len(ramps), 2), np.nan)
    geoms = ramps.geometry
    for i, g in enumerate(geoms):
        if g is not None and not g.is_empty:
            c = g.centroid if g.area > 0 else g.representative_point()
            xy[i] = (c.x, c.y)
        elif "lon" in ramps.columns and "lat" in ramps.columns:
            lon, lat = finite_or_none(ramps["lon"].iloc[i]), finite_or_none(ramps["lat"].iloc[i])
            if lon is not None and lat is not None:
                xy[i] = to_crs.transform(lon, lat)
    return xy


def _empty_frames(crs) -> tuple[gpd.GeoDataFrame, gpd.GeoDataFrame]:
    visits = gpd.GeoDataFrame({k: pd.Series([], dtype=t) for k, t in _VISIT_DTYPES.items()},
                              geometry=gpd.GeoSeries([], crs=crs), crs=crs)
    routes = gpd.GeoDataFrame({k: pd.Series([], dtype=t) for k, t in _ROUTE_DTYPES.items()},
                              geometry=gpd.GeoSeries([], crs=crs), crs=crs)
    return visits, routes


def _day_order(days: list[list[int]], xy: np.ndarray, start_xy: np.ndarray) -> list[int]:
    """Days numbered clockwise from north around the start (by their centroid)."""
    def azimuth(nodes):
        c = xy[np.asarray(nodes) - 1].mean(axis=0) - start_xy
        return (math.degrees(math.atan2(c[0], c[1])) + 360.0) % 360.0

    return sorted(range(len(days)), key=lambda i: (azimuth(days[i]), days[i][0]))


def plan_visits(
    ramps: gpd.GeoDataFrame,
    start_lonlat: tuple[float, float] | str,
    *,
    per_day: int = 25,
    hours_per_day: float = 7.0,
    minutes_per_ramp: float = 15.0,
    speed_kmh: float = 25.0,
    statuses: str | Iterable[str] | None = DEFAULT_STATUSES,
    time_limit_s: float | None = None,
    detour_factor: float = DEFAULT_DETOUR_FACTOR,
    balance_penalty_m: float = DEFAULT_BALANCE_PENALTY_M,
) -> PlanResult:
    """Plan field visits: the ramps that need one, grouped into days, each day ordered.

    Parameters
    ----------
    ramps : GeoDataFrame
        The ``ramps`` layer of an inventory (:func:`rampgis.gis.read.read_ramps`), in a
        projected CRS.
    start_lonlat : (float, float) or str
        Where every day starts and ends, WGS84 degrees (or ``"LON,LAT"``).
    per_day : int
        Most ramps visited in a day.
    hours_per_day : float
        Longest day, from leaving the start to coming back to it.
    minutes_per_ramp : float
        Time spent at each ramp.
    speed_kmh : float
        Average driving speed.
    statuses : str or iterable of str, optional
        Statuses that need a visit (default :data:`DEFAULT_STATUSES`).
    time_limit_s : float, optional
        Solver seconds for each number of days tried (default
        :func:`default_time_limit_s`).
    detour_factor : float
        Driving over straight-line distance (:data:`~rampgis.plan.solve.DEFAULT_DETOUR_FACTOR`).
    balance_penalty_m : float
        Metres of driving the solver may trade for each ramp a day falls short of an
        even share (:data:`~rampgis.plan.solve.DEFAULT_BALANCE_PENALTY_M`; 0: fewest
        days and shortest routes only, however uneven the days).

    Returns
    -------
    PlanResult

    Raises
    ------
    InputDataError
        Bad parameters, a bad start, an unknown status, a ramp out of a day's reach.
    CRSError
        If the ramps have no CRS or a geographic one.
    PlanError
        If the solver finds no plan.
    """
    t0 = time.perf_counter()
    wanted = parse_statuses(statuses)
    lonlat = parse_lonlat(start_lonlat)
    _check_params(per_day, hours_per_day, minutes_per_ramp, speed_kmh, detour_factor,
                  time_limit_s)
    per_day = int(per_day)
    if ramps.crs is None:
        raise CRSError("the ramps have no CRS; plan needs a projected one")
    crs = pyproj.CRS.from_user_input(ramps.crs)
    if not crs.is_projected:
        raise CRSError(f"the ramps' CRS {crs.to_string()} is not projected; plan measures "
                       "distances in a projected CRS")
    if "status" not in ramps.columns or "ramp_id" not in ramps.columns:
        raise InputDataError("the ramps lack a 'status' or 'ramp_id' column; give the "
                             "'ramps' layer of a rampgis inventory")
    unit_m = float(crs.axis_info[0].unit_conversion_factor)
    to_crs = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    to_lonlat = pyproj.Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    start_xy = np.asarray(to_crs.transform(*lonlat), dtype=float)
    if not np.isfinite(start_xy).all():
        raise InputDataError(f"--start {lonlat[0]:g},{lonlat[1]:g} cannot be transformed "
                             f"to {crs.name}; is it LON,LAT?")

    params = {"per_day": per_day, "hours_per_day": float(hours_per_day),
              "minutes_per_ramp": float(minutes_per_ramp), "speed_kmh": float(speed_kmh),
              "detour_factor": float(detour_factor), "time_limit_s": time_limit_s,
              "balance_penalty_m": float(balance_penalty_m)}
    result_warnings: list[str] = []
    ramps = ramps.reset_index(drop=True)
    xy_all = _ramp_points(ramps, to_crs)
    sel = ramps["status"].astype(str).isin(wanted).to_numpy()
    located = np.isfinite(xy_all).all(axis=1)
    skipped = ramps.loc[sel & ~located, "ramp_id"].astype(str).tolist()
    if skipped:
        msg = (f"{len(skipped)} ramp(s) needing a visit have no location and are left out: "
               f"{', '.join(skipped[:5])}{' ...' if len(skipped) > 5 else ''}")
        log.warning(msg)
        result_warnings.append(msg)
    pick = np.flatnonzero(sel & located)
    ref = xy_all[pick] if len(pick) else xy_all[located]
    if len(ref):
        near_km = float(np.hypot(*(ref - start_xy).T).min()) * unit_m / 1000.0
        if near_km > FAR_START_KM:
            msg = (f"the start {lonlat[0]:g},{lonlat[1]:g} is {near_km:.0f} km from the "
                   f"nearest ramp (more than {FAR_START_KM:g} km): is --start LON,LAT right?")
            log.warning(msg)
            result_warnings.append(msg)

    visits, routes = _empty_frames(crs)
    if time_limit_s is None:
        params["time_limit_s"] = default_time_limit_s(len(pick))
    result = PlanResult(visits=visits, routes=routes, crs=crs, start_lonlat=lonlat,
                        start_xy=(float(start_xy[0]), float(start_xy[1])), statuses=wanted,
                        params=params, skipped=skipped, warnings=result_warnings)
    if not len(pick):
        log.info("no ramp needs a visit (statuses %s)", ", ".join(wanted))
        result.solver = {"status": "EMPTY", "attempts": [], "wall_s": 0.0}
        return result

    sub = ramps.iloc[pick].reset_index(drop=True)
    xy = xy_all[pick]
    nodes_xy = np.vstack([start_xy[None], xy])
    dist = distance_matrix_m(nodes_xy, unit_m=unit_m, detour_factor=detour_factor)
    ids = sub["ramp_id"].astype(str).tolist()
    sol = solve_routes(dist, per_day=per_day, hours_per_day=hours_per_day,
                       minutes_per_ramp=minutes_per_ramp, speed_kmh=speed_kmh,
                       time_limit_s=params["time_limit_s"], names=ids,
                       balance_penalty_m=balance_penalty_m)
    result.solver = {"status": sol.attempts[-1][1], "attempts": sol.attempts,
                     "wall_s": sol.wall_s, "days_offered": sol.n_days_offered}

    checks = [",".join(features_to_check(r)) for _, r in sub.iterrows()]
    lon, lat = to_lonlat.transform(xy[:, 0], xy[:, 1])
    speed_mmin = speed_kmh * 1000.0 / 60.0
    vrows, vgeoms, rrows, rgeoms = [], [], [], []
    for day, k in enumerate(_day_order(sol.days, xy, start_xy), start=1):
        nodes = sol.days[k]
        clock_min, prev, length_m = 0.0, 0, 0.0
        for order, node in enumerate(nodes, start=1):
            leg_m = float(dist[prev, node])
            leg_min = leg_m / speed_mmin
            clock_min += leg_min + (minutes_per_ramp if prev else 0.0)
            length_m += leg_m
            i = node - 1
            vrows.append({"ramp_id": ids[i], "visit_order": order, "day": day,
                          "features_to_check": checks[i], "status": str(sub["status"][i]),
                          "dist_from_prev_m": round(leg_m, 1),
                          "time_from_prev_min": round(leg_min, 2),
                          "arrive_min": round(clock_min, 2),
                          "lon": float(lon[i]), "lat": float(lat[i])})
            vgeoms.append(Point(xy[i]))
            prev = node
        back_m = float(dist[prev, 0])
        length_m += back_m
        duration_min = clock_min + minutes_per_ramp + back_m / speed_mmin
        rrows.append({"day": day, "n_ramps": len(nodes), "length_m": round(length_m, 1),
                      "duration_min": round(duration_min, 2)})
        rgeoms.append(LineString([start_xy, *xy[np.asarray(nodes) - 1], start_xy]))
    result.visits = gpd.GeoDataFrame(pd.DataFrame(vrows).astype(_VISIT_DTYPES),
                                     geometry=vgeoms, crs=crs)
    result.routes = gpd.GeoDataFrame(pd.DataFrame(rrows).astype(_ROUTE_DTYPES),
                                     geometry=rgeoms, crs=crs)
    result.solver["total_s"] = time.perf_counter() - t0
    return result
