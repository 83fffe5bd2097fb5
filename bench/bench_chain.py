"""From unlabeled tiles to judged ramps: detector -> crop -> segmenter -> geometry/measure.

For every held-out synthetic scene (``rampgis synth`` folders the models never saw), each
unlabeled tile is run through the shipped (or given) detector; every detection is matched
to the truth outline of highest IoU (>= 0.5), cropped with the 10 % growth, labeled by
the segmenter and measured. The same crop is also measured with its *true* labels (from
the labeled tile), which isolates what the segmenter costs. Prints a table of recall,
QC pass and status agreement with the designed truth, and counts the dangerous outcome:
"compliant" for a ramp whose truth is not compliant.

Usage::

    python bench/bench_chain.py data/heldout [--detector PATH] [--segmenter PATH]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import geopandas as gpd
import numpy as np

from rampgis.detect.infer import CROP_MIN_MARGIN_M, Detector, crop_detection, detect_tile
from rampgis.detect.metrics import box_iou
from rampgis.errors import RampgisError
from rampgis.measure.process import process_ramp
from rampgis.ramp import LabeledRamp
from rampgis.segment.infer import load_segmenter, segment_tile


def _scenes(root: Path) -> list[Path]:
    if (root / "truth.gpkg").is_file():
        return [root]
    return sorted(p.parent for p in root.glob("*/truth.gpkg"))


def _run(ramp: LabeledRamp) -> str:
    try:
        return process_ramp(ramp).verdict.status
    except RampgisError as exc:
        return f"error: {type(exc).__name__}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path, help="folder of held-out `rampgis synth` scenes")
    ap.add_argument("--detector", default="detector")
    ap.add_argument("--segmenter", default="segmenter")
    ap.add_argument("--max-scenes", type=int, default=None)
    ap.add_argument(
        "--min-margin-m", type=float, default=CROP_MIN_MARGIN_M,
        help="least growth of each box per side for its crop, metres (0: the 10 %% alone)",
    )
    args = ap.parse_args()

    det = Detector.load(args.detector)
    seg = load_segmenter(args.segmenter)
    rows = []
    t_det = t_seg = t_meas = 0.0
    n_truth = n_fp = 0
    for scene in _scenes(args.root)[: args.max_scenes]:
        truth = gpd.read_file(scene / "truth.gpkg", layer="truth_ramps")
        tboxes = np.array([g.bounds for g in truth.geometry])
        n_truth += len(truth)
        seen: set[int] = set()
        for tile in sorted(scene.glob("tile_*_unlabeled.laz")):
            labeled = tile.with_name(tile.name.replace("_unlabeled", ""))
            t0 = time.perf_counter()
            dets = detect_tile(tile, weights=det)
            t_det += time.perf_counter() - t0
            if len(dets) == 0:
                continue
            dboxes = np.array([g.bounds for g in dets.geometry])
            iou = box_iou(dboxes, tboxes)
            for i in range(len(dets)):
                j = int(np.argmax(iou[i]))
                if iou[i, j] < 0.5 or j in seen:
                    n_fp += 1
                    continue
                seen.add(j)
                box = dets.geometry.iloc[i].bounds
                crop = crop_detection(tile, box, min_margin_m=args.min_margin_m)
                t1 = time.perf_counter()
                try:
                    ramp = LabeledRamp.from_tile(segment_tile(crop, model=seg))
                    t_seg += time.perf_counter() - t1
                    t2 = time.perf_counter()
                    status = _run(ramp)
                    t_meas += time.perf_counter() - t2
                except RampgisError as exc:
                    status = f"error: {type(exc).__name__}"
                try:
                    true_crop = crop_detection(labeled, box, min_margin_m=args.min_margin_m)
                    true_status = _run(LabeledRamp.from_tile(true_crop))
                except RampgisError as exc:
                    true_status = f"error: {type(exc).__name__}"
                rows.append(
                    (truth.ramp_id.iloc[j], truth.status.iloc[j], true_status, status,
                     float(iou[i, j]))
                )
    print(f"{'ramp':<12} {'truth':<14} {'true labels':<14} {'segmenter':<14} IoU")
    for r in rows:
        print(f"{r[0]:<12} {r[1]:<14} {r[2]:<14} {r[3]:<14} {r[4]:.2f}")

    def summary(col: int) -> tuple[int, int, int, int]:
        measured = [r for r in rows if r[col] in ("compliant", "non_compliant", "review")]
        agree = sum(r[col] == r[1] for r in measured)
        danger = sum(r[col] == "compliant" and r[1] != "compliant" for r in rows)
        return len(measured), agree, danger, len(rows)

    recall = len(rows) / max(n_truth, 1)
    print(f"\ntruth ramps {n_truth}, detected {len(rows)} (recall {recall:.3f}), "
          f"unmatched detections {n_fp}")
    for name, col in (("true labels", 2), ("segmenter", 3)):
        m, a, d, n = summary(col)
        print(f"{name:<12} measured {m}/{n}, status equal to truth {a}/{m} "
              f"({a / max(m, 1):.1%}), dangerous (compliant but not) {d}")
    n = max(len(rows), 1)
    print(f"time per ramp: detection (per tile share) {t_det / n:.2f} s, "
          f"segmentation {t_seg / n:.2f} s, geometry+measure {t_meas / n:.2f} s")


if __name__ == "__main__":
    main()
