"""Speed of one ramp end to end: geometry (Algorithm 1, corners, QC) + measurement.

Prints, for synthetic labeled crops of about 10 k, 50 k and 100 k points, the best of
``--repeat`` runs of ``analyze_ramp`` and of ``measure_ramp``, their total, and the
same with the paper's corner method as the baseline run in this process.

Run: ``python bench/bench_ramp_speed.py [--repeat 3]``
"""

from __future__ import annotations

import argparse
import time

from rampgis.geometry import GeometryParams, analyze_ramp
from rampgis.measure import measure_ramp
from rampgis.synth import sample_ramp_crop

SIZES = (10_000, 50_000, 100_000)


def crop_of_size(n_points: int, seed: int = 4):
    """A synthetic crop with about *n_points* points (density scaled to fit)."""
    ramp, _ = sample_ramp_crop(seed=seed, density_pts_m2=1500.0)
    density = 1500.0 * n_points / len(ramp.xyz_m)
    return sample_ramp_crop(seed=seed, density_pts_m2=density)[0]


def best_of(fn, repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per cell (best is shown)")
    args = ap.parse_args()
    methods = {"planes (default)": GeometryParams(), "paper": GeometryParams(corner_method="paper")}
    print(f"{'points':>8} {'corners':>17} {'geometry s':>11} {'measure s':>10} {'total s':>8}"
          f" {'vs paper':>9}")
    for size in SIZES:
        ramp = crop_of_size(size)
        totals = {}
        for name, params in methods.items():
            t_geom, geom = best_of(lambda p=params, r=ramp: analyze_ramp(r, p), args.repeat)
            t_meas, _ = best_of(
                lambda g=geom, r=ramp: measure_ramp(r.xyz_m, g.corners_m, labels=r.labels),
                args.repeat,
            )
            totals[name] = (t_geom, t_meas, t_geom + t_meas)
        base = totals["paper"][2]
        for name, (tg, tm, tt) in totals.items():
            print(f"{len(ramp.xyz_m):>8} {name:>17} {tg:>11.3f} {tm:>10.3f} {tt:>8.3f}"
                  f" {tt / base:>8.2f}x")


if __name__ == "__main__":
    main()
