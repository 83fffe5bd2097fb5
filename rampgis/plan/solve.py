"""The routing model of a field-visit plan: a capacitated VRP with time windows per day.

Each *vehicle* of the model is one field day. It leaves the start point (the depot,
node 0), visits some ramps (nodes 1 ... n) and comes back. The model, built with
OR-Tools' routing solver (:mod:`ortools.constraint_solver.pywrapcp`):

* arc cost: the estimated driving distance in whole metres (:func:`distance_matrix_m`:
  straight line in the projected CRS times a detour factor);
* a ``ramps`` dimension: every ramp has demand 1, every day capacity ``per_day``;
* a ``time`` dimension in seconds: a leg from node *i* to *j* takes the drive
  (distance / speed, rounded **up** to the second) plus the service time at *i*
  (``minutes_per_ramp``; none at the start), and a day, return drive included, may last
  at most ``hours_per_day``; rounding up makes the solver's accounting an upper bound
  of the real-valued duration;
* a fixed cost per day used (larger than any route), so the solver uses as few days as
  it can.

The number of days offered starts at the lower bound (ramps / ``per_day`` and total
service time / day length, rounded up) and grows by one while the solver finds no
solution (first solution ``PARALLEL_CHEAPEST_INSERTION``, then guided local search until the time
limit).

OR-Tools is imported inside :func:`solve_routes`, so importing this module stays light.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rampgis.errors import InputDataError, PlanError

__all__ = ["DEFAULT_DETOUR_FACTOR", "DEFAULT_FIRST_SOLUTION", "DEFAULT_BALANCE_PENALTY_M",
           "DayRoutes",
           "distance_matrix_m", "travel_time_s", "min_days", "solve_routes"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Driving distance over straight-line distance. On a street grid the Manhattan distance
#: is on average 4/pi = 1.27 times the straight line (uniformly spread directions);
#: 1.3 is that, rounded up for the turns.
DEFAULT_DETOUR_FACTOR = 1.3

#: OR-Tools first-solution strategy (a name of ``routing_enums_pb2.FirstSolutionStrategy``).
DEFAULT_FIRST_SOLUTION = "PARALLEL_CHEAPEST_INSERTION"


@dataclass
class DayRoutes:
    """What :func:`solve_routes` returns.

    Attributes
    ----------
    days : list of list of int
        Per used day, the ramp nodes (1 ... n) in visit order; never an empty day.
    n_days_offered : int
        Vehicles (days) in the model that found the solution.
    attempts : list of (int, str)
        Days offered and the solver status of each try.
    objective : int
        Solver objective of the solution (metres plus fixed day costs).
    wall_s : float
        Seconds spent in the solver, all tries together.
    """

    days: list[list[int]] = field(default_factory=list)
    n_days_offered: int = 0
    attempts: list[tuple[int, str]] = field(default_factory=list)
    objective: int = 0
    wall_s: float = 0.0


#: Default cost (metres of driving) of each ramp a day falls short of an even share.
DEFAULT_BALANCE_PENALTY_M = 500.0


def distance_matrix_m(xy: np.ndarray, *, unit_m: float = 1.0,
                      detour_factor: float = DEFAULT_DETOUR_FACTOR) -> np.ndarray:
    """Estimated driving distances (metres) between all points.

    Parameters
    ----------
    xy : (n, 2) array
        Projected coordinates (start point first, by convention of this package).
    unit_m : float
        Metres per CRS unit (0.3048006 for US survey feet).
    detour_factor : float
        Driving over straight-line distance (>= 1).

    Returns
    -------
    (n, n) float array
        ``hypot(dx, dy) * unit_m * detour_factor``.
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    return d * float(unit_m) * float(detour_factor)


def travel_time_s(dist_m: np.ndarray | float, speed_kmh: float) -> np.ndarray | float:
    """Driving seconds over *dist_m* metres at *speed_kmh*."""
    return np.asarray(dist_m, dtype=float) / (float(speed_kmh) / 3.6)


def min_days(n_ramps: int, *, per_day: int, day_s: float, service_s: float) -> int:
    """Lower bound of the days needed: by capacity and by service time alone."""
    if n_ramps == 0:
        return 0
    by_capacity = math.ceil(n_ramps / per_day)
    by_time = math.ceil(n_ramps * service_s / day_s) if day_s > 0 else n_ramps
    return max(1, by_capacity, by_time)


def _status_name(code: int) -> str:
    from ortools.constraint_solver import routing_enums_pb2

    try:
        return routing_enums_pb2.RoutingSearchStatus.Value.Name(code)
    except (ValueError, AttributeError):  # pragma: no cover - other OR-Tools versions
        return str(code)


def _solve_once(dist: np.ndarray, time_s: np.ndarray, n_days: int, per_day: int,
                day_s: int, time_limit_s: float, first_solution: str,
                balance_penalty_m: int = 0) -> tuple[list[list[int]] | None, str, int]:
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    n_nodes = len(dist)
    manager = pywrapcp.RoutingIndexManager(n_nodes, n_days, 0)
    routing = pywrapcp.RoutingModel(manager)
    cost = routing.RegisterTransitMatrix(dist.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(cost)
    # any single day costs more than every arc together: fewer days always win
    routing.SetFixedCostOfAllVehicles(int(dist.max()) * n_nodes + 1)
    demand = routing.RegisterUnaryTransitVector([0] + [1] * (n_nodes - 1))
    routing.AddDimensionWithVehicleCapacity(demand, 0, [per_day] * n_days, True, "ramps")
    if balance_penalty_m > 0 and n_days > 1:
        # each day short of an even share of the ramps costs balance_penalty_m per ramp
        share = (n_nodes - 1) // n_days
        ramps_dim = routing.GetDimensionOrDie("ramps")
        for v in range(n_days):
            ramps_dim.SetCumulVarSoftLowerBound(routing.End(v), share, int(balance_penalty_m))
    transit = routing.RegisterTransitMatrix(time_s.tolist())
    routing.AddDimension(transit, 0, day_s, True, "time")

    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = getattr(routing_enums_pb2.FirstSolutionStrategy,
                                             first_solution)
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH)
    params.time_limit.FromMilliseconds(max(1, int(round(time_limit_s * 1000))))
    solution = routing.SolveWithParameters(params)
    status = _status_name(routing.status())
    if solution is None:
        return None, status, 0
    days = []
    for v in range(n_days):
        idx = routing.Start(v)
        nodes = []
        while not routing.IsEnd(idx):
            node = manager.IndexToNode(idx)
            if node != 0:
                nodes.append(int(node))
            idx = solution.Value(routing.NextVar(idx))
        if nodes:
            days.append(nodes)
    return days, status, int(solution.ObjectiveValue())


def solve_routes(dist_m: np.ndarray, *, per_day: int, hours_per_day: float,
                 minutes_per_ramp: float, speed_kmh: float, time_limit_s: float,
                 names: Sequence[str] | None = None,
                 first_solution: str = DEFAULT_FIRST_SOLUTION,
                 balance_penalty_m: float = DEFAULT_BALANCE_PENALTY_M) -> DayRoutes:
    """Group ramps into days and order each day, with OR-Tools' routing solver.

    Parameters
    ----------
    dist_m : (n + 1, n + 1) array
        Driving metres; node 0 is the start point, nodes 1 ... n the ramps.
    per_day : int
        Most ramps in a day (>= 1).
    hours_per_day : float
        Longest day, from leaving the start to coming back.
    minutes_per_ramp : float
        Time spent at each ramp.
    speed_kmh : float
        Driving speed.
    time_limit_s : float
        Solver time for each number of days tried.
    names : sequence of str, optional
        Ramp names (n of them) for error messages.
    first_solution : str
        OR-Tools first-solution strategy (:data:`DEFAULT_FIRST_SOLUTION`); guided local
        search improves it until the time limit.
    balance_penalty_m : float
        Cost, in metres of driving, of each ramp a day falls short of an even share
        (ramps // days); 0 lets days be as uneven as the shortest routes make them
        (e.g. 25 + 25 + 1). The default trades up to that much driving per ramp for
        days of similar size.

    Returns
    -------
    DayRoutes

    Raises
    ------
    InputDataError
        If a ramp cannot be visited even alone in one day (drive there, service, drive
        back longer than ``hours_per_day``).
    PlanError
        If the solver finds no solution even with one day per ramp.
    """
    dist_m = np.asarray(dist_m, dtype=float)
    n = len(dist_m) - 1
    out = DayRoutes()
    if n <= 0:
        return out
    day_s = int(math.floor(hours_per_day * 3600.0))
    service_s = int(round(minutes_per_ramp * 60.0))
    drive_s = np.ceil(travel_time_s(dist_m, speed_kmh)).astype(np.int64)
    np.fill_diagonal(drive_s, 0)
    time_s = drive_s + np.where(np.arange(n + 1) == 0, 0, service_s)[:, None]
    np.fill_diagonal(time_s, 0)
    alone_s = drive_s[0, 1:] + drive_s[1:, 0] + service_s
    worst = int(np.argmax(alone_s))
    if alone_s[worst] > day_s:
        name = names[worst] if names is not None else f"ramp {worst + 1}"
        raise InputDataError(
            f"{name} cannot be visited in one day: driving there and back from the start "
            f"({dist_m[0, worst + 1] / 1000:.1f} km each way at {speed_kmh:g} km/h) plus "
            f"{minutes_per_ramp:g} min at the ramp takes {alone_s[worst] / 3600:.1f} h, "
            f"more than --hours-per-day {hours_per_day:g}; give a nearer --start, a higher "
            "--speed-kmh or longer days")
    dist = np.rint(dist_m).astype(np.int64)
    np.fill_diagonal(dist, 0)
    k = min_days(n, per_day=per_day, day_s=day_s, service_s=service_s)
    t0 = time.perf_counter()
    while k <= n:
        days, status, objective = _solve_once(dist, time_s, k, per_day, day_s, time_limit_s,
                                              first_solution,
                                              int(round(balance_penalty_m)))
        out.attempts.append((k, status))
        log.debug("%d ramps in %d days: %s", n, k, status)
        if days is not None:
            out.days, out.n_days_offered, out.objective = days, k, objective
            out.wall_s = time.perf_counter() - t0
            log.info("%d ramps planned in %d days (%s, %.1f s)", n, len(days), status,
                     out.wall_s)
            return out
        log.info("no plan of %d ramps in %d days (%s); trying %d", n, k, status, k + 1)
        k += 1
    raise PlanError(f"the routing solver found no plan for {n} ramps, even with one day per "
                    f"ramp (tries: {out.attempts[:3]}...); raise --time-limit-s")
