"""Field visits planned by geography: which ramps, grouped into days, each day's route.

The ramps that need a visit (by default those ``non_compliant``, ``review`` or
``qc_failed``) are grouped into days and each day ordered by OR-Tools' routing solver, a
vehicle-routing model where each vehicle is a day that starts and ends at the start
point, with a capacity (ramps per day) and a time dimension (day length, time per ramp,
driving at a given speed on straight-line projected distances times a detour factor):
see :mod:`rampgis.plan.solve`. :mod:`rampgis.plan.baseline` holds the yardsticks it is
judged by (a nearest-neighbour tour, the compactness and overlap of days).

Examples
--------
>>> from rampgis.gis.read import read_ramps                      # doctest: +SKIP
>>> from rampgis.plan import plan_visits, write_plan, write_gpx  # doctest: +SKIP
>>> result = plan_visits(read_ramps("ramps.gpkg"), (-121.7405, 38.5449),
...                      per_day=25, time_limit_s=5)             # doctest: +SKIP
>>> write_plan(result, "visits.gpkg"); write_gpx(result, "visits.gpx")  # doctest: +SKIP
"""

from __future__ import annotations

from rampgis.plan.draw import draw_plan
from rampgis.plan.export import (
    CSV_FIELDS,
    ROUTES_LAYER,
    VISITS_LAYER,
    plan_file,
    write_csv,
    write_gpx,
    write_plan,
)
from rampgis.plan.solve import (
    DEFAULT_DETOUR_FACTOR,
    DEFAULT_FIRST_SOLUTION,
    DayRoutes,
    distance_matrix_m,
    solve_routes,
)
from rampgis.plan.visits import (
    DEFAULT_STATUSES,
    FAR_START_KM,
    ROUTE_FIELDS,
    VALID_STATUSES,
    VISIT_FIELDS,
    PlanResult,
    default_time_limit_s,
    features_to_check,
    parse_lonlat,
    parse_statuses,
    plan_visits,
)

__all__ = [
    "CSV_FIELDS",
    "DEFAULT_DETOUR_FACTOR",
    "DEFAULT_FIRST_SOLUTION",
    "DEFAULT_STATUSES",
    "FAR_START_KM",
    "ROUTES_LAYER",
    "ROUTE_FIELDS",
    "VALID_STATUSES",
    "VISITS_LAYER",
    "VISIT_FIELDS",
    "DayRoutes",
    "PlanResult",
    "default_time_limit_s",
    "distance_matrix_m",
    "draw_plan",
    "features_to_check",
    "parse_lonlat",
    "parse_statuses",
    "plan_file",
    "plan_visits",
    "solve_routes",
    "write_csv",
    "write_gpx",
    "write_plan",
]
