"""Fixtures of the plan tests: one solved plan of the shared inventory, and the yardsticks
(a nearest-neighbour tour, a compactness measure) the solver's plans are held to."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from rampgis.synth.inventory import DEFAULT_CENTRE_LONLAT

#: Solver seconds per try in the tests.
TEST_TIME_LIMIT_S = 1.0


def nn_tour_length_m(dist: np.ndarray, *, per_day: int, hours_per_day: float,
                     minutes_per_ramp: float, speed_kmh: float) -> tuple[float, int]:
    """Nearest-neighbour chaining on *dist* (node 0 the start): from the start, go to the
    nearest unvisited ramp that still lets the day end in time and within capacity;
    when none does, drive back and start a new day. Returns (metres, days)."""
    speed_mmin = speed_kmh * 1000 / 60
    left = set(range(1, len(dist)))
    total, days = 0.0, 0
    while left:
        days += 1
        at, clock, n = 0, 0.0, 0
        while left and n < per_day:
            ok = [j for j in left
                  if clock + (dist[at, j] + dist[j, 0]) / speed_mmin + minutes_per_ramp
                  <= hours_per_day * 60]
            if not ok:
                break
            j = min(ok, key=lambda k: dist[at, k])
            clock += dist[at, j] / speed_mmin + minutes_per_ramp
            total += dist[at, j]
            left.discard(j)
            at, n = j, n + 1
        assert n, "a ramp does not fit a day alone"
        total += dist[at, 0]
    return total, days


def mean_centroid_distance(xy: np.ndarray, labels: np.ndarray) -> float:
    """Compactness of a split: mean distance of each point to its group's centroid."""
    out = 0.0
    for g in np.unique(labels):
        pts = xy[labels == g]
        out += float(np.hypot(*(pts - pts.mean(axis=0)).T).sum())
    return out / len(xy)


def random_split_compactness(xy: np.ndarray, labels: np.ndarray, *, n: int = 30,
                             seed: int = 0) -> float:
    """Mean :func:`mean_centroid_distance` of *n* random splits with the same group sizes."""
    rng = np.random.default_rng(seed)
    return float(np.mean([mean_centroid_distance(xy, rng.permutation(labels))
                          for _ in range(n)]))


@pytest.fixture(scope="session")
def start_lonlat() -> tuple[float, float]:
    return DEFAULT_CENTRE_LONLAT


@pytest.fixture(scope="session")
def city_ramps(city_gpkg_master):
    from rampgis.gis.read import read_ramps

    return read_ramps(city_gpkg_master)


@pytest.fixture(scope="session")
def plan60(city_ramps, start_lonlat):
    """The default plan (25 a day, 7 h, 15 min, 25 km/h) of the 60-ramp inventory."""
    from rampgis.plan import plan_visits

    return plan_visits(city_ramps, start_lonlat, time_limit_s=TEST_TIME_LIMIT_S)


@pytest.fixture(scope="session")
def plan60_small_days(city_ramps, start_lonlat):
    """The same ramps at 8 a day: 7 days."""
    from rampgis.plan import plan_visits

    return plan_visits(city_ramps, start_lonlat, per_day=8, time_limit_s=TEST_TIME_LIMIT_S)


def _needing(ramps, statuses=("non_compliant", "review", "qc_failed")) -> set[str]:
    return set(ramps.loc[ramps["status"].isin(statuses), "ramp_id"].astype(str))


def _legs_m(result) -> list[np.ndarray]:
    """Per route, the leg lengths (metres, detour included) from its geometry."""
    unit_m = float(result.crs.axis_info[0].unit_conversion_factor)
    f = result.params["detour_factor"]
    out = []
    for g in result.routes.geometry:
        c = np.asarray(g.coords)
        out.append(np.hypot(*np.diff(c, axis=0).T) * unit_m * f)
    return out


@pytest.fixture(scope="session")
def yardsticks() -> SimpleNamespace:
    """The helpers above: ``nn_tour_length_m``, ``mean_centroid_distance``,
    ``random_split_compactness``, ``needing`` (ramp ids of statuses), ``legs_m``."""
    return SimpleNamespace(nn_tour_length_m=nn_tour_length_m,
                           mean_centroid_distance=mean_centroid_distance,
                           random_split_compactness=random_split_compactness,
                           needing=_needing, legs_m=_legs_m, time_limit_s=TEST_TIME_LIMIT_S)
