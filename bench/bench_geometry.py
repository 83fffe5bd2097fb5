"""analyze_ramp: corner accuracy on synthetic ramps, QC on the real crops, speed.

Sections (run: ``python bench/bench_geometry.py [--synthetic N] [--no-real]``):

1. Synthetic crops (``rampgis.synth.crop.sample_ramp_crop``, 1500 pts/m², 3 mm noise):
   plan-view error of P1..P6 against the designed corners, inches.
2. The real labeled crops (``$RAMPGIS_REAL_DATA`` or ../shared/data/real_ramps): per crop
   points, density, corner angles, edge parallelism, QC reasons, seconds.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from rampgis.geometry import GeometryParams, analyze_ramp
from rampgis.io import read_tile
from rampgis.segment.labels import LabeledRamp
from rampgis.units import m_to_inches

NAMES = ("P1", "P2", "P3", "P4", "P5", "P6")


def synthetic(n: int, params: GeometryParams) -> None:
    from rampgis.synth.crop import sample_ramp_crop

    errs, secs, passed = [], [], 0
    for seed in range(n):
        ramp, truth = sample_ramp_crop(seed=seed)
        t = time.perf_counter()
        g = analyze_ramp(ramp, params)
        secs.append(time.perf_counter() - t)
        tc = np.array([truth.corners[k] for k in NAMES])
        errs.append(m_to_inches(np.linalg.norm(g.corners_m[:, :2] - tc[:, :2], axis=1)))
        passed += g.qc.passed
        verdict = "pass" if g.qc.passed else f"FAIL {g.qc.reasons}"
        print(f"seed {seed:2d} {len(ramp.xyz_m):6d} pts {secs[-1]:5.2f} s  err in "
              + " ".join(f"{e:5.1f}" for e in errs[-1]) + f"  qc={verdict}")
    e = np.array(errs)
    print(f"\nsynthetic ramps: {n}, QC passed {passed}, mean {np.mean(secs):.2f} s/ramp")
    print("corner  " + " ".join(f"{k:>6}" for k in NAMES) + "   P1-P4")
    print("mean in " + " ".join(f"{v:6.2f}" for v in np.nanmean(e, axis=0))
          + f"   {np.nanmean(e[:, :4]):6.2f}")
    print("max in  " + " ".join(f"{v:6.2f}" for v in np.nanmax(e, axis=0))
          + f"   {np.nanmax(e[:, :4]):6.2f}")


def real(params: GeometryParams) -> None:
    folder = Path(os.environ.get("RAMPGIS_REAL_DATA", Path(__file__).resolve().parents[1].parent
                                 / "shared" / "data" / "real_ramps"))
    paths = sorted(folder.glob("*.las"))
    if not paths:
        print(f"\n(no real crops in {folder})")
        return
    print(f"\n{'crop':40s} {'points':>7} {'pts/m2':>7} {'angles P1..P4 deg':>22} "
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
    print(f"real crops: {len(paths)}, QC passed {n_pass}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--synthetic", type=int, default=20)
    ap.add_argument("--no-real", action="store_true")
    args = ap.parse_args()
    params = GeometryParams()
    if args.synthetic:
        synthetic(args.synthetic, params)
    if not args.no_real:
        real(params)


if __name__ == "__main__":
    main()
