"""``rampgis plan``: OR-Tools routes against a nearest-neighbour baseline, by inventory size.

For each size (default 60, 200 and 500 ramps) a synthetic inventory
(:func:`rampgis.synth.inventory.synthetic_inventory`, a street grid near Davis, CA,
EPSG:32610) is planned from its centre with the defaults (25 ramps and 7 h a day, 15 min
a ramp, 25 km/h, detour factor 1.3) by :func:`rampgis.plan.plan_visits`, with the solver
time limit given (default: :func:`rampgis.plan.default_time_limit_s`, 0.05 s a ramp).

The baseline chains nearest neighbours on the same distance matrix: from the start, the
nearest unvisited ramp that still lets the day end in time and within capacity; when
none does, back to the start and a new day.

Printed per size: ramps visited, solver time limit, days (lower bound, solver, baseline),
total route km (solver, baseline, ratio), compactness (mean distance of a ramp to its
day's centroid over that of random splits into the same day sizes; lower is more
compact, 1 is random) for both, the convex-hull overlap of the solver's days (share of
their area) and the wall seconds of ``plan_visits``.

Usage::

    python bench/bench_plan.py [--sizes 60 200 500] [--time-limit-s S] [--seed 0]
                               [--map docs/plan_map.png]

``--map`` also draws the plan of the first size to that PNG (the README's figure).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from rampgis.plan.baseline import compactness, hull_overlap, nearest_neighbour_days, tour_length_m
from rampgis.synth.inventory import DEFAULT_CENTRE_LONLAT


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[60, 200, 500])
    ap.add_argument("--time-limit-s", type=float, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--map", type=Path, default=None)
    args = ap.parse_args()

    from rampgis.gis.read import read_ramps
    from rampgis.plan import distance_matrix_m, draw_plan, plan_visits
    from rampgis.synth.inventory import synthetic_inventory, template_results

    t0 = time.perf_counter()
    templates = template_results("EPSG:32610")
    print(f"templates: {time.perf_counter() - t0:.1f} s")
    defaults = {"per_day": 25, "hours_per_day": 7.0, "minutes_per_ramp": 15.0,
                "speed_kmh": 25.0}
    head = (f"{'ramps':>5} {'visits':>6} {'limit s':>7} {'days lb/or/nn':>13} "
            f"{'km or':>7} {'km nn':>7} {'or/nn':>6} {'cmp or':>6} {'cmp nn':>6} "
            f"{'overlap':>7} {'wall s':>6}")
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for k, n in enumerate(args.sizes):
            path = synthetic_inventory(Path(d) / f"city_{n}.gpkg", n_ramps=n, seed=args.seed,
                                       templates=templates)
            ramps = read_ramps(path)
            t1 = time.perf_counter()
            res = plan_visits(ramps, DEFAULT_CENTRE_LONLAT, time_limit_s=args.time_limit_s,
                              **defaults)
            wall = time.perf_counter() - t1
            xy = np.column_stack([res.visits.geometry.x, res.visits.geometry.y])
            dist = distance_matrix_m(np.vstack([res.start_xy, xy]))
            base = nearest_neighbour_days(dist, **defaults)
            base_m = tour_length_m(dist, base)
            base_lab = np.empty(len(xy), dtype=int)
            for i, day in enumerate(base):
                base_lab[np.asarray(day) - 1] = i
            lab = res.visits["day"].to_numpy()
            lb = max(math.ceil(len(xy) / 25), math.ceil(len(xy) * 15 / 420))
            rows.append(
                f"{n:>5} {len(xy):>6} {res.params['time_limit_s']:>7.1f} "
                f"{f'{lb}/{res.n_days}/{len(base)}':>13} "
                f"{res.total_length_m / 1000:>7.2f} {base_m / 1000:>7.2f} "
                f"{res.total_length_m / base_m:>6.3f} {compactness(xy, lab):>6.3f} "
                f"{compactness(xy, base_lab):>6.3f} {hull_overlap(xy, lab):>7.3f} "
                f"{wall:>6.1f}")
            print(rows[-1], flush=True)
            if k == 0 and args.map is not None:
                draw_plan(res, args.map, ramps=ramps)
                print(f"map -> {args.map}")
    print()
    print(head)
    for r in rows:
        print(r)
    print("\nor: OR-Tools plan; nn: nearest-neighbour baseline (same distances); "
          "lb: lower bound of days; cmp: compactness (1 = random split); overlap: share of "
          "the days' convex-hull area shared with another day.")


if __name__ == "__main__":
    main()
