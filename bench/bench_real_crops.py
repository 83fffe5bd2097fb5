"""Every real labeled crop through geometry -> measurement -> Caltrans verdict.

Prints, per crop, the status and either the QC reasons or the form values (percent,
inches; ``-`` where not measured), and the time per crop. The crops are never copied:
give their folder as the argument, or set ``RAMPGIS_REAL_DATA`` (default: the shared
folder next to the repository).

Run: ``python bench/bench_real_crops.py [FOLDER]``
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from rampgis.errors import RampgisError
from rampgis.io import read_tile
from rampgis.measure.process import process_ramp
from rampgis.rules import SUBFEATURES, load_rules
from rampgis.segment.labels import LabeledRamp


def default_folder() -> Path:
    env = os.environ.get("RAMPGIS_REAL_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real_ramps"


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
        print()
    print("summary: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))


if __name__ == "__main__":
    main()
