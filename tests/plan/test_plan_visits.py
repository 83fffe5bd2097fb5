"""plan_visits: each needing ramp once, days within their limits, compact days, short routes."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from shapely.geometry import MultiPoint

from rampgis.errors import CRSError, InputDataError, RampgisError
from rampgis.plan import (
    DEFAULT_STATUSES,
    PlanResult,
    distance_matrix_m,
    features_to_check,
    parse_lonlat,
    parse_statuses,
    plan_visits,
    solve_routes,
)
from rampgis.rules import FEATURES


def _check_plan(result: PlanResult, ramps, statuses, per_day, hours_per_day,
                minutes_per_ramp, speed_kmh, yardsticks) -> None:
    """Every invariant a plan must keep."""
    v = result.visits
    want = yardsticks.needing(ramps, statuses)
    # each needing ramp exactly once, nothing else
    assert sorted(v["ramp_id"]) == sorted(want)
    assert v["ramp_id"].is_unique
    # days numbered 1..D, each with visit_order 1..n
    assert sorted(v["day"].unique()) == list(range(1, result.n_days + 1))
    for day, g in v.groupby("day"):
        assert g["visit_order"].tolist() == list(range(1, len(g) + 1))
        assert len(g) <= per_day
        route = result.routes[result.routes["day"] == day].iloc[0]
        assert route["n_ramps"] == len(g)
    # time: recomputed from the route geometry, independently of the code under test
    for legs, r in zip(yardsticks.legs_m(result), result.routes.itertuples(), strict=True):
        drive_min = legs.sum() / (speed_kmh * 1000 / 60)
        minutes = drive_min + r.n_ramps * minutes_per_ramp
        assert minutes <= hours_per_day * 60 + 1e-6
        assert r.duration_min == pytest.approx(minutes, abs=0.02)
        assert r.length_m == pytest.approx(legs.sum(), abs=0.2)
        assert len(legs) == r.n_ramps + 1
    # the visits' legs are the route's legs (without the drive back)
    for legs, (_, g) in zip(yardsticks.legs_m(result), v.groupby("day"), strict=True):
        assert np.allclose(g["dist_from_prev_m"], legs[:-1], atol=0.1)


def test_default_plan_keeps_every_rule(plan60, city_ramps, yardsticks):
    _check_plan(plan60, city_ramps, DEFAULT_STATUSES, 25, 7.0, 15.0, 25.0, yardsticks)
    n = len(yardsticks.needing(city_ramps))
    assert plan60.n_days == math.ceil(n / 25)  # the minimum: time does not bind here
    assert plan60.solver["status"] in ("ROUTING_SUCCESS", "ROUTING_OPTIMAL",
                                       "ROUTING_PARTIAL_SUCCESS_LOCAL_OPTIMUM_NOT_REACHED")
    assert plan60.visits.crs == city_ramps.crs == plan60.routes.crs
    assert list(plan60.visits.geometry.geom_type.unique()) == ["Point"]
    assert list(plan60.routes.geometry.geom_type.unique()) == ["LineString"]


def test_visit_points_are_outline_centroids(plan60, city_ramps):
    by_id = city_ramps.set_index("ramp_id").geometry
    for v in plan60.visits.itertuples():
        c = by_id[v.ramp_id].centroid
        assert v.geometry.distance(c) < 1e-6


def test_routes_start_and_end_at_the_start(plan60):
    for g in plan60.routes.geometry:
        assert g.coords[0] == pytest.approx(plan60.start_xy)
        assert g.coords[-1] == pytest.approx(plan60.start_xy)


def test_small_days_keep_the_rules_and_use_the_minimum(plan60_small_days, city_ramps,
                                                       yardsticks):
    _check_plan(plan60_small_days, city_ramps, DEFAULT_STATUSES, 8, 7.0, 15.0, 25.0,
                yardsticks)
    assert plan60_small_days.n_days == math.ceil(len(yardsticks.needing(city_ramps)) / 8)


@pytest.mark.parametrize("fixture,most", [("plan60", 0.85), ("plan60_small_days", 0.55)])
def test_days_are_geographically_compact(fixture, most, request, yardsticks):
    """Mean distance to the day's centroid, over that of random splits into the same day
    sizes: two halves of a square give about 0.78, seven sectors about 0.4."""
    res = request.getfixturevalue(fixture)
    xy = np.column_stack([res.visits.geometry.x, res.visits.geometry.y])
    labels = res.visits["day"].to_numpy()
    got = yardsticks.mean_centroid_distance(xy, labels)
    rand = yardsticks.random_split_compactness(xy, labels)
    assert got < most * rand, (got, rand)


@pytest.mark.parametrize("fixture", ["plan60", "plan60_small_days"])
def test_days_hardly_overlap(fixture, request):
    """The convex hulls of the days' ramps overlap by under 15 % of their area (even days
    cost a little overlap: 0-10 % on this inventory, depending on how far the
    time-limited search gets)."""
    res = request.getfixturevalue(fixture)
    hulls = [MultiPoint(list(g.geometry)).convex_hull for _, g in res.visits.groupby("day")]
    overlap = sum(a.intersection(b).area for i, a in enumerate(hulls) for b in hulls[i + 1:])
    assert overlap < 0.15 * sum(h.area for h in hulls)


@pytest.mark.parametrize("fixture,per_day", [("plan60", 25), ("plan60_small_days", 8)])
def test_total_route_not_longer_than_nearest_neighbour(fixture, per_day, request,
                                                       yardsticks):
    res = request.getfixturevalue(fixture)
    xy = np.column_stack([res.visits.geometry.x, res.visits.geometry.y])
    dist = distance_matrix_m(np.vstack([res.start_xy, xy]))
    nn_m, nn_days = yardsticks.nn_tour_length_m(dist, per_day=per_day, hours_per_day=7.0,
                                                minutes_per_ramp=15.0, speed_kmh=25.0)
    assert res.total_length_m <= nn_m + 1.0
    assert res.n_days <= nn_days


def test_time_binds_more_days_than_capacity(city_ramps, start_lonlat, yardsticks):
    """Short days: the time dimension, not the capacity, sets the number of days."""
    res = plan_visits(city_ramps, start_lonlat, per_day=25, hours_per_day=2.0,
                      minutes_per_ramp=20.0, speed_kmh=10.0,
                      time_limit_s=yardsticks.time_limit_s)
    _check_plan(res, city_ramps, DEFAULT_STATUSES, 25, 2.0, 20.0, 10.0, yardsticks)
    n = len(yardsticks.needing(city_ramps))
    assert res.n_days >= math.ceil(n * 20 / 120) > math.ceil(n / 25)
    assert res.routes["n_ramps"].max() <= 6  # 6 x 20 min fill 2 h without driving


def test_days_grow_until_the_solver_finds_a_plan():
    """Four ramps 10 km out in four directions, 45-min days: one ramp a day, found by
    offering 1, 2, 3 then 4 days."""
    xy = np.array([[0, 0], [10_000, 0], [0, 10_000], [-10_000, 0], [0, -10_000]], float)
    sol = solve_routes(distance_matrix_m(xy, detour_factor=1.0), per_day=25,
                       hours_per_day=0.75, minutes_per_ramp=10, speed_kmh=60,
                       time_limit_s=0.5)
    assert sorted(map(tuple, sol.days)) == [(1,), (2,), (3,), (4,)]
    assert [k for k, _ in sol.attempts] == [1, 2, 3, 4]
    assert sol.n_days_offered == 4


def test_ramp_out_of_a_days_reach_is_an_input_error():
    xy = np.array([[0, 0], [1_000, 0], [40_000, 0]], float)
    with pytest.raises(InputDataError, match=r"ramp_b cannot be visited in one day"):
        solve_routes(distance_matrix_m(xy), per_day=5, hours_per_day=1.0,
                     minutes_per_ramp=15, speed_kmh=25, time_limit_s=0.5,
                     names=["ramp_a", "ramp_b"])


def test_only_requested_statuses_are_visited(city_ramps, start_lonlat, yardsticks):
    res = plan_visits(city_ramps, start_lonlat, statuses="non_compliant",
                      time_limit_s=yardsticks.time_limit_s)
    assert set(res.visits["status"]) == {"non_compliant"}
    assert set(res.visits["ramp_id"]) == yardsticks.needing(city_ramps, ("non_compliant",))
    compliant = yardsticks.needing(city_ramps, ("compliant",))
    assert compliant and not compliant & set(res.visits["ramp_id"])


def test_compliant_only_when_asked(plan60, city_ramps, start_lonlat, yardsticks):
    assert "compliant" not in set(plan60.visits["status"])
    res = plan_visits(city_ramps, start_lonlat, statuses=["compliant"],
                      time_limit_s=yardsticks.time_limit_s)
    assert set(res.visits["ramp_id"]) == yardsticks.needing(city_ramps, ("compliant",))
    assert (res.visits["features_to_check"] == "").all()


# ------------------------------------------------------------------ features_to_check


def _row(city_ramps, status):
    return city_ramps[city_ramps["status"] == status].iloc[0].copy()


def test_features_of_qc_failed_are_the_whole_form(city_ramps, plan60):
    assert features_to_check(_row(city_ramps, "qc_failed")) == list(FEATURES)
    qc = plan60.visits[plan60.visits["status"] == "qc_failed"]
    assert len(qc) and (qc["features_to_check"] == ",".join(FEATURES)).all()


def test_features_failed_plus_unmeasured(city_ramps):
    """A compliant ramp made to fail A (beyond the margin) and to lose B and K values."""
    row = _row(city_ramps, "compliant")
    assert features_to_check(row) == []
    row["A1"], row["A_pass"], row["failed_features"] = 12.0, 0, "A"
    row["status"] = "non_compliant"
    for k in ("B1", "B2", "B3"):
        row[k] = float("nan")
    row["B_pass"] = None
    row["K1"] = float("nan")
    row["K_pass"] = None
    assert features_to_check(row) == ["A", "B", "K"]


def test_features_review_within_margin(city_ramps):
    """A value within 5 % of its limit (caltrans: A max 7.7 %) is to be checked."""
    row = _row(city_ramps, "compliant")
    row["A2"] = 7.6
    assert features_to_check(row) == ["A"]


def test_features_failed_column_always_kept(city_ramps):
    row = _row(city_ramps, "compliant")
    row["failed_features"] = "G"
    row["status"] = "non_compliant"
    assert features_to_check(row) == ["G"]


def test_optional_unmeasured_feature_not_listed(city_ramps):
    """M and N are optional under caltrans: compliant ramps lack them and need nothing."""
    row = _row(city_ramps, "compliant")
    for k in ("M1", "M2", "N1", "N2"):
        row[k] = float("nan")
    row["M_pass"] = row["N_pass"] = None
    assert features_to_check(row) == []


def test_visits_carry_failed_features(plan60, city_ramps):
    by_id = city_ramps.set_index("ramp_id")
    for v in plan60.visits.itertuples():
        failed = {f for f in str(by_id.loc[v.ramp_id, "failed_features"]).split(",") if f}
        check = set(v.features_to_check.split(",")) if v.features_to_check else set()
        assert failed <= check
        assert check <= set(FEATURES)
        if v.status != "compliant":
            assert check, v


# ------------------------------------------------------------------ CRS and start


def test_feet_crs_gives_the_same_distances(city_ramps, start_lonlat, yardsticks):
    """EPSG:2226 (US survey feet): lengths stay metres."""
    ft = city_ramps.to_crs("EPSG:2226")
    res = plan_visits(ft, start_lonlat, time_limit_s=yardsticks.time_limit_s)
    _check_plan(res, ft, DEFAULT_STATUSES, 25, 7.0, 15.0, 25.0, yardsticks)
    assert res.crs.equals(ft.crs)
    legs = res.visits["dist_from_prev_m"].to_numpy()
    m = plan_visits(city_ramps, start_lonlat, time_limit_s=yardsticks.time_limit_s)
    # the same pair of ramps is the same number of metres apart in either CRS
    k = int(np.flatnonzero(m.visits["visit_order"].to_numpy() >= 2)[0])
    a, b = m.visits.iloc[k - 1], m.visits.iloc[k]
    assert a.day == b.day and a.visit_order + 1 == b.visit_order
    fa = ft.set_index("ramp_id").geometry[a.ramp_id].centroid
    fb = ft.set_index("ramp_id").geometry[b.ramp_id].centroid
    d_m = fa.distance(fb) * 0.3048006096 * 1.3
    assert d_m == pytest.approx(b.dist_from_prev_m, rel=1e-3, abs=0.2)
    assert legs.max() < 2000  # metres, not feet
    assert res.total_length_m == pytest.approx(m.total_length_m, rel=0.15)


def test_geographic_crs_refused(city_ramps, start_lonlat):
    with pytest.raises(CRSError, match="not projected"):
        plan_visits(city_ramps.to_crs("EPSG:4326"), start_lonlat, time_limit_s=0.5)


def test_far_start_warns_and_goes_on(city_ramps, caplog, yardsticks):
    """A start 220 km away (at 120 km/h the days still fit): a warning, then the plan."""
    with caplog.at_level(logging.WARNING, logger="rampgis"):
        res = plan_visits(city_ramps, (-121.74, 40.53), speed_kmh=120.0, hours_per_day=10,
                          time_limit_s=yardsticks.time_limit_s)
    assert any("km from the nearest ramp" in r.getMessage() for r in caplog.records)
    assert res.warnings and "km from the nearest ramp" in res.warnings[0]
    assert len(res.visits) == len(yardsticks.needing(city_ramps))


def test_no_ramp_needing_a_visit_is_an_empty_plan(city_ramps, start_lonlat):
    only_ok = city_ramps[city_ramps["status"] == "compliant"]
    res = plan_visits(only_ok, start_lonlat, time_limit_s=0.5)
    assert res.n_visits == 0 and res.n_days == 0 and res.total_length_m == 0
    assert "no ramp needs a visit" in res.lines()[0]
    assert list(res.visits.columns[:4]) == ["ramp_id", "visit_order", "day",
                                            "features_to_check"]


# ------------------------------------------------------------------ bad values


@pytest.mark.parametrize("text,match", [
    ("abc", "not two numbers"), ("1,2,3", "not two numbers"), ("", "not two numbers"),
    ("38.5,-121.7", r"not two numbers|\[-90, 90\]"), ("-121.7,95", r"\[-90, 90\]"),
    ("nan,1", "not finite"),
])
def test_bad_start(text, match):
    with pytest.raises(InputDataError, match=match):
        parse_lonlat(text)


def test_swapped_start_is_refused():
    with pytest.raises(InputDataError, match="LON first"):
        parse_lonlat("38.5449,-121.7405")


def test_good_start():
    assert parse_lonlat(" -121.7405, 38.5449 ") == (-121.7405, 38.5449)


def test_statuses():
    assert parse_statuses(None) == DEFAULT_STATUSES
    assert parse_statuses("review, non-compliant,review") == ("review", "non_compliant")
    with pytest.raises(InputDataError, match=r"unknown status 'failed'.*qc_failed"):
        parse_statuses("review,failed")
    with pytest.raises(InputDataError, match="no status"):
        parse_statuses(" , ")


@pytest.mark.parametrize("kw,match", [
    ({"per_day": 0}, "--per-day"), ({"per_day": -3}, "--per-day"),
    ({"per_day": 2.5}, "--per-day"), ({"hours_per_day": 0}, "--hours-per-day"),
    ({"hours_per_day": 30}, "--hours-per-day"), ({"minutes_per_ramp": -1}, "--minutes"),
    ({"minutes_per_ramp": 500}, "longer than a day"), ({"speed_kmh": 0}, "--speed-kmh"),
    ({"detour_factor": 0.5}, "--detour-factor"), ({"time_limit_s": 0}, "--time-limit-s"),
])
def test_bad_parameters(city_ramps, start_lonlat, kw, match):
    with pytest.raises(InputDataError, match=match) as info:
        plan_visits(city_ramps, start_lonlat, **kw)
    assert isinstance(info.value, RampgisError) and isinstance(info.value, ValueError)


def test_days_are_even_by_default_and_uneven_without_the_penalty(city_ramps, start_lonlat):
    from rampgis.plan import plan_visits

    even = plan_visits(city_ramps, start_lonlat, time_limit_s=2)
    sizes = even.routes["n_ramps"].astype(int).tolist()
    assert max(sizes) - min(sizes) <= 1, sizes
    free = plan_visits(city_ramps, start_lonlat, time_limit_s=2, balance_penalty_m=0)
    assert free.n_days == even.n_days
    # without it the solver packs days full: 25 + 25 + the rest
    assert max(free.routes["n_ramps"].astype(int)) == 25
