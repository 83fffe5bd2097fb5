"""Fixtures of the plan tests: one solved plan of the shared inventory, and the yardsticks
(a nearest-neighbour tour, a compactness measure) the solver's plans are held to."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from rampgis.plan.baseline import (
    mean_centroid_distance,
    nearest_neighbour_days,
    random_split_compactness,
    tour_length_m,
)
from rampgis.synth.inventory import DEFAULT_CENTRE_LONLAT

#: Solver seconds per try in the tests.
TEST_TIME_LIMIT_S = 1.0


def nn_tour_length_m(dist: np.ndarray, *, per_day: int, hours_per_day: float,
                     minutes_per_ramp: float, speed_kmh: float) -> tuple[float, int]:
    """(metres, days) of the nearest-neighbour baseline on *dist* (node 0 the start)."""
    days = nearest_neighbour_days(dist, per_day=per_day, hours_per_day=hours_per_day,
                                  minutes_per_ramp=minutes_per_ramp, speed_kmh=speed_kmh)
    return tour_length_m(dist, days), len(days)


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
