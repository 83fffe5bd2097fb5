"""analyze_ramp: corner accuracy (plane edges vs the paper's hull), QC, speed, density.

Sections (run: ``python bench/bench_geometry.py [--synthetic N] [--no-real] [--timing]
[--density-table]``):

1. Synthetic crops (``rampgis.synth.crop.sample_ramp_crop``, 1500 pts/m², 3 mm noise):
   plan-view error of P1..P6 against the designed corners, inches, for each
   ``GeometryParams.corner_method`` ("planes", the default, and "paper"), QC passes,
   seconds per ramp (both methods in the same process).
2. ``--timing``: seconds of ``analyze_ramp`` on crops thinned to about 10 k, 50 k and
   100 k points (best of 3).
3. ``--density-table``: end-to-end measurement error (``measure_ramp`` on the corners
   of ``analyze_ramp``, QC ignored) against the truth at 100 ... 1500 pts/m²: the
   evidence for ``GeometryParams.min_density_pts_m2``.
4. The real labeled crops (``$RAMPGIS_REAL_DATA`` or ../shared/data/real_ramps): per
   crop points, density, corner angles, edge parallelism, QC reasons, seconds.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from rampgis.geometry import GeometryParams, analyze_ramp
from rampgis.io import read_tile
from rampgis.ramp import LabeledRamp
from rampgis.units import m_to_inches

NAMES = ("P1", "P2", "P3", "P4", "P5", "P6")
#: end-to-end targets of the issue: slopes in percent points, lengths in inches
TARGETS = {"slope": 0.15, "C": 0.5, "K": 0.5, "L": 1.5}


def _thinned(ramp: LabeledRamp, keep: float, seed: int = 0) -> LabeledRamp:
    mask = np.random.default_rng(seed).random(len(ramp.xyz_m)) < keep
    tile = ramp.tile
    sub = dataclasses.replace(tile, xyz_m=tile.xyz_m[mask], intensity=tile.intensity[mask],
                              classification=tile.classification[mask],
                              rgb=None if tile.rgb is None else tile.rgb[mask])
    return LabeledRamp.from_tile(sub, ramp_id=ramp.ramp_id)


def synthetic(n: int, methods: list[str]) -> None:
    from rampgis.synth.crop import sample_ramp_crop

    errs = {m: [] for m in methods}
    secs = {m: [] for m in methods}
    passed = {m: 0 for m in methods}
    for seed in range(n):
        ramp, truth = sample_ramp_crop(seed=seed)
        tc = np.array([truth.corners[k] for k in NAMES])
        line = f"seed {seed:2d} {len(ramp.xyz_m):6d} pts"
        for m in methods:
            t = time.perf_counter()
            g = analyze_ramp(ramp, GeometryParams(corner_method=m))
            secs[m].append(time.perf_counter() - t)
            errs[m].append(m_to_inches(np.linalg.norm(g.corners_m[:, :2] - tc[:, :2], axis=1)))
            passed[m] += g.qc.passed
            line += (f" | {m} {secs[m][-1]:4.2f} s err in "
                     + " ".join(f"{e:5.1f}" for e in errs[m][-1])
                     + (" qc=pass" if g.qc.passed else f" qc=FAIL {g.qc.reasons}"))
        print(line)
    print(f"\nsynthetic ramps: {n} (1500 pts/m2, 3 mm noise), plan error of the corners, in")
    print(f"{'method':8s} {'stat':5s} " + " ".join(f"{k:>6}" for k in NAMES)
          + "  P1-P4   QC pass  s/ramp")
    for m in methods:
        e = np.array(errs[m])
        for stat, f in (("mean", np.nanmean), ("max", np.nanmax)):
            print(f"{m:8s} {stat:5s} " + " ".join(f"{v:6.2f}" for v in f(e, axis=0))
                  + f" {f(e[:, :4]):6.2f}   {passed[m]:3d}/{n:<3d} {np.mean(secs[m]):6.2f}")
    if len(methods) > 1:
        base = methods[-1]
        for m in methods[:-1]:
            print(f"time {m} / {base}: {np.mean(secs[m]) / np.mean(secs[base]):.2f}")


def timing(sizes=(10_000, 50_000, 100_000), repeats: int = 3) -> None:
    from rampgis.synth.crop import sample_ramp_crop

    print(f"\nanalyze_ramp seconds (best of {repeats}) on thinned synthetic crops")
    print(f"{'points':>8} " + " ".join(f"{m:>8}" for m in ("planes", "paper")))
    ramp, _ = sample_ramp_crop(seed=3, density_pts_m2=1500.0)
    for size in sizes:
        sub = _thinned(ramp, min(1.0, size / len(ramp.xyz_m)))
        cells = []
        for m in ("planes", "paper"):
            best = np.inf
            for _ in range(repeats):
                t = time.perf_counter()
                analyze_ramp(sub, GeometryParams(corner_method=m))
                best = min(best, time.perf_counter() - t)
            cells.append(best)
        print(f"{len(sub.xyz_m):8d} " + " ".join(f"{c:8.2f}" for c in cells))


def density_table(n: int, densities=(100, 200, 300, 500, 1000, 1500)) -> None:
    from rampgis.measure import measure_ramp
    from rampgis.rules import SUBFEATURES
    from rampgis.synth.crop import sample_ramp_crop

    groups = {"A": "slope", "B": "slope", "D": "slope", "E": "slope", "I": "slope",
              "J": "slope", "C": "C", "K": "K", "L": "L"}
    print(f"\nend-to-end MAE vs density ({n} seeds from 1000; QC ignored; targets "
          f"slopes {TARGETS['slope']} pct, C/K {TARGETS['C']} in, L {TARGETS['L']} in)")
    print(f"{'pts/m2':>7} " + " ".join(f"{g:>6}" for g in groups) + "  P1-P4 in  density  meets")
    for dens in densities:
        err = {g: [] for g in groups}
        cerr, dens_est = [], []
        for seed in range(1000, 1000 + n):
            ramp, truth = sample_ramp_crop(seed=seed, density_pts_m2=float(dens))
            g = analyze_ramp(ramp)
            dens_est.append(g.qc.density_pts_m2)
            tc = np.array([truth.corners[k] for k in NAMES])
            cerr.append(m_to_inches(np.linalg.norm(g.corners_m[:4, :2] - tc[:4, :2], axis=1)))
            if not np.isfinite(g.corners_m[:4]).all():
                continue
            m = measure_ramp(ramp.xyz_m, g.corners_m, labels=ramp.labels)
            for k in SUBFEATURES:
                tv, mv = truth.values.get(k), m.values.get(k)
                if k[0] in groups and tv is not None and mv is not None:
                    err[k[0]].append(abs(mv - tv))
        mae = {k: float(np.mean(v)) if v else np.nan for k, v in err.items()}
        ok = all(mae[k] <= TARGETS[groups[k]] for k in groups if np.isfinite(mae[k]))
        print(f"{dens:7d} " + " ".join(f"{mae[k]:6.2f}" for k in groups)
              + f"  {np.nanmean(cerr):8.2f}  {np.nanmedian(dens_est):7.0f}  "
              + ("yes" if ok else "no"))


def real(methods: list[str]) -> None:
    folder = Path(os.environ.get("RAMPGIS_REAL_DATA", Path(__file__).resolve().parents[1].parent
                                 / "shared" / "data" / "real_ramps"))
    paths = sorted(folder.glob("*.las"))
    if not paths:
        print(f"\n(no real crops in {folder})")
        return
    for m in methods:
        params = GeometryParams(corner_method=m)
        print(f"\nreal crops, corner_method={m}")
        print(f"{'crop':40s} {'points':>7} {'pts/m2':>7} {'angles P1..P4 deg':>22} "
              f"{'par':>5} {'s':>5}  QC")
        n_pass = 0
        for p in paths:
            ramp = LabeledRamp.from_tile(read_tile(p))
            t = time.perf_counter()
            g = analyze_ramp(ramp, params)
            dt = time.perf_counter() - t
            q = g.qc
            n_pass += q.passed
            ang = " ".join(f"{a:5.1f}" for a in q.corner_angles_deg)
            print(f"{p.stem[:40]:40s} {len(ramp.xyz_m):7d} {q.density_pts_m2:7.0f} {ang:>22} "
                  f"{q.edge_parallelism_deg:5.1f} {dt:5.2f}  "
                  + ("pass" if q.passed else "; ".join(q.reasons)))
        print(f"real crops: {len(paths)}, QC passed {n_pass} ({m})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--synthetic", type=int, default=20)
    ap.add_argument("--methods", nargs="+", default=["planes", "paper"])
    ap.add_argument("--no-real", action="store_true")
    ap.add_argument("--timing", action="store_true")
    ap.add_argument("--density-table", type=int, default=0, metavar="SEEDS",
                    help="run the density table over this many seeds")
    args = ap.parse_args()
    if args.synthetic:
        synthetic(args.synthetic, args.methods)
    if args.timing:
        timing()
    if args.density_table:
        density_table(args.density_table)
    if not args.no_real:
        real(args.methods)


if __name__ == "__main__":
    main()
