"""Every real labeled crop through geometry -> measurement -> Caltrans verdict.

Prints, per crop, the status and either the QC reasons or the form values (percent,
inches; ``-`` where not measured, with the reasons of the landing / gutter / road
values), and the time per crop; then, per measured crop, the landing depths L and the
gutter widths (plan length of the G lines) beside the extent of the crop's own hand
labels beyond the ramp's top / bottom edge (124 landing, 125 gutter: 95th percentile of
the distance of their points within the ramp's width), a weak but independent
reference. The crops are never copied:
give their folder as the argument, or set ``RAMPGIS_REAL_DATA`` (default: the shared
folder next to the repository).

Run: ``python bench/bench_real_crops.py [FOLDER]``
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from rampgis.errors import RampgisError
from rampgis.io import read_tile
from rampgis.measure.frame import RampFrame
from rampgis.measure.process import process_ramp
from rampgis.ramp import Component, LabeledRamp
from rampgis.rules import SUBFEATURES, load_rules
from rampgis.units import m_to_inches


def default_folder() -> Path:
    env = os.environ.get("RAMPGIS_REAL_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real_ramps"


def label_extent_in(xyz: np.ndarray, labels: np.ndarray, corners: np.ndarray, code: int,
                    top: bool) -> float | None:
    """95th percentile distance (in) of *code* points beyond the top / bottom edge."""
    frame = RampFrame.from_corners(corners)
    uv = frame.to_uv(xyz)
    c = frame.to_uv(corners[:4])
    sel = labels == code
    if sel.sum() < 20:
        return None
    u, v = uv[sel, 0], uv[sel, 1]
    inside = (u > min(c[3, 0], c[0, 0])) & (u < max(c[2, 0], c[1, 0]))
    if inside.sum() >= 20:
        u, v = u[inside], v[inside]
    if top:
        dist = v - np.interp(u, [c[0, 0], c[1, 0]], [c[0, 1], c[1, 1]])
    else:
        dist = np.interp(u, [c[3, 0], c[2, 0]], [c[3, 1], c[2, 1]]) - v
    return float(m_to_inches(np.percentile(dist, 95)))


def _fmt(v) -> str:
    return f"{v:5.1f}" if v is not None else "    -"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", nargs="?", type=Path, default=default_folder())
    ap.add_argument("--rules", default="caltrans")
    args = ap.parse_args()
    paths = sorted(args.folder.glob("*.las"))
    if not paths:
        raise SystemExit(f"no .las files in {args.folder}")
    rules = load_rules(args.rules)
    counts: dict[str, int] = {}
    compare: list[str] = []
    print(f"{len(paths)} real crops in {args.folder}, rules {rules.name}\n")
    for path in paths:
        t0 = time.perf_counter()
        try:
            ramp = LabeledRamp.from_tile(read_tile(path), ramp_id=path.stem)
            res = process_ramp(ramp, rules)
        except RampgisError as exc:
            print(f"{path.stem}: error: {exc}\n")
            counts["error"] = counts.get("error", 0) + 1
            continue
        dt = time.perf_counter() - t0
        status = res.verdict.status
        counts[status] = counts.get(status, 0) + 1
        qc = res.geometry.qc
        print(f"{path.stem}: {status}  ({len(ramp.xyz_m)} pts, "
              f"{qc.density_pts_m2:.0f} pts/m2, {dt:.1f} s)")
        if res.measurements is None:
            print("  QC: " + "; ".join(qc.reasons) + "\n")
            continue
        vals = res.measurements.values
        cells = [f"{k}={vals[k]:.1f}" if vals[k] is not None else f"{k}=-" for k in SUBFEATURES]
        for i in range(0, len(cells), 12):
            print("  " + " ".join(cells[i:i + 12]))
        if res.verdict.failed_features:
            print(f"  fails: {','.join(res.verdict.failed_features)}")
        notes = res.measurements.notes
        for k in SUBFEATURES:
            if k[0] in "FGHIJKL" and k in notes:
                print(f"  {k}: {notes[k]}")
        print()
        corners = res.geometry.corners_m
        lab = np.asarray(ramp.labels)
        lines = res.measurements.lines
        widths = [float(m_to_inches(np.hypot(*(lines[k][1, :2] - lines[k][0, :2]))))
                  if k in lines else None for k in ("G1", "G2", "G3")]
        ls = [vals[f"L{i}"] for i in (1, 2, 3)]
        ref_l = label_extent_in(ramp.xyz_m, lab, corners, Component.LANDING, top=True)
        ref_g = label_extent_in(ramp.xyz_m, lab, corners, Component.GUTTER, top=False)
        compare.append(f"{path.stem[:34]:34s} {' '.join(_fmt(v) for v in ls)}  {_fmt(ref_l)}"
                       f"   {' '.join(_fmt(v) for v in widths)}  {_fmt(ref_g)}")
    print("summary: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    print("\nlanding depth and gutter width (in) against the hand labels' extent:")
    print(f"{'crop':34s} {'L1':>5s} {'L2':>5s} {'L3':>5s}  {'124':>5s}   "
          f"{'gw1':>5s} {'gw2':>5s} {'gw3':>5s}  {'125':>5s}")
    for row in compare:
        print(row)


if __name__ == "__main__":
    main()
