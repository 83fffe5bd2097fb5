"""Yardsticks of a field-visit plan: a nearest-neighbour baseline and how compact days are.

The routing solver (:mod:`rampgis.plan.solve`) is judged against these, in the tests
and in ``bench/bench_plan.py``:

* :func:`nearest_neighbour_days`: from the start, drive to the nearest ramp not yet
  visited that still lets the day end in time and within its capacity; when none does,
  drive back and start a new day;
* :func:`tour_length_m`: the length of such days, start to start;
* :func:`compactness`: the mean distance of a ramp to its day's centroid
  (:func:`mean_centroid_distance`) over that of random splits into days of the same
  sizes (1 = no better than random, smaller = more compact);
* :func:`hull_overlap`: the share of the days' convex-hull area another day shares.

Examples
--------
>>> import numpy as np
>>> xy = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [10.0, 0.0], [11.0, 0.0]])
>>> dist = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
>>> nearest_neighbour_days(dist, per_day=2, hours_per_day=1.0, minutes_per_ramp=1.0,
...                        speed_kmh=1.0)
[[1, 2], [3, 4]]
>>> tour_length_m(dist, [[1, 2], [3, 4]])
26.0
"""

from __future__ import annotations

import numpy as np

from rampgis.errors import InputDataError

__all__ = ["nearest_neighbour_days", "tour_length_m", "mean_centroid_distance",
           "random_split_compactness", "compactness", "hull_overlap"]


def nearest_neighbour_days(dist: np.ndarray, *, per_day: int, hours_per_day: float,
                           minutes_per_ramp: float, speed_kmh: float) -> list[list[int]]:
    """Nearest-neighbour chaining of the ramps (nodes 1 ... n; node 0 the start) into days.

    Raises
    ------
    InputDataError
        If a ramp does not fit a day alone.
    """
    speed_mmin = speed_kmh * 1000 / 60
    left = set(range(1, len(dist)))
    days = []
    while left:
        at, clock, day = 0, 0.0, []
        while left and len(day) < per_day:
            ok = [j for j in left
                  if clock + (dist[at, j] + dist[j, 0]) / speed_mmin + minutes_per_ramp
                  <= hours_per_day * 60]
            if not ok:
                break
            j = min(ok, key=lambda k: dist[at, k])
            clock += dist[at, j] / speed_mmin + minutes_per_ramp
            left.discard(j)
            day.append(j)
            at = j
        if not day:
            raise InputDataError("a ramp does not fit a day alone")
        days.append(day)
    return days


def tour_length_m(dist: np.ndarray, days: list[list[int]]) -> float:
    """Total length of *days*, each from the start (node 0) through its ramps and back."""
    return float(sum(dist[0, d[0]] + sum(dist[a, b] for a, b in zip(d, d[1:], strict=False))
                     + dist[d[-1], 0] for d in days))


def mean_centroid_distance(xy: np.ndarray, labels: np.ndarray) -> float:
    """Mean distance of each point to the centroid of its group (its day)."""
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


def compactness(xy: np.ndarray, labels: np.ndarray, *, n: int = 30, seed: int = 0) -> float:
    """:func:`mean_centroid_distance` over :func:`random_split_compactness`."""
    return mean_centroid_distance(xy, labels) / random_split_compactness(xy, labels, n=n,
                                                                         seed=seed)


def hull_overlap(xy: np.ndarray, labels: np.ndarray) -> float:
    """Share of the days' summed convex-hull area that is shared with another day."""
    from shapely.geometry import MultiPoint

    hulls = [MultiPoint(xy[labels == g]).convex_hull for g in np.unique(labels)]
    area = sum(h.area for h in hulls)
    inter = sum(a.intersection(b).area for i, a in enumerate(hulls) for b in hulls[i + 1:])
    return inter / area if area else 0.0
